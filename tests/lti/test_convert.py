"""SISO input normalisation: every accepted form, and the errors."""

from __future__ import annotations

import control
import numpy as np
import pytest

from flexctl.errors import ParameterError
from flexctl.lti.convert import as_siso, cascade_realisation

NUM = [2.0, 6.0]  # 2 (s + 3)
DEN = [1.0, 4.0, 13.0, 0.0]  # s (s^2 + 4 s + 13), poles 0, -2 +- 3j


def _same(a: np.ndarray, b: list[complex]) -> bool:
    return bool(np.allclose(np.sort_complex(a), np.sort_complex(np.array(b)), atol=1e-10))


@pytest.mark.parametrize(
    "sys",
    [
        control.tf(NUM, DEN),
        control.ss(control.tf(NUM, DEN)),
        ([-3.0], [0.0, -2 + 3j, -2 - 3j], 2.0),
        (NUM, DEN),
        ([4.0, 12.0], [2.0, 8.0, 26.0, 0.0]),  # same loop, scaled coefficients
    ],
    ids=["tf", "ss", "zpk", "numden", "scaled"],
)
def test_all_forms_describe_the_same_loop(sys: object) -> None:
    s = as_siso(sys)
    assert _same(s.poles, [0.0, -2 + 3j, -2 - 3j])
    assert _same(s.zeros, [-3.0])
    assert s.gain == pytest.approx(2.0, rel=1e-12)
    assert s.order == 3 and s.relative_degree == 2
    pts = np.array([0.3 + 1j, -1.0 + 0.2j, 5j])
    ref = np.polyval(NUM, pts) / np.polyval(DEN, pts)
    assert np.allclose(s.evaluate(pts), ref, rtol=1e-12)


def test_state_space_keeps_its_matrices() -> None:
    sys = control.ss(control.tf(NUM, DEN))
    s = as_siso(sys)
    assert s.source == "ss" and s.ss is not None
    assert np.array_equal(s.ss[0], sys.A)


def test_cascade_realisation_reproduces_the_zpk_function() -> None:
    rng = np.random.default_rng(3)
    zeros = np.array([-0.01 + 1j, -0.01 - 1j, -3.0])
    poles = np.array([-0.011 + 1.05j, -0.011 - 1.05j, 0.0, -1.0, -2.0, -4 + 2j, -4 - 2j])
    a, b, c, d = cascade_realisation(zeros, poles, 3.0)
    assert np.allclose(np.sort_complex(np.linalg.eigvals(a)), np.sort_complex(poles), atol=1e-9)
    pts = rng.normal(size=5) + 1j * rng.normal(size=5)
    for s in pts:
        val = (c @ np.linalg.solve(s * np.eye(a.shape[0]) - a, b) + d)[0, 0]
        ref = 3.0 * np.prod(s - zeros) / np.prod(s - poles)
        assert abs(val - ref) <= 1e-10 * abs(ref)


def test_biproper_zpk_realisation_has_feedthrough() -> None:
    a, b, c, d = cascade_realisation(np.array([-1.0, -2.0]), np.array([-3.0, -4.0]), 5.0)
    assert d[0, 0] == pytest.approx(5.0)


@pytest.mark.parametrize(
    "bad, match",
    [
        (([1.0, 0.0, 0.0], [1.0, 1.0]), r"num: transfer function must be proper"),
        (([0.0, 0.0], [1.0, 1.0]), r"num: must not be all zero \(zero transfer function\)"),
        (([1.0], [0.0, 0.0]), r"den: must not be all zero"),
        (([1.0], [1.0, float("nan")]), r"den: must contain only finite numbers"),
        (([float("inf")], [1.0, 1.0]), r"num: must contain only finite numbers"),
        (([1.0], [3.0]), r"den: must have degree >= 1"),
        (([1.0], "abc"), r"den: must be"),
        (([], [1 + 1j], 1.0), r"poles: complex values must come in conjugate pairs"),
        (([], [-1.0], 0.0), r"gain: must be nonzero"),
        (([], [-1.0], float("nan")), r"gain: must be a finite real number"),
        (([-1.0, -2.0], [-1.0], 1.0), r"zeros: transfer function must be proper"),
        ((None, None, None, None), r"sys: must be a control.TransferFunction"),
        (control.tf([[[1.0]], [[1.0]]], [[[1.0, 1.0]], [[1.0, 2.0]]]), r"must be SISO"),
        (control.tf([1.0], [1.0, 0.5], 0.1), r"sys.dt: must be continuous time"),
        (control.ss([[0.0]], [[1.0]], [[0.0]], [[0.0]]), r"zero transfer function"),
    ],
)
def test_errors_name_the_field_and_the_rule(bad: object, match: str) -> None:
    with pytest.raises(ParameterError, match=match) as info:
        as_siso(bad)
    assert "\n" not in str(info.value)


def test_split_repeated_roots_of_coefficients_are_merged() -> None:
    # np.roots splits a triple root by ~eps^(1/3); the mean of the cluster is exact to rounding
    s = as_siso(([1.0], np.poly([-5.18, -5.18, -5.18, -1.0])))
    cluster = s.poles[np.abs(s.poles + 5.18) < 1e-3]
    assert cluster.size == 3 and np.all(cluster == cluster[0])
    assert abs(cluster[0] + 5.18) <= 1e-10


def test_close_distinct_roots_are_not_merged() -> None:
    # a lightly damped dipole-like pair 1e-3 apart and twenty spread poles stay distinct
    poles = np.concatenate([[-1.0, -1.001], -np.geomspace(2.0, 30.0, 18)])
    s = as_siso(([1.0], np.poly(poles)))
    assert np.unique(np.round(s.poles, 12)).size == 20
    assert np.allclose(np.sort(s.poles.real), np.sort(poles), rtol=1e-6)
