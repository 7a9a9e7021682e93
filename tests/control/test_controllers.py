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
    ctl, _ = lqg.design(ets6_description(), analyse=False)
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


@pytest.fixture(scope="module")
def short_runs():
    out = {}
    for mode in ("lqg", "freqshape", "wheel"):
        _, tel = run_mode(mode, duration_s=300.0)
        out[mode] = first_step_metrics(tel.frame())
    return out


@pytest.mark.parametrize("mode", ["lqg", "freqshape"])
def test_thruster_modes_roll_yaw_settle_within_120_s(short_runs, mode):
    req = Requirements()
    for ax in ("roll", "yaw"):
        assert short_runs[mode][ax]["settling_time_s"] < req.settle_time_thrusters_s


def test_wheel_mode_settles_within_200_s_without_overshoot(short_runs):
    for ax in ("roll", "pitch", "yaw"):
        m = short_runs["wheel"][ax]
        assert m["settling_time_s"] < Requirements().settle_time_wheels_s
        assert m["overshoot_pct"] <= Requirements().max_overshoot_pct


@pytest.mark.xfail(strict=True, reason="thruster modes: roll overshoot 38-45 % "
                   "in the nonlinear runs (see docs/control.md)")
def test_thruster_modes_overshoot_within_30_pct(short_runs):
    for mode in ("lqg", "freqshape"):
        for ax in ("roll", "pitch", "yaw"):
            assert short_runs[mode][ax]["overshoot_pct"] <= 30.0


def test_freqshape_slower_than_lqg_on_roll_and_yaw(short_runs):
    """The source's finding: frequency shaping (no rate feedback) is slightly worse than LQG."""
    for ax in ("roll", "yaw"):
        assert short_runs["freqshape"][ax]["settling_time_s"] > short_runs["lqg"][ax][
            "settling_time_s"]
