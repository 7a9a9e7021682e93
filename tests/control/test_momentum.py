"""Momentum management (flexctl.control.momentum): the rules on crafted measurements, and closed
loops of the ETS-VI wheel mode under a constant disturbance torque, with and without unloading.

References: the wheel momentum computed here from the telemetry's wheel speeds and the spin axes;
the total angular momentum balance (its change = disturbance impulse + the thrusters' impulse
computed here from the telemetry's PWM counts, nominal thrust, no dispersion); the PWM rules of
the spec (minimum 30 counts, even counts, at most 250).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flexctl.actuators.thrusters import unit_torque_matrix
from flexctl.control.modes import make_controller
from flexctl.control.momentum import (
    MomentumManagement,
    MomentumManager,
    parse_momentum_management,
    stored_momentum,
)
from flexctl.errors import ParameterError
from flexctl.loop import Scenario, make_integrator, make_setup, run_closed_loop
from flexctl.loop.protocol import Commands, CommandsOne, Measurements, MeasurementsOne
from flexctl.loop.scenario import Disturbance
from flexctl.spacecraft import ets6_description

DIST = np.array([0.008, -0.010, 0.008])  # N m, from t = 0
DURATION = 500.0
RULES = MomentumManagement(threshold_nms=1.0, release_nms=0.3, unload_torque_nm=0.05)
H_COLS = ["h_total_roll_nms", "h_total_pitch_nms", "h_total_yaw_nms"]


@pytest.fixture(scope="module")
def runs():
    desc = ets6_description()
    sc = dataclasses.replace(Scenario(), duration_s=DURATION, thruster_force_dispersion=0.0,
                             disturbances=(Disturbance("step", 0.0, tuple(DIST)),))
    setup = make_setup(desc, sc)
    out = {"setup": setup}
    for name in ("plain", "managed"):
        ctl = make_controller("wheel", setup)
        if name == "managed":
            ctl = MomentumManager.from_setup(setup, ctl, RULES)
        out[name] = run_closed_loop(setup, ctl, make_integrator("exact", sc)).frame(run=0)
    return out


def _h(frame, setup):
    w = frame[[f"wheel_speed_rpm_{i}" for i in range(1, 5)]].to_numpy() * np.pi / 30.0
    return stored_momentum(w, setup.wheels.distribution, setup.wheels.inertia)


def test_without_unloading_the_wheels_store_the_disturbance(runs):
    h = _h(runs["plain"], runs["setup"])
    # nearly all of the disturbance impulse ends up in the wheels (measured 3.96 / 5.03 / 3.96)
    np.testing.assert_allclose(h[-1], DIST * DURATION, rtol=0.03)
    assert np.all(np.abs(h).max(axis=0) > 3.0 * RULES.threshold_nms)


def test_unloading_holds_the_momentum_near_the_threshold(runs):
    h = _h(runs["managed"], runs["setup"])
    peak = np.abs(h).max(axis=0)
    # measured 1.075 / 1.008 / 1.039 N m s: a little over, the time the unloading torque
    # (0.05 N m) needs to overcome the disturbance (0.01 N m) and the tachometer's average
    assert np.all(peak <= RULES.threshold_nms + 0.15), peak
    assert np.all(peak >= RULES.threshold_nms)  # it did reach the threshold: unloading ran
    speeds = runs["managed"][[f"wheel_speed_rpm_{i}" for i in range(1, 5)]].to_numpy()
    assert np.abs(speeds).max() < 0.5 * np.min(runs["setup"].wheels.max_speed_rpm)


def test_the_pwm_rules_hold_for_the_unloading_pulses(runs):
    c = runs["managed"][[f"thruster_counts_{i}" for i in range(1, 7)]].to_numpy()
    nz = c[c != 0]
    assert nz.size > 50  # measured 289 pulses
    assert nz.min() >= 30 and nz.max() <= 250 and np.all(nz % 2 == 0)
    assert np.count_nonzero(runs["plain"][[f"thruster_counts_{i}" for i in range(1, 7)]]
                            .to_numpy()) == 0


def test_angular_momentum_balance_with_the_thrusters(runs):
    """Total momentum change = disturbance impulse + sum over the pulses of counts x 1 ms x
    (nominal thrust x torque per newton)."""
    setup, fr = runs["setup"], runs["managed"]
    thr = setup.thrusters
    counts = fr[[f"thruster_counts_{i}" for i in range(1, 7)]].to_numpy()
    # the counts of the last row fire after the run's end
    impulse_thr = unit_torque_matrix(thr) @ (thr.nominal_force * 1e-3 * counts[:-1].sum(axis=0))
    H = fr[H_COLS].to_numpy()
    change = H[-1] - H[0]
    want = DIST * DURATION + impulse_thr
    np.testing.assert_allclose(change, want, rtol=0, atol=0.01 * np.abs(impulse_thr).max())
    assert np.all(np.abs(impulse_thr) > 2.5)  # the thrusters took out most of it


def test_unloading_does_not_disturb_the_attitude(runs):
    """The feedforward takes the unloading torque off the wheels: the attitude error after the
    first settling is the plain run's (measured worst 0.0335 vs 0.0279 deg roll in 200-300 s)."""
    def err(fr):
        t = fr["t_s"].to_numpy()
        e = np.abs(fr[["roll_deg", "pitch_deg", "yaw_deg"]].to_numpy()
                   - fr[["roll_cmd_deg", "pitch_cmd_deg", "yaw_cmd_deg"]].to_numpy())
        return e[t >= 200.0].max(axis=0)
    assert np.all(err(runs["managed"]) <= 1.3 * err(runs["plain"]) + 0.002)


