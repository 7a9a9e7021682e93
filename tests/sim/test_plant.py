"""Plants: the switched linear plant (thrust lags with different rise and fall constants)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from flexctl.errors import ParameterError
from flexctl.sim import Exact, InputProfile, RKGill, SwitchedLinearPlant, TickClock

CLOCK = TickClock(1e-6)


def _lag_pair(rise: float, fall: float) -> SwitchedLinearPlant:
    """A mass driven by two lagged thrusts: x = [p, v, l1, l2], p'' = l1 - l2."""
    A = np.zeros((4, 4))
    A[0, 1] = 1.0
    A[1, 2], A[1, 3] = 1.0, -1.0
    A[2, 2] = A[3, 3] = -1.0 / rise
    B = np.zeros((4, 2))
    B[2, 0] = B[3, 1] = 1.0 / rise
    return SwitchedLinearPlant(A, B, [2, 3], [0, 1], [-1.0 / fall, -1.0 / fall])


def test_exact_switched_propagation_matches_closed_form_and_fine_steps(rng) -> None:
    rise, fall = 0.01, 0.04
    plant = _lag_pair(rise, fall)
    # thrust 1 on over [0, 30) ms, thrust 2 over [10, 60) ms, period 100 ms
    prof = InputProfile(100_000, np.zeros((1, 2)), [0, 1], [[2.0, 0.5]], [[0.0, 10_000.0]],
                        [[30_000.0, 60_000.0]])
    x = Exact().prepare(plant, CLOCK).propagate(np.zeros((1, 4)), prof, 0)[0]

    def level(f: float, t_on: float, t_off: float, t: float) -> float:
        if t <= t_on:
            return 0.0
        if t <= t_off:
            return f * (1.0 - np.exp(-(t - t_on) / rise))
        return level(f, t_on, t_off, t_off) * np.exp(-(t - t_off) / fall)

    np.testing.assert_allclose(x[2], level(2.0, 0.0, 0.03, 0.1), rtol=1e-12)
    np.testing.assert_allclose(x[3], level(0.5, 0.01, 0.06, 0.1), rtol=1e-12)
    fine = RKGill(1e-5, stepwise=True).prepare(plant, CLOCK).propagate(np.zeros((1, 4)), prof, 0)
    np.testing.assert_allclose(fine[0], x, rtol=1e-9, atol=1e-15)
    # the switched pattern matrix is the one of the segment: expm of A with the off rows
    A_off = plant.A_for((False, True))
    assert A_off[2, 2] == -1.0 / fall and A_off[3, 3] == -1.0 / rise
    np.testing.assert_allclose(sla.expm(A_off * 0.01)[2, 2], np.exp(-0.01 / fall), rtol=1e-14)


def test_switched_plant_batch_rows_are_independent(rng) -> None:
    plant = _lag_pair(0.02, 0.005)
    prof = InputProfile(50_000, np.zeros((3, 2)), [0, 1], rng.uniform(0.1, 1.0, (3, 2)),
                        np.zeros((3, 2)), rng.integers(0, 50, (3, 2)) * 1000.0)
    x0 = rng.standard_normal((3, 4))
    batch = Exact().prepare(plant, CLOCK).propagate(x0, prof, 0)
    for i in range(3):
        one = InputProfile(50_000, prof.u0[i: i + 1], prof.cols, prof.amp[i: i + 1],
                           prof.start[i: i + 1], prof.stop[i: i + 1])
        xi = Exact().prepare(plant, CLOCK).propagate(x0[i: i + 1], one, 0)
        np.testing.assert_array_equal(xi[0], batch[i])


def test_switched_plant_rejects_bad_switches() -> None:
    A, B = np.zeros((3, 3)), np.zeros((3, 2))
    with pytest.raises(ParameterError, match="plant.switch_states"):
        SwitchedLinearPlant(A, B, [0, 3], [0, 1], [-1.0, -1.0])
    with pytest.raises(ParameterError, match="plant.switch_states"):
        SwitchedLinearPlant(A, B, [1, 1], [0, 1], [-1.0, -1.0])
    with pytest.raises(ParameterError, match="plant.switch_cols"):
        SwitchedLinearPlant(A, B, [0, 1], [0, 2], [-1.0, -1.0])
    with pytest.raises(ParameterError, match="plant.switch_cols/off_values"):
        SwitchedLinearPlant(A, B, [0, 1], [0, 1], [-1.0])
    with pytest.raises(ParameterError, match="plant.off_values"):
        SwitchedLinearPlant(A, B, [0], [0], [np.nan])
