"""Responses from roots and residues against python-control's step/impulse responses."""

from __future__ import annotations

import warnings

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flexctl.balloon import Compensator, model, preset
from flexctl.errors import ParameterError
from flexctl.lti.responses import (
    impulse_response,
    partial_fractions,
    residue_step,
    step_response,
)

T = np.linspace(0.0, 20.0, 2001)


def _balloon_systems() -> list[control.TransferFunction]:
    p = preset("30cm")
    comp = Compensator(1.0, 16.0, 0.2)
    out = []
    for form in ("full", "simplified"):
        for kc, c in ((1.0, None), (5.0, None), (5.0, comp)):
            out.append(model.closed_loop(p, kc, c, form))
            out.append(model.error_tf(p, kc, c, form))
    return out


def _ref(kind: str, sys: control.LTI, t: np.ndarray) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # direct feed-through warning for impulse of 1/(1+L)
        fn = control.step_response if kind == "step" else control.impulse_response
        return np.asarray(fn(sys, t).outputs, dtype=float)


@pytest.mark.parametrize("kind", ["step", "impulse"])
@pytest.mark.parametrize("idx", range(12))
def test_balloon_loops_match_python_control(kind: str, idx: int) -> None:
    sys = _balloon_systems()[idx]
    ours = (step_response if kind == "step" else impulse_response)(sys, T)
    ref = _ref(kind, sys, T)
    assert ours.method == "residues"
    assert np.max(np.abs(ours.y - ref)) <= 1e-8 * np.max(np.abs(ref))


@pytest.mark.parametrize(
    "num,den",
    [
        ([1.0], [1.0, 3.0, 3.0, 1.0]),  # triple pole at -1
        ([1.0, 2.0], [1.0, 2.0, 1.0, 0.0]),  # double pole at -1 and an integrator
        ([2.0, 1.0], [1.0, 2.0001, 1.0001]),  # poles -1, -1.0001 (nearly repeated)
        ([1.0, 0.0, 1.0], [1.0, 0.2, 2.01, 0.2, 1.0]),  # repeated lightly damped pair
        ([1.0], [1.0, 0.0, 0.0]),  # double integrator
    ],
)
@pytest.mark.parametrize("kind", ["step", "impulse"])
def test_repeated_roots_use_expm_and_match(num: list[float], den: list[float], kind: str) -> None:
    sys = control.tf(num, den)
    t = np.linspace(0.0, 10.0, 501)
    ours = (step_response if kind == "step" else impulse_response)(sys, t)
    ref = _ref(kind, sys, t)
    assert ours.method == "expm"
    assert np.max(np.abs(ours.y - ref)) <= 1e-8 * np.max(np.abs(ref))


def test_state_space_input_matches() -> None:
    sys = model.closed_loop_state_space(preset("30cm"), 1.0, None, "full")
    th3 = sys[sys.noutputs - 2, 0]
    ours = step_response(th3, T)
    ref = _ref("step", th3, T)
    assert np.max(np.abs(ours.y - ref)) <= 1e-8 * np.max(np.abs(ref))


def test_partial_fractions_closed_form() -> None:
    # (s + 3) / ((s + 1)(s + 2)) = 2/(s+1) - 1/(s+2)
    pf = partial_fractions([1.0, 3.0], [1.0, 3.0, 2.0])
    order = np.argsort(pf.poles.real)
    np.testing.assert_allclose(pf.poles[order], [-2.0, -1.0], atol=1e-14)
    np.testing.assert_allclose(pf.residues[order], [-1.0, 2.0], atol=1e-14)
    assert pf.direct == 0.0 and not pf.clustered
    # biproper: (s + 3)/(s + 1) = 1 + 2/(s + 1)
    pf = partial_fractions([1.0, 3.0], [1.0, 1.0])
    assert pf.direct == pytest.approx(1.0)
    np.testing.assert_allclose(pf.residues, [2.0])


def test_residue_step_closed_form_first_order() -> None:
    t = np.linspace(0, 5, 11)
    y = residue_step(t, np.array([-2.0 + 0j]), np.array([2.0 + 0j]))
    np.testing.assert_allclose(y, 1.0 - np.exp(-2.0 * t), rtol=1e-14, atol=1e-15)


def test_bad_input() -> None:
    with pytest.raises(ParameterError, match="num"):
        partial_fractions([1.0, 0.0, 0.0], [1.0, 1.0])
    with pytest.raises(ParameterError, match="den"):
        partial_fractions([1.0], [float("nan"), 1.0])
    with pytest.raises(ParameterError, match="t"):
        step_response(control.tf([1], [1, 1]), [-1.0, 0.0])
    with pytest.raises(ParameterError, match="sys"):
        step_response("1/(s+1)", T)  # type: ignore[arg-type]


@st.composite
def _stable_systems(draw: st.DrawFn) -> control.TransferFunction:
    n_pairs = draw(st.integers(0, 3))
    n_real = draw(st.integers(1 if n_pairs == 0 else 0, 3))
    fl = st.floats(0.05, 5.0, allow_nan=False)
    poles: list[complex] = []
    for _ in range(n_pairs):
        sigma, omega = draw(fl), draw(fl)
        poles += [complex(-sigma, omega), complex(-sigma, -omega)]
    poles += [complex(-draw(fl), 0.0) for _ in range(n_real)]
    den = np.real(np.poly(poles))
    m = draw(st.integers(0, len(poles) - 1))
    num = [draw(st.floats(-3.0, 3.0, allow_nan=False)) for _ in range(m)] + [1.0]
    return control.tf(num, den)


@pytest.mark.filterwarnings("ignore:Badly conditioned filter coefficients")
@settings(max_examples=30, deadline=None)
@given(_stable_systems())
def test_random_stable_systems_match_python_control(sys: control.TransferFunction) -> None:
    t = np.linspace(0.0, 15.0, 301)
    for kind in ("step", "impulse"):
        ours = (step_response if kind == "step" else impulse_response)(sys, t)
        ref = _ref(kind, sys, t)
        assert np.max(np.abs(ours.y - ref)) <= 1e-8 * max(np.max(np.abs(ref)), 1e-300)
