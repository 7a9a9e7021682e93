"""A day in orbit (issue 12) in the closed loop: turning drives as the continuous time-varying
plant, the scenario's environment, momentum management, the scheduled modes, the ``day`` preset.

References written here: ``solve_ivp`` (DOP853) on ``M(gamma(t)) z'' + D z' + K z = B u`` with
``M`` from the trigonometric mass-matrix function, replaying the loop's own inputs (with the
norm bound of tests/sim/test_varying.py); the angular momentum balance against the integral of
the solar-pressure torque computed here; the closed form of an inertially fixed momentum seen
from the turning Earth-pointing frame; the thresholds of the unloading rules read from the
telemetry; the turning reference's ramp.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from tests.environment.test_momentum import _inertial_momentum
from tests.sim.test_varying import PERIOD, _global_bound, _reference

from flexctl.control.modes import MODES, make_controller, mode_actuator
from flexctl.control.requirements import Requirements
from flexctl.environment import EnvironmentScenario, srp_history
from flexctl.errors import ParameterError
from flexctl.loop import Scenario, default_schedule, make_integrator, make_setup, run_closed_loop
from flexctl.loop.scenario import parse_scenario, preset_scenario
from flexctl.sim import Exact, SimState, simulate
from flexctl.spacecraft import ets6_description, mass_matrix_function

TURN = 2 * math.pi / 86400.0
#: Hold requirement over a run outside the settling windows [deg] (roll, pitch, yaw): the
#: settling band (0.01 deg), pitch twice it -- the pitch filter's noise alone (sigma
#: 0.0033 deg, docs/control.md "Noise floor") leaves the band now and then over hours.
HOLD_DEG = (0.01, 0.02, 0.01)


@pytest.fixture(scope="module")
def desc():
    return ets6_description()


def _zero_commands(duration: float):
    return default_schedule(duration, sequence_deg=(0.0,), repeat=False)


def _run(setup, mode, **kw):
    return run_closed_loop(setup, make_controller(mode, setup),
                           make_integrator("exact", setup.scenario), **kw)


# ------------------------------------------------------------------------- turning drives
def test_turning_drives_keep_the_per_cycle_model_by_default(desc):
    sc = Scenario(duration_s=10.0, paddle_rate_deg_per_day=360.0)
    assert make_setup(desc, sc).varying is None  # golden cases pd-rotating-60, ...: unchanged
    assert make_setup(desc, sc.replace(drive_model="continuous")).varying is not None
    env = parse_scenario({"scenario": {"duration_s": 10.0}, "environment": {},
                          "paddle": {"rate_deg_per_day": 360.0}})
    assert make_setup(desc, env).varying is not None
    with pytest.raises(ParameterError, match="scenario.drive_model"):
        parse_scenario({"scenario": {"drive_model": "smooth"}})


def test_continuous_loop_matches_solve_ivp_replay_within_the_derived_bound(desc):
    """PD on the thrusters, a quarter turn at 960x one turn a day (90 deg in 90 s): the
    loop's attitude and modal coordinates at every cycle against ``solve_ivp`` replaying the
    loop's captured inputs; the error within the norm bound of the second-order Dyson term
    carried by the period maps (and far below the per-cycle model's frozen-angle error)."""
    rate = math.radians(90.0) / 90.0
    sc = Scenario(duration_s=90.0, commands=default_schedule(90.0, sequence_deg=(0.05,)),
                  paddle_rate_deg_per_day=math.degrees(rate) * 86400.0,
                  drive_model="continuous", sensor_noise=False)
    setup = make_setup(desc, sc)
    tel = _run(setup, "pd", capture_inputs=True)
    sched = tel.inputs
    assert sum(int(np.count_nonzero(p.amp)) for p in sched) > 10  # thrusters fired
    ets6 = {"mf": mass_matrix_function(desc), "D": setup.plant0.model.D,
            "K": setup.plant0.model.K,
            "Bq": setup.plant0.model.B_ft @ _input_map(setup)}
    ref = _reference(ets6, rate, np.zeros(40), sched)
    f = tel.frame(0)
    got = np.column_stack([np.radians(f[[f"{a}_deg" for a in ("roll", "pitch", "yaw")]]),
                           f[[c for c in f.columns if c.startswith("eta_")]]])
    err = np.max(np.abs(got - ref[:, 3:20]), axis=1)
    prop = Exact().prepare(setup.varying, setup.clock)

    class _Res:  # the states _global_bound carries: the reference's
        x = ref[:, None, :]

    bound, _ = _global_bound(prop, _Res, sched)
    assert np.max(err) <= bound + 1e-12 * np.max(np.abs(ref))
    assert np.max(err) < 1e-4 * np.max(np.abs(ref[:, 3:6]))
    # the per-cycle model (frozen angle over each cycle) is off by far more: the check has teeth
    per_cycle = _run(make_setup(desc, sc.replace(drive_model="per_cycle")), "pd").frame(0)
    assert np.max(np.abs(np.radians(per_cycle["roll_deg"]) - ref[:, 3])) > 10 * np.max(err)


@pytest.mark.parametrize("mode, environment", [
    ("pd", True), ("pd-wheel", True), ("wheel", True), ("lqg-scheduled", True),
    pytest.param("wheel-scheduled", True, marks=pytest.mark.slow),  # its design: ~40 s
    ("pd", False), ("pd-wheel", False)])
def test_the_fused_varying_path_is_the_general_path_bit_for_bit(desc, mode, environment):
    """One run on the continuous time-varying plant: the fused path (``_run_one`` with the
    varying propagator: ``cycle_one`` and ``propagate_pulses_one``) against the general one
    (``fused=False``: ``simulate`` with ``cycle``), byte for byte: the day preset's first 120 s
    (the first step, thrusters firing, the environment's input, momentum management in the
    wheel modes, the scheduled controllers' ``step_one`` across their angle bins) and,
    without ``[environment]``, the continuous drive alone (the cycles whose input is only
    pulses); a batch of two seeds: each row the run alone, and a rerun the same."""
    if environment:
        sc = preset_scenario("day").replace(duration_s=120.0)
    else:
        sc = Scenario(duration_s=120.0, paddle_rate_deg_per_day=360.0,
                      drive_model="continuous")
    setup = make_setup(desc, sc)
    assert setup.varying is not None and (setup.environment is not None) == environment
    tel = _run(setup, mode)
    fused = tel.data
    general = _run(setup, mode, fused=False).data
    assert fused.tobytes() == general.tobytes()
    counts = [c.startswith("thruster_counts_") for c in tel.columns]
    if mode_actuator(mode) == "wheels":
        wheels = [c.startswith("wheel_speed_rpm_") for c in tel.columns]
        assert np.count_nonzero(fused[:, 0, wheels]) > 0  # the wheels turned
    else:
        assert np.count_nonzero(fused[:, 0, counts]) > 0  # thrusters fired
    if mode == "pd" and environment:
        batch = _run(setup, mode, seeds=[sc.seed, sc.seed + 1]).data
        other = run_closed_loop(setup, make_controller(mode, setup),
                                make_integrator("exact", sc), seeds=[sc.seed + 1]).data
        assert batch[:, :1].tobytes() == fused.tobytes()
        assert batch[:, 1:].tobytes() == other.tobytes()
        assert _run(setup, mode).data.tobytes() == fused.tobytes()


def _input_map(setup):
    """Generalised forces per unit input: thrusters (force, torque) then the body torque."""
    from flexctl.actuators.thrusters import unit_force_matrix, unit_torque_matrix

    w = np.zeros((6, 9))
    w[:3, :6] = unit_force_matrix(setup.thrusters)
    w[3:, :6] = unit_torque_matrix(setup.thrusters)
    w[3:, 6:] = np.eye(3)
    return w


# ---------------------------------------------------------------------------- environment
def test_closed_loop_momentum_balance_with_solar_pressure(desc):
    """Wheels hold the attitude (pd-wheel, zero command), paddles turning once a day, solar
    pressure and drive-rate terms, inertial reference: the change of body + paddle + spin +
    wheel momentum over 1000 s equals the SRP impulse computed here (srp_history at the cycle
    midpoints), to the terms the linear model leaves out."""
    dur = 1000.0
    sc = parse_scenario({"scenario": {"duration_s": dur},
                         "commands": {"step_sequence_deg": [0.0], "repeat": False},
                         "paddle": {"rate_deg_per_day": 360.0},
                         "dispersions": {"sensor_noise": False},
                         "environment": {"preset": "ets6", "orbit_frame": False,
                                         "gravity_gradient": False}})
    setup = make_setup(desc, sc)
    tel = _run(setup, "pd-wheel", capture_inputs=True)
    # the states from a replay of the loop's inputs (the same propagation, every state)
    res = simulate(setup.varying, Exact(), None, duration_ticks=sc.n_cycles * PERIOD,
                   period_ticks=PERIOD, schedule=tel.inputs,
                   state=SimState(0, np.zeros((1, 40)), Exact().prepare(setup.varying,
                                                                        setup.clock)))
    f = tel.frame(0)
    assert np.allclose(np.radians(f["pitch_deg"]), res.x[:, 0, 4], rtol=0, atol=1e-15)
    mf = mass_matrix_function(desc)
    speeds = f[[c for c in f.columns if c.startswith("wheel_speed_rpm_")]].to_numpy()
    h_w = speeds * (math.pi / 30.0) @ setup.wheels.momentum_matrix
    g = math.pi + TURN * f["t_s"].to_numpy()
    H0 = _inertial_momentum(desc, mf, g[0], res.x[0, 0], TURN) + h_w[0]
    H1 = _inertial_momentum(desc, mf, g[-1], res.x[-1, 0], TURN) + h_w[-1]
    t_mid = (np.arange(sc.n_cycles) + 0.5) * 0.25
    srp = srp_history(desc, setup.environment, EnvironmentScenario(), t_mid,
                      {"paddles": math.pi + TURN * t_mid})
    impulse = srp.torque.sum(axis=0) * 0.25
    resid = H1 - H0 - impulse
    # left out by the linear model: theta x dh_s/dt and theta x (wheel reaction)
    th = np.abs(res.x[:, 0, 3:6]).max()
    dh = np.abs(np.diff(h_w, axis=0)).sum() + 1e-9 * dur
    tol = 2.0 * th * dh + 1e-10
    assert np.all(np.abs(resid) <= tol), (resid, tol, impulse)
    assert np.linalg.norm(impulse) > 100 * tol  # the check has teeth
    # the wheels stored the impulse (body momentum small)
    assert np.allclose(h_w[-1] - h_w[0], impulse, rtol=0.02, atol=1e-3)


def test_wheel_momentum_in_the_turning_frame_follows_the_closed_form(desc):
    """Earth-pointing frame, wheels spun up to 0.7 N m s about roll and yaw, no external
    torque: the inertially fixed momentum seen from the frame turning at omega_r = (0, -n, 0)
    is h(t) = (h1 cos n t + h3 sin n t, 0, h3 cos n t - h1 sin n t); the wheels carry it (the
    attitude is held)."""
    dur = 1800.0
    setup0 = make_setup(desc)
    wp = setup0.wheels
    h0 = np.array([0.7, 0.0, 0.7])
    speeds = np.linalg.pinv(wp.momentum_matrix.T) @ h0  # rad/s, least-norm
    sc = parse_scenario({"scenario": {"duration_s": dur},
                         "commands": {"step_sequence_deg": [0.0], "repeat": False},
                         "initial": {"wheel_speed_rpm": (speeds * 30.0 / math.pi).tolist()},
                         "dispersions": {"sensor_noise": False},
                         "environment": {"preset": "ets6", "srp": False,
                                         "gravity_gradient": False}})
    setup = make_setup(desc, sc)
    assert setup.varying is None and setup.torque_bias is not None  # fixed drives
    f = _run(setup, "pd-wheel").frame(0)
    t = f["t_s"].to_numpy()
    w = f[[c for c in f.columns if c.startswith("wheel_speed_rpm_")]].to_numpy()
    h = w * (math.pi / 30.0) @ wp.momentum_matrix
    n = desc.orbit.rate_rad_s
    c, s_ = np.cos(n * t), np.sin(n * t)
    want = np.column_stack([h0[0] * c + h0[2] * s_, np.zeros_like(t), h0[2] * c - h0[0] * s_])
    # the body's share: I (rate relative to the frame) plus the I omega_r bias change
    inertia = np.diag(setup.plant0.model.inertia)
    rates = np.radians(f[[f"{a}_rate_deg_s" for a in ("roll", "pitch", "yaw")]].to_numpy())
    body = float(np.max(np.abs(rates) * inertia))
    sel = t >= 600.0
    err = np.abs(h[sel] - want[sel])
    assert np.max(err[:, [0, 2]]) <= 2 * body + 5e-3, (np.max(err, axis=0), body)
    turned = np.abs(want[-1] - h0)[[0, 2]]  # 0.09 N m s each, against the tolerance above
    assert np.all(np.abs(h[-1] - want[-1])[[0, 2]] < 0.1 * turned)


# ----------------------------------------------------------------- momentum management
def _mm_run(desc, table, dur=600.0):
    data = {"scenario": {"duration_s": dur},
            "commands": {"step_sequence_deg": [0.0], "repeat": False},
            "disturbances": [{"kind": "step", "t_s": 0.0, "torque_nm": [0.003, 0.0, 0.0]}],
            "dispersions": {"sensor_noise": False, "thruster_force": 0.0}}
    if table is not None:
        data["momentum_management"] = table
    setup = make_setup(desc, parse_scenario(data))
    f = _run(setup, "pd-wheel").frame(0)
    w = f[[c for c in f.columns if c.startswith("wheel_speed_rpm_")]].to_numpy()
    h = w * (math.pi / 30.0) @ setup.wheels.momentum_matrix
    counts = f[[c for c in f.columns if c.startswith("thruster_counts_")]].to_numpy().sum(axis=1)
    return f, h, counts


def test_unloading_fires_only_past_the_threshold(desc):
    thr, rel = 0.8, 0.3
    f, h, counts = _mm_run(desc, {"threshold_nms": thr, "release_nms": rel})
    # the manager reads the tachometers' cycle-average speed: within one cycle's change and
    # one pulse per cycle (per wheel) of the exact end-of-cycle speed logged here
    wp = make_setup(desc).wheels
    pulse = np.asarray(wp.inertia) * 2 * math.pi / (np.asarray(wp.tacho_pulses_per_rev) * 0.25)
    margin = np.max(np.abs(np.diff(h[:, 0]))) + float(
        np.sum(pulse * np.abs(wp.momentum_matrix[:, 0])))
    first_fire = int(np.flatnonzero(counts)[0])
    first_cross = int(np.flatnonzero(np.abs(h[:, 0]) > thr - margin)[0])
    assert first_fire >= first_cross
    assert np.all(counts[:first_cross] == 0)
    # (the first pulse may come a few cycles after the start: the PWM collects the 0.05 N m
    # command below its minimum pulse in the residue, while the wheels already unload)
    assert np.max(np.abs(h[:, 0])) < thr + 0.1  # unloading holds it near the threshold
    assert np.min(np.abs(h[first_fire:, 0])) < rel + margin  # unloaded down to the release
    _, h_off, counts_off = _mm_run(desc, None)
    assert not counts_off.any() and np.max(np.abs(h_off[:, 0])) > 1.5  # 0.003 N m x 600 s
    _, _, counts_high = _mm_run(desc, {"threshold_nms": 5.0, "release_nms": 1.0})
    assert not counts_high.any()  # never past the threshold: never fires


def test_momentum_management_keys_are_checked(desc):
    sc = parse_scenario({"scenario": {"duration_s": 1.0},
                         "momentum_management": {"threshold": 1.0}})
    with pytest.raises(ParameterError, match="momentum_management.threshold"):
        make_controller("pd-wheel", make_setup(desc, sc))
    pd = make_controller("pd", make_setup(desc, sc.replace(momentum_management=None)))
    assert type(pd).__name__ == "PDController"


# -------------------------------------------------------------------- turning reference
@pytest.mark.parametrize("mode", ["lqg", "wheel"])
def test_state_space_modes_follow_the_turning_pitch_reference(desc, mode):
    """``[pitch_reference] orbit_rate = true``: the command turns at the orbit rate; the
    prefilter's ramp lag would be 2 x 20 s x n = 0.167 deg. Held within the hold band after
    each step's settling window."""
    dur = 600.0
    sc = Scenario(duration_s=dur, commands=default_schedule(dur), pitch_orbit_reference=True,
                  sensor_noise=False)
    f = _run(make_setup(desc, sc), mode).frame(0)
    t = f["t_s"].to_numpy()
    err = (f["pitch_deg"] - f["pitch_cmd_deg"]).to_numpy()
    sel = (t % 300.0) >= 200.0
    lag = 2 * 20.0 * math.degrees(desc.orbit.rate_rad_s)
    assert np.max(np.abs(err[sel])) < HOLD_DEG[1] < lag / 5


# ---------------------------------------------------------------------- registry, preset
def test_scheduled_modes_are_registered_and_refuse_a_spacecraft_without_a_drive():
    from flexctl._names import MODE_ACTUATORS
    from flexctl.spacecraft import preset_description

    assert set(MODE_ACTUATORS) == set(MODES)  # the command line's --mode choices
    for m in ("lqg-scheduled", "freqshape-scheduled", "wheel-scheduled"):
        assert m in MODES
        with pytest.raises(ParameterError, match="needs exactly one drive"):
            make_controller(m, make_setup(preset_description("boomsat")))


def test_the_day_preset(desc):
    sc = preset_scenario("day")
    assert sc.duration_s == 86400.0 and sc.paddle_rate_deg_per_day == 360.0
    assert sc.environment.day_of_year == 80.0 and sc.environment.local_time_h == 18.0
    setup = make_setup(desc, sc.replace(duration_s=10.0))
    env = setup.environment
    assert env.orbit_frame and env.gravity_gradient and env.drive_rate_terms and env.srp
    assert setup.varying is not None


def _hold(f, window_s):
    """Max |attitude error| per axis outside the settling windows (``window_s`` after each
    command change)."""
    t = f["t_s"].to_numpy()
    cmd = f[[f"{a}_cmd_deg" for a in ("roll", "pitch", "yaw")]].to_numpy()
    changes = np.concatenate([[0.0], t[1:][np.any(np.diff(cmd, axis=0) != 0.0, axis=1)]])
    keep = np.ones(t.size, dtype=bool)
    for c in changes:
        keep &= ~((t >= c) & (t < c + window_s))
    att = f[[f"{a}_deg" for a in ("roll", "pitch", "yaw")]].to_numpy()
    return np.max(np.abs(att - cmd)[keep], axis=0)


def _day(desc, mode, duration):
    setup = make_setup(desc, preset_scenario("day").replace(duration_s=duration))
    f = _run(setup, mode).frame(0)
    # the windows: the summary's 150 s, the wheel modes' settling requirement (200 s)
    req = Requirements()
    hold = _hold(f, max(150.0, req.settle_time_wheels_s if mode_actuator(mode) == "wheels"
                        else req.settle_time_thrusters_s))
    assert np.all(hold <= HOLD_DEG), (mode, hold)
    if setup.wheels is not None:
        w = f[[c for c in f.columns if c.startswith("wheel_speed_rpm_")]].to_numpy()
        assert np.max(np.abs(w)) < min(wh.max_speed_rpm for wh in desc.wheels)
    return f


@pytest.mark.parametrize("mode", ["pd", pytest.param("wheel", marks=pytest.mark.slow)])
def test_an_hour_of_the_day_preset(desc, mode):
    _day(desc, mode, 3600.0)


@pytest.mark.slow
@pytest.mark.parametrize("mode", sorted(MODES))
def test_a_day_in_orbit_per_mode(desc, mode):
    """24 h of the ``day`` preset: the attitude held outside the settling windows, the wheels
    under their speed limit (minutes per mode)."""
    f = _day(desc, mode, 86400.0)
    assert f["t_s"].iloc[-1] == 86400.0


@pytest.mark.slow
def test_scheduled_wheel_mode_is_stable_at_every_degree_on_the_full_plant(desc):
    from flexctl.control.schedule import frozen_radii

    setup = make_setup(desc, Scenario(duration_s=1.0, paddle_rate_deg_per_day=360.0))
    ctl = make_controller("wheel-scheduled", setup)
    r = frozen_radii(desc, ctl.schedule.controller_at, np.arange(360.0))
    assert np.all(r < 1.0), (np.argmax(r), r.max())