# ------------------------------------------------------------------------------ the rules alone
class _Inner:
    row_independent = True

    def initial_state(self, n):
        return np.zeros((n, 1))

    def step(self, state, meas):
        return Commands(wheel_torque_nm=np.full((meas.rate_rad_s.shape[0], 3), 0.01)), state + 1


def _meas(h_body, J=0.0164):
    axes = np.eye(3)
    w = np.asarray(h_body, dtype=float)[None, :] / J  # one wheel per body axis
    z = np.zeros((1, 3))
    return Measurements(t_s=0.0, attitude_rad=z, rate_rad_s=z, command_rad=z,
                        wheel_speed_rad_s=w @ axes, command_rate_rad_s=z), axes


def test_hysteresis_sign_and_feedforward():
    rules = MomentumManagement(threshold_nms=[1.0, 2.0, 1.0], release_nms=0.5,
                               unload_torque_nm=[0.05, 0.04, 0.04])
    m0, axes = _meas([0.0, 0.0, 0.0])
    mm = MomentumManager(_Inner(), rules, axes, 0.0164)
    st = mm.initial_state(1)
    sequence = [([1.2, 1.5, -1.1], [True, False, True]),   # over the roll / yaw thresholds
                ([0.8, 2.1, -0.7], [True, True, True]),    # between: keeps going; pitch over
                ([0.4, 1.0, -0.6], [False, True, True]),   # roll below release
                ([0.6, 0.4, -0.4], [False, False, False])]
    for h, want in sequence:
        meas, _ = _meas(h)
        cmds, st = mm.step(st, meas)
        assert st[1][0].tolist() == want
        exp = np.where(want, -np.sign(h) * rules.unload_torque_nm, 0.0)
        np.testing.assert_allclose(cmds.thruster_torque_nm[0], exp, rtol=0, atol=1e-15)
        np.testing.assert_allclose(cmds.wheel_torque_nm[0] + cmds.thruster_torque_nm[0], 0.01,
                                   rtol=0, atol=1e-15)  # net body torque = inner command
    assert st[0][0, 0] == 4  # the inner state was carried
    no_ff = MomentumManager(_Inner(), dataclasses.replace(rules, feedforward=False), axes,
                            0.0164)
    meas, _ = _meas([1.5, 0.0, 0.0])
    cmds, _ = no_ff.step(no_ff.initial_state(1), meas)
    np.testing.assert_allclose(cmds.wheel_torque_nm[0], 0.01)
    assert cmds.thruster_torque_nm[0, 0] == -0.05


def test_one_run_rules_are_the_batch_rows():
    """The one-row path of step (floats) against the array path (a batch of 8 rows): the
    commands and flags of every row bit-identical to that row stepped alone, over a random walk
    of the momentum across the thresholds (both signs, both feedforward settings)."""
    rng = np.random.default_rng(3)
    rules = MomentumManagement(threshold_nms=[1.0, 2.0, 1.0], release_nms=0.5,
                               unload_torque_nm=[0.05, 0.04, 0.03])
    axes = np.eye(3)
    J = 0.0164
    for ff in (True, False):
        mm = MomentumManager(_Inner(), dataclasses.replace(rules, feedforward=ff), axes, J)
        h = rng.uniform(-2.5, 2.5, size=(8, 3))
        st_b = mm.initial_state(8)
        st_1 = [mm.initial_state(1) for _ in range(8)]
        seen = set()
        for i in range(60):
            h = h + rng.normal(0.0, 0.4, size=h.shape)
            if i % 10 == 9:  # exactly at the release level (an active axis keeps going)
                h = np.where(h > 0.0, 0.5, -0.5)
            z = np.zeros((8, 3))
            meas = Measurements(t_s=0.0, attitude_rad=z, rate_rad_s=z, command_rad=z,
                                wheel_speed_rad_s=(h / J) @ axes, command_rate_rad_s=z)
            cmds, st_b = mm.step(st_b, meas)
            for r in range(8):
                m1, _ = _meas(h[r], J)
                c1, st_1[r] = mm.step(st_1[r], m1)
                assert st_1[r][1].tolist() == st_b[1][r: r + 1].tolist()
                assert c1.thruster_torque_nm.tobytes() == cmds.thruster_torque_nm[r].tobytes()
                assert c1.wheel_torque_nm.tobytes() == cmds.wheel_torque_nm[r].tobytes()
                seen.update(zip(np.sign(h[r]).tolist(), st_1[r][1][0].tolist(), strict=True))
        assert {(1.0, True), (-1.0, True), (1.0, False), (-1.0, False)} <= seen


