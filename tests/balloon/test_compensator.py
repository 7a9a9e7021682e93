"""Compensator K1/K2/K3 form <-> pole/zero form."""

from __future__ import annotations

import numpy as np
import pytest

from flexctl.balloon import Compensator
from flexctl.errors import ParameterError


def test_round_trip_pole_zero_form() -> None:
    c = Compensator(0.5, 16.0, 0.2)
    poles, zeros = c.poles_zeros()
    np.testing.assert_allclose(np.abs(poles), 4.0, rtol=1e-12)
    np.testing.assert_allclose(np.abs(zeros), 4.0 * np.sqrt(0.8), rtol=1e-12)
    np.testing.assert_allclose(poles.real, -0.25, rtol=1e-12)
    back = Compensator.from_poles_zeros(poles[0], zeros[0])
    np.testing.assert_allclose(back.as_tuple(), c.as_tuple(), rtol=1e-12)


def test_transfer_function_closed_form() -> None:
    c = Compensator(1.0, 9.0, 0.5)
    g = c.tf()
    s = 2.0j
    expected = (s**2 + s + 4.5) / (s**2 + s + 9.0)
    assert complex(g(s)) == pytest.approx(expected, rel=1e-13)
    assert complex(g(0)) == pytest.approx(c.dc_gain)
    assert c.dc_gain == pytest.approx(0.5)


@pytest.mark.parametrize("k3", [0.0, 1.0, -0.1, 1.5, float("nan")])
def test_k3_outside_open_interval(k3: float) -> None:
    with pytest.raises(ParameterError, match="compensator.K3"):
        Compensator(1.0, 1.0, k3)


@pytest.mark.parametrize("field,args", [("K1", (0.0, 1.0, 0.5)), ("K2", (1.0, -1.0, 0.5))])
def test_nonpositive_k1_k2(field: str, args: tuple[float, float, float]) -> None:
    with pytest.raises(ParameterError, match=f"compensator.{field}"):
        Compensator(*args)


def test_from_poles_zeros_rejects_bad_pairs() -> None:
    with pytest.raises(ParameterError, match="same real part"):
        Compensator.from_poles_zeros(-0.2 + 4j, -0.3 + 3.5j)
    with pytest.raises(ParameterError, match="left half plane"):
        Compensator.from_poles_zeros(0.2 + 4j, 0.2 + 3.5j)
    with pytest.raises(ParameterError, match="K3"):  # zero farther out than the pole
        Compensator.from_poles_zeros(-0.2 + 3j, -0.2 + 4j)
