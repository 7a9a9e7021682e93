"""The fused path of a single run (``closed_loop._run_one``: the stages' common cases inline and
the thruster pulses propagated without an InputProfile) against the general path (the one-run
stages through ``flexctl.sim.simulate``): the same telemetry, bit for bit, on configurations that
exercise each of its branches (thruster firings on the axis-pair and minimum-fuel rules, wheels
with friction events and tachometers, a state-space controller without ``step_one``, the Kalman
estimator with accelerometers, disturbances and the orbit-rate reference)."""

from __future__ import annotations

import numpy as np
import pytest

from flexctl.control.modes import make_controller
from flexctl.errors import ParameterError
from flexctl.loop import Disturbance, Scenario, default_schedule, make_setup, run_closed_loop
from flexctl.loop import closed_loop as cl
from flexctl.sim import Exact, RKGill
from flexctl.spacecraft import preset_description


def _setup(preset: str, duration: float, **kw):
    sc = Scenario(duration_s=duration, commands=default_schedule(duration), seed=7, **kw)
    return make_setup(preset_description(preset), sc)


def _both(monkeypatch, setup, mode: str, integrator=None):
    """(fused telemetry, general telemetry, fused-path calls)."""
    calls = []
    real = cl._run_one

    def spy(*args, **kw):
        calls.append(1)
        return real(*args, **kw)

    monkeypatch.setattr(cl, "_run_one", spy)
    integ = integrator or Exact()
    fused = run_closed_loop(setup, make_controller(mode, setup), integ)
    n_fused = len(calls)
    general = run_closed_loop(setup, make_controller(mode, setup), integ, fused=False)
    assert len(calls) == n_fused  # fused=False: never the fused path
    return fused, general, n_fused


def _identical(a, b) -> None:
    assert a.columns == b.columns
    assert a.data.shape == b.data.shape
    # bit for bit (NaN-free: the same bytes)
    assert a.data.tobytes() == b.data.tobytes(), np.max(np.abs(a.data - b.data))


@pytest.mark.parametrize(("preset", "mode", "duration"), [
    ("ets6", "pd", 300.0),  # axis-pair PWM rules, pitch filter
    ("boomsat", "pd", 300.0),  # minimum-fuel selection, Kalman + accelerometers
    ("ets6", "pd-wheel", 200.0),  # wheels: friction / stiction events, tachometers
    ("boomsat", "pd-wheel", 200.0),
    ("ets6", "lqg", 200.0),  # a state-space controller (no step_one)
])
def test_fused_path_gives_the_general_path_telemetry(monkeypatch, preset, mode,
                                                     duration) -> None:
    setup = _setup(preset, duration)
    fused, general, n_fused = _both(monkeypatch, setup, mode)
    assert n_fused == 1  # the fused path was taken (once) ...
    _identical(fused, general)  # ... and gave the general path's numbers
    counts = fused.frame()[fused.columns_with("thruster_counts_")].to_numpy()
    speeds = fused.frame()[fused.columns_with("wheel_speed_rpm_")].to_numpy()
    assert counts.any() or np.abs(speeds).max() > 0.0  # an actuator acted


def test_fused_path_with_thrusters_on_over_whole_cycles(monkeypatch) -> None:
    # boomsat's PWM reaches the whole 0.25 s cycle (50 counts of 5 ms) when it saturates: the
    # input at the cycle's end is then not zero, which its accelerometers read
    setup = _setup("boomsat", 60.0, initial_rate_deg_s=(0.3, -0.2, 0.25))
    fused, general, n_fused = _both(monkeypatch, setup, "pd")
    assert n_fused == 1
    counts = fused.frame()[fused.columns_with("thruster_counts_")].to_numpy()
    assert (counts == setup.pwm.max_counts).any()
    assert setup.pwm.max_counts * setup.count_s == setup.scenario.control_period_s
    _identical(fused, general)


def test_fused_path_with_disturbances_and_the_orbit_reference(monkeypatch) -> None:
    dist = (Disturbance("impulse", 20.0, impulse_nms=(0.4, -0.2, 0.1), duration_s=0.0123),
            Disturbance("step", 50.0, torque_nm=(0.0, 0.004, -0.002)))
    setup = _setup("ets6", 120.0, disturbances=dist, pitch_orbit_reference=True)
    fused, general, n_fused = _both(monkeypatch, setup, "pd")
    assert n_fused == 1
    _identical(fused, general)


def test_the_general_path_serves_what_the_fused_one_does_not(monkeypatch) -> None:
    # RK-Gill: the propagator is not the exact one, so the general path (no fused call)
    setup = _setup("ets6", 20.0)
    _, _, n_fused = _both(monkeypatch, setup, "pd", RKGill(0.002))
    assert n_fused == 0


class _OneRunTorque:
    """A controller whose ``step_one`` returns ``values`` as its thruster torque from cycle 4
    on (0 before); ``step`` the same as arrays."""

    row_independent = True

    def __init__(self, values) -> None:
        self.values = values

    def initial_state(self, n_runs: int):
        return np.zeros((n_runs, 1))

    def _torque(self, t_s: float) -> list[float]:
        return list(self.values) if t_s >= 1.0 else [0.0, 0.0, 0.0]

    def step(self, state, meas):
        from flexctl.loop import Commands
        return Commands(thruster_torque_nm=np.array([self._torque(meas.t_s)])), state

    def step_one(self, state, m):
        from flexctl.loop.protocol import CommandOne
        return CommandOne("thruster_torque_nm", self._torque(m.t_s)), state


@pytest.mark.parametrize(("values", "match"), [
    ([0.0, float("nan"), 0.0], r"^controller .*thruster_torque_nm: must be finite"),
    ([0.0, float("inf"), 0.0], r"^controller .*thruster_torque_nm: must be finite"),
    ([0.0, 0.01], r"^controller .*thruster_torque_nm: must have 3 values \(got 2\)$"),
    ([0.0, 0.01, 0.0, 0.0], r"^controller .*thruster_torque_nm: must have 3 values \(got 4\)$"),
])
def test_the_fused_path_checks_a_step_one_torque_as_the_general_path(monkeypatch, values,
                                                                      match) -> None:
    """The fused cycle's inline check of a step_one torque list stops the run with the general
    path's one line (``_Loop._commands``), at the same cycle."""
    setup = _setup("ets6", 3.0)
    calls = []
    real = cl._run_one
    monkeypatch.setattr(cl, "_run_one", lambda *a: calls.append(1) or real(*a))
    msgs = []
    for fused in (True, False):
        with pytest.raises(ParameterError, match=match) as info:
            run_closed_loop(setup, _OneRunTorque(values), Exact(), fused=fused)
        msgs.append(str(info.value))
    assert calls == [1]  # the first run on the fused path, the second not
    assert msgs[0] == msgs[1]


def test_the_fused_path_takes_a_finite_step_one_torque_as_the_general_path(monkeypatch) -> None:
    setup = _setup("ets6", 20.0)
    ctl = _OneRunTorque([0.02, -0.01, 0.015])
    calls = []
    real = cl._run_one
    monkeypatch.setattr(cl, "_run_one", lambda *a: calls.append(1) or real(*a))
    fused = run_closed_loop(setup, ctl, Exact())
    general = run_closed_loop(setup, ctl, Exact(), fused=False)
    assert calls == [1]
    counts = [fused.columns.index(f"thruster_counts_{i}") for i in range(1, 7)]
    assert fused.data[:, 0, counts].any()  # the thrusters fired
    assert np.array_equal(fused.data, general.data, equal_nan=True)
