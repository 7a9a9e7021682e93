"""Runtime controllers: matrix step, float32 arithmetic, short nonlinear runs (step requirement)."""

from __future__ import annotations

import numpy as np
import pytest

from flexctl.control import lac_hac, lqg
from flexctl.control.controllers import StateSpaceController
from flexctl.control.evaluate import first_step_metrics, run_mode
from flexctl.control.requirements import Requirements
from flexctl.errors import ParameterError
from flexctl.ets6.controller import Measurements
from flexctl.spacecraft import ets6_description


def _meas(rng, n=2):
    z = np.zeros((n, 3))
    return Measurements(t_s=0.0, attitude_rad=rng.normal(size=(n, 3)) * 1e-3,
                        rate_rad_s=rng.normal(size=(n, 3)) * 1e-4,
                        command_rad=np.full((n, 3), 1e-3), pitch_sensor_rad=z[:, 0],
                        riga_rate_rad_s=z[:, 0], pacc_m_s2=np.zeros((n, 6)),
                        wheel_speed_rad_s=np.zeros((n, 4)))


def test_step_is_the_state_space_update_and_float32_close():
    import dataclasses

    ctl, _ = lqg.design(ets6_description(), analyse=False)
    ctl = dataclasses.replace(ctl, reference_tau_s=0.0)
    rng = np.random.default_rng(0)
    c64 = StateSpaceController(ctl)
    c32 = StateSpaceController(ctl, np.float32)
    x = rng.normal(size=(2, ctl.n_states)) * 1e-3
    m = _meas(rng)
    cmds, new = c64.step(x, m)
    y = np.hstack([m.attitude_rad - m.command_rad, m.rate_rad_s])
    np.testing.assert_allclose(new, x @ ctl.A.T + y @ ctl.B.T, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(cmds.thruster_torque_nm, x @ ctl.C.T, rtol=1e-12)
    c2, n2 = c32.step(x.astype(np.float32), m)
    assert n2.dtype == np.float32
    assert cmds.thruster_torque_nm is not None and c2.thruster_torque_nm is not None
    np.testing.assert_allclose(c2.thruster_torque_nm, cmds.thruster_torque_nm, rtol=1e-4,
                               atol=1e-9)
    with pytest.raises(ParameterError, match="controller.dtype"):
        StateSpaceController(ctl, np.int32)


def test_wheel_controller_sends_wheel_torque():
    ctl, _ = lac_hac.design(ets6_description(), analyse=False)
    c = StateSpaceController(ctl)
    cmds, _ = c.step(c.initial_state(2), _meas(np.random.default_rng(1)))
    assert cmds.thruster_torque_nm is None and cmds.wheel_torque_nm is not None


SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def short_runs():
    """First-step metrics of 300 s runs, per mode, for three noise seeds."""
    out = {}
    for mode in ("lqg", "freqshape", "wheel"):
        out[mode] = []
        for seed in SEEDS:
            _, tel = run_mode(mode, duration_s=300.0, seed=seed)
            out[mode].append(first_step_metrics(tel.frame()))
    return out


@pytest.mark.parametrize("mode", ["lqg", "freqshape", "wheel"])
def test_step_requirement_in_the_nonlinear_runs(short_runs, mode):
    """Roll/yaw: every seed. Pitch: its 0.01 deg band is noise-limited (pitch-filter estimate
    error rms ~0.0033 deg), so the median over the seeds is checked (docs/control.md)."""
    req = Requirements()
    limit = req.settle_time_s("wheels" if mode == "wheel" else "thrusters")
    for run in short_runs[mode]:
        for ax in ("roll", "yaw"):
            assert run[ax]["settling_time_s"] < limit
        for ax in ("roll", "pitch", "yaw"):
            assert run[ax]["overshoot_pct"] <= req.max_overshoot_pct
    pitch = sorted(r["pitch"]["settling_time_s"] or np.inf for r in short_runs[mode])
    assert pitch[len(pitch) // 2] < limit


def test_freqshape_overshoots_more_than_lqg_on_roll_and_yaw(short_runs):
    """The source's finding in the nonlinear runs: frequency shaping slightly worse."""
    for fs, lq in zip(short_runs["freqshape"], short_runs["lqg"], strict=True):
        for ax in ("roll", "yaw"):
            assert fs[ax]["overshoot_pct"] > lq[ax]["overshoot_pct"]


def test_prefilter_state_and_unit_dc_gain():
    ctl, _ = lqg.design(ets6_description(), analyse=False)
    c = StateSpaceController(ctl)
    assert c.initial_state(1).shape == (1, ctl.n_states + 6)
    from flexctl.control.loop import reference_filter

    fa, fb, fc = reference_filter(20.0, 0.25)
    dc = fc @ np.linalg.solve(np.eye(2) - fa, fb)
    assert dc[0, 0] == pytest.approx(1.0, rel=1e-12)
    # the runtime prefilter = the filter run on the command: after a long constant command the
    # controller sees zero error at zero attitude error
    rng = np.random.default_rng(5)
    m = _meas(rng, 1)
    x = c.initial_state(1)
    xr = np.zeros(2)
    for _ in range(5):
        _, x = c.step(x, m)
        xr = fa @ xr + fb[:, 0] * m.command_rad[0, 0]
    np.testing.assert_allclose(x[0, ctl.n_states:ctl.n_states + 2], xr, rtol=1e-12)
