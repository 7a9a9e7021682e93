from __future__ import annotations

import numpy as np
import pytest

from flexctl.errors import ParameterError
from flexctl.sim import Exact, InputProfile, LinearPlant, RKGill, TickClock, simulate

from .conftest import hybrid_mdk

PERIOD = 250_000  # 0.25 s in 1 us ticks


def test_free_undamped_system_conserves_angular_momentum(rng) -> None:
    M, D, K, B = hybrid_mdk(rng, n_modes=6, zeta=0.0)
    plant = LinearPlant.second_order(M, D, K, B)
    q = M.shape[0]
    x0 = np.concatenate([1e-3 * rng.standard_normal(q), 1e-4 * rng.standard_normal(q)])
    res = simulate(
        plant, Exact(), x0, duration_ticks=10_000 * PERIOD, period_ticks=PERIOD,
        schedule=[InputProfile.constant(PERIOD, np.zeros((1, 3)))] * 10_000,
    )
    assert res.x is not None
    h = res.x[:, 0, q:] @ M[:3, :].T  # angular momentum rows of M z'
    rel = np.max(np.abs(h - h[0])) / np.linalg.norm(h[0])
    assert rel < 1e-12, rel
    assert res.t_s[-1] == 2500.0


def test_controller_and_replayed_schedule_agree(hybrid_plant: LinearPlant, rng) -> None:
    seen: list[InputProfile] = []

    def pd(t: int, x: np.ndarray) -> InputProfile:
        q = x.shape[1] // 2
        torque = -200.0 * x[:, :3] - 2000.0 * x[:, q : q + 3]
        width = np.clip(np.abs(torque) / 1.5 * 250, 0, 250).astype(np.int64) // 2 * 2 * 1000
        prof = InputProfile(PERIOD, np.zeros((x.shape[0], 3)), np.arange(3),
                            np.sign(torque) * 1.5, np.zeros_like(width), width)
        seen.append(prof)
        return prof

    x0 = np.zeros(hybrid_plant.n_states)
    x0[:3] = 1e-3
    a = simulate(hybrid_plant, Exact(), x0, duration_ticks=200 * PERIOD, period_ticks=PERIOD,
                 controller=pd)
    b = simulate(hybrid_plant, Exact(), x0, duration_ticks=200 * PERIOD, period_ticks=PERIOD,
                 schedule=seen)
    assert a.x is not None and b.x is not None
    np.testing.assert_array_equal(a.x, b.x)
    assert np.max(np.abs(a.x[-1, 0, :3])) < 0.5e-3  # the loop does regulate


def test_continuing_from_state_equals_one_run(hybrid_plant: LinearPlant, rng) -> None:
    sched = [
        InputProfile.constant(PERIOD, 0.1 * rng.standard_normal((2, 3))) for _ in range(40)
    ]
    x0 = 1e-3 * rng.standard_normal((2, hybrid_plant.n_states))
    whole = simulate(hybrid_plant, RKGill(), x0, duration_ticks=40 * PERIOD,
                     period_ticks=PERIOD, schedule=sched)
    first = simulate(hybrid_plant, RKGill(), x0, duration_ticks=20 * PERIOD,
                     period_ticks=PERIOD, schedule=sched[:20])
    second = simulate(hybrid_plant, RKGill(), duration_ticks=20 * PERIOD, period_ticks=PERIOD,
                      schedule=sched[20:], state=first.state)
    assert second.state.t_ticks == 40 * PERIOD
    np.testing.assert_array_equal(second.state.x, whole.state.x)


def test_plant_update_switches_model(hybrid_plant: LinearPlant) -> None:
    still = LinearPlant(np.zeros_like(hybrid_plant.A), np.zeros_like(hybrid_plant.B))
    x0 = np.ones(hybrid_plant.n_states)
    res = simulate(hybrid_plant, Exact(), x0, duration_ticks=4 * PERIOD, period_ticks=PERIOD,
                   schedule=[InputProfile.constant(PERIOD, np.zeros((1, 3)))] * 4,
                   plant_update=lambda t: still if t >= 2 * PERIOD else None)
    assert res.x is not None
    np.testing.assert_array_equal(res.x[3], res.x[2])  # frozen after the switch
    assert not np.array_equal(res.x[2], res.x[1])


def test_bad_arguments(hybrid_plant: LinearPlant) -> None:
    x0 = np.zeros(hybrid_plant.n_states)
    sched = [InputProfile.constant(PERIOD, np.zeros((1, 3)))]
    with pytest.raises(ParameterError, match="controller/schedule"):
        simulate(hybrid_plant, Exact(), x0, duration_ticks=PERIOD, period_ticks=PERIOD)
    with pytest.raises(ParameterError, match="duration_ticks"):
        simulate(hybrid_plant, Exact(), x0, duration_ticks=PERIOD + 1, period_ticks=PERIOD,
                 schedule=sched)
    with pytest.raises(ParameterError, match="x0"):
        simulate(hybrid_plant, Exact(), np.zeros(3), duration_ticks=PERIOD,
                 period_ticks=PERIOD, schedule=sched)
    with pytest.raises(ParameterError, match="profile"):
        simulate(hybrid_plant, Exact(), x0, duration_ticks=2 * PERIOD, period_ticks=PERIOD // 2,
                 schedule=sched * 4)
    with pytest.raises(ParameterError, match="profile.start/stop"):
        InputProfile(10, np.zeros((1, 3)), [0], [[1.0]], [[0]], [[11]])
    with pytest.raises(ParameterError, match="clock"):
        TickClock(-1.0)