def test_one_run_float_law_is_step_bit_for_bit():
    """``step_one_commands`` (one run on floats, the loop's fused path) against ``step`` on the
    same run as one-row arrays, around the ETS-VI PD wheel law and its four-wheel pyramid: the
    thruster and wheel commands and the flags bit-identical over a random walk of the wheel
    speeds across the thresholds (both signs, at the release level, both feedforward
    settings); None for an inner controller without ``step_one``."""
    setup = make_setup(ets6_description())
    wh = setup.wheels
    rng = np.random.default_rng(5)
    axes = np.asarray(wh.distribution)
    pinv = np.linalg.pinv(wh.inertia * axes)  # body momentum -> wheel speeds
    for ff in (True, False):
        mm = MomentumManager.from_setup(setup, make_controller("pd-wheel", setup),
                                        dataclasses.replace(RULES, feedforward=ff))
        one = mm.step_one_commands
        st_a, st_f = mm.initial_state(1), mm.initial_state(1)
        h = rng.uniform(-1.5, 1.5, size=3)
        seen = set()
        for i in range(80):
            h = h + rng.normal(0.0, 0.3, size=3)
            if i % 10 == 9:  # at the release level (an active axis keeps going)
                h = np.where(h > 0.0, 0.3, -0.3)
            w = (pinv @ h)[None, :]
            att, rate, cmd = (rng.normal(0.0, 1e-3, size=(1, 3)) for _ in range(3))
            meas = Measurements(t_s=0.25 * i, attitude_rad=att, rate_rad_s=rate,
                                command_rad=cmd, wheel_speed_rad_s=w)
            ca, st_a = mm.step(st_a, meas)
            cf, st_f = one(st_f, MeasurementsOne(0.25 * i, att[0].tolist(), rate[0].tolist(),
                                                 cmd[0].tolist(), None, w[0].tolist()))
            assert isinstance(cf, CommandsOne) and cf.thruster_on_time_s is None
            assert st_f[1] == st_a[1][0].tolist()
            assert np.array(cf.thruster_torque_nm).tobytes() == ca.thruster_torque_nm[0].tobytes()
            assert np.array(cf.wheel_torque_nm).tobytes() == ca.wheel_torque_nm[0].tobytes()
            hs = stored_momentum(w, axes, wh.inertia)[0]
            seen.update(zip(np.sign(hs).tolist(), st_f[1], strict=True))
        assert {(1.0, True), (-1.0, True), (1.0, False), (-1.0, False)} <= seen
    assert MomentumManager(_Inner(), RULES, np.eye(3), 0.0164).step_one_commands is None


def test_fused_one_run_with_unloading_is_the_general_path(runs):
    """The managed run of the fixture (fused path: ``step_one_commands``) byte for byte the
    general path's (``fused=False``: ``step`` on one-row arrays), the unloading having fired."""
    setup = runs["setup"]
    tels = [run_closed_loop(setup, MomentumManager.from_setup(
        setup, make_controller("wheel", setup), RULES), make_integrator("exact", setup.scenario),
        fused=f).data for f in (True, False)]
    assert tels[0].tobytes() == tels[1].tobytes()
    cols = [c.startswith("thruster_counts_") for c in runs["managed"].columns]
    assert np.count_nonzero(runs["managed"].loc[:, cols].to_numpy()) > 0


def test_stored_momentum_of_the_ets6_pyramid():
    setup = make_setup(ets6_description())
    wh = setup.wheels
    w = np.array([[100.0, -50.0, 20.0, 0.0]])
    np.testing.assert_allclose(stored_momentum(w, wh.distribution, wh.inertia)[0],
                               wh.inertia * np.asarray(wh.distribution) @ w[0], rtol=1e-14)


def test_bad_rules_and_keys():
    with pytest.raises(ParameterError, match="release_nms"):
        MomentumManagement(threshold_nms=1.0, release_nms=1.0)
    with pytest.raises(ParameterError, match="unload_torque_nm"):
        MomentumManagement(unload_torque_nm=[0.1, -0.1, 0.1])
    with pytest.raises(ParameterError, match="threshold_nms"):
        MomentumManagement(threshold_nms=float("nan"))
    with pytest.raises(ParameterError, match="feedforward"):
        MomentumManagement(feedforward="yes")
    with pytest.raises(ParameterError, match="momentum_management.limit"):
        parse_momentum_management({"limit": 3.0})
    r = parse_momentum_management({"threshold_nms": [3.0, 2.0, 3.0], "feedforward": False})
    assert r.threshold_nms.tolist() == [3.0, 2.0, 3.0] and r.feedforward is False

    class Thr(_Inner):
        def step(self, state, meas):
            return Commands(thruster_torque_nm=np.zeros((1, 3))), state
    meas, axes = _meas([0.0, 0.0, 0.0])
    with pytest.raises(ParameterError, match="wheel_torque_nm"):
        MomentumManager(Thr(), RULES, axes, 0.0164).step((np.zeros((1, 1)),
                                                          np.zeros((1, 3), bool)), meas)
