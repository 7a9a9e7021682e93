"""Reaction wheels: distribution, speed loop, exact friction/stiction/limit segments, tachometer."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flexctl.actuators import wheels as wh
from flexctl.errors import ParameterError


@pytest.fixture(scope="module")
def params(constants):
    return wh.WheelParams.from_constants(constants)


# --------------------------------------------------------------------------- distribution
def test_distribution_and_pseudo_inverse(params):
    h = params.distribution
    # the tabulated matrix is the pyramid of elevation asin(1/sqrt 3) = 35.26 deg (printed 35.3)
    np.testing.assert_allclose(
        wh.distribution_from_angles(math.degrees(math.asin(1 / math.sqrt(3))), 45.0), h,
        atol=1e-15)
    assert np.max(np.abs(wh.distribution_from_angles(35.3, 45.0) - h)) < 1e-3
    np.testing.assert_allclose(params.pinv, 0.75 * h.T, atol=1e-15)  # (96)
    np.testing.assert_allclose(h @ params.pinv, np.eye(3), atol=1e-15)


def test_bad_parameters_are_named(constants):
    with pytest.raises(ParameterError, match="wheels.inertia"):
        wh.WheelParams.from_constants(constants, inertia=0.0)
    with pytest.raises(ParameterError, match="wheels.distribution"):
        wh.WheelParams.from_constants(constants, distribution=np.ones((3, 4)) / math.sqrt(3))
    with pytest.raises(ParameterError, match="wheels.counts_limit"):
        wh.WheelParams.from_constants(constants, counts_limit=1.5)


# --------------------------------------------------------------------------- speed loop
def test_speed_loop_quantisation_and_sign(params):
    tc = np.array([[0.1, 0.0, 0.0], [0.0, -0.05, 0.02], [3.0, 0.0, 0.0]])
    hc = np.zeros((3, 4))
    wp = np.array([[0.0] * 4, [1.0, -2.0, 0.5, 0.0], [0.0] * 4])
    r = wh.wheel_control_step(hc, tc, wp, params)
    h_new = -0.75 * tc @ params.distribution * 0.25  # (97)-(98) with the sign inversion
    np.testing.assert_allclose(r.momentum_cmd, h_new, atol=1e-16)
    tw = 1.0 * (h_new - 0.0164 * wp)  # (99)
    np.testing.assert_allclose(r.loop_torque, tw, atol=1e-16)
    expect = np.clip(np.round(tw * 1270.0), -127, 127)  # (100), 8-bit
    assert r.counts.tolist() == expect.astype(int).tolist()
    np.testing.assert_allclose(r.motor_torque, expect * 0.12 / 127, atol=1e-16)
    assert r.saturated.tolist() == (np.abs(np.round(tw * 1270)) >= 127).tolist()
    assert r.saturated[2].any() and not r.saturated[0].any()


def simulate_loop(params, tc, cycles, w0=None):
    """Closed speed loop: tacho -> control -> exact segment, for a constant body command."""
    n = tc.shape[0]
    w = np.zeros((n, 4)) if w0 is None else w0.copy()
    hc = params.inertia * w
    phase = np.zeros((n, 4))
    meas = w.copy()
    impulse = np.zeros((n, 3))
    log = []
    for _ in range(cycles):
        ctrl = wh.wheel_control_step(hc, tc, meas, params)
        hc = ctrl.momentum_cmd
        seg = wh.wheel_segment(w, ctrl.motor_torque, params.control_period_s, params)
        bounds, torque = wh.body_torque_segments(seg, params)
        step_impulse = np.einsum("ns,nsi->ni", np.diff(bounds, axis=-1), torque)
        impulse += step_impulse
        tacho = wh.tacho_step(phase, wh.angle_increment(seg), params)
        phase, meas = tacho.phase, tacho.measured_speed
        w = seg.speed[..., -1]
        log.append(step_impulse)
    return w, impulse, np.array(log)


def test_body_torque_equals_command_on_average(params):
    tc = np.array([[0.03, -0.02, 0.01], [0.0, 0.0, -0.04], [0.005, 0.0, 0.0]])
    w, _, log = simulate_loop(params, tc, 400)
    avg = log[200:].sum(axis=0) / (200 * params.control_period_s)
    np.testing.assert_allclose(avg, tc, atol=1e-4)  # measured error ~2e-5 N m


# --------------------------------------------------------------------------- exact segment
def fine_reference(w0, tm, h, p, n=20000):
    """Explicit fine-step integration of the discontinuous wheel ODE (no event location)."""
    dt = h / n
    hold = max(p.static_friction, p.sliding_friction)
    w = w0
    times, speeds = [0.0], [w0]
    events = []
    for i in range(n):
        if w == 0.0:
            d = 0.0 if abs(tm) <= hold else math.copysign(1.0, tm)
        else:
            d = math.copysign(1.0, w)
        a = (tm - p.sliding_friction * d) / p.inertia if d else 0.0
        w_new = w + a * dt
        if abs(w) >= p.max_speed and a * d > 0:
            w_new = w  # held at the limit
        elif w != 0.0 and (w_new == 0.0 or math.copysign(1.0, w_new) != d):
            w_new = 0.0  # friction cannot reverse the spin
            events.append((i + 1) * dt)
        elif abs(w_new) > p.max_speed:
            w_new = math.copysign(p.max_speed, w_new)
            events.append((i + 1) * dt)
        w = w_new
        times.append((i + 1) * dt)
        speeds.append(w)
    return np.array(times), np.array(speeds), events


SCENARIOS = [
    # (w0 [rad/s], motor torque [N m], duration [s], description)
    (10.0, -0.05, 3.0, "decelerate through zero, reverse"),
    (1.0, -0.01, 1.0, "decelerate to zero, stick"),
    (0.0, 0.1, 1.0, "breakaway"),
    ("limit-0.5", 0.1, 1.0, "reach the limit, held"),
    ("limit", -0.05, 0.5, "released from the limit"),
    (0.0, 0.012, 1.0, "stuck below static friction"),
    (0.0, -0.017, 1.0, "stuck between static and sliding friction"),
    (-2.0, 0.1, 1.0, "negative spin reversed"),
    (3.0, -0.12, 60.0, "three phases: zero, opposite limit, held"),
]


def _w0(spec, p):
    if spec == "limit-0.5":
        return p.max_speed - 0.5
    if spec == "limit":
        return p.max_speed
    return float(spec)


@pytest.mark.parametrize("w0,tm,h,what", SCENARIOS, ids=[s[3] for s in SCENARIOS])
def test_segment_matches_fine_step(params, w0, tm, h, what):
    w0 = _w0(w0, params)
    n = 20000
    times, speeds, events = fine_reference(w0, tm, h, params, n)
    seg = wh.wheel_segment(np.full((1, 4), w0), np.full((1, 4), tm), h, params)
    dt = h / n
    amax = (abs(tm) + params.sliding_friction) / params.inertia
    interior = sorted({float(t) for t in seg.bounds[0, 0, 1:-1] if 0.0 < t < h})
    assert len(interior) == len(events), (what, seg.bounds[0, 0], events)
    for t_exact, t_ref in zip(interior, events, strict=True):
        assert abs(t_exact - t_ref) <= 1.5 * dt
    got = wh.speed_at(seg, np.full(1, 0.0))[0, 0], seg.speed[0, 0, -1]
    assert got[0] == w0
    assert abs(got[1] - speeds[-1]) <= 2 * amax * dt + 1e-12
    # speed profile at intermediate times
    probe = times[:: n // 20]
    ref = speeds[:: n // 20]
    for t, w_ref in zip(probe, ref, strict=True):
        assert abs(wh.speed_at(seg, np.array([t]))[0, 0] - w_ref) <= 2 * amax * dt + 1e-9
    # rotation angle against the trapezoid of the fine solution
    angle_ref = np.trapezoid(speeds, times)
    assert wh.angle_increment(seg)[0, 0] == pytest.approx(angle_ref, abs=2 * amax * dt * h + 1e-9)


def test_stiction_holds_exactly(params, rng):
    tm = rng.uniform(-params.static_friction, params.static_friction, (20, 4))
    seg = wh.wheel_segment(np.zeros((20, 4)), tm, 0.25, params)
    assert np.all(seg.speed == 0.0)
    np.testing.assert_array_equal(seg.friction_torque[..., 0], tm)
    _, torque = wh.body_torque_segments(seg, params)
    assert np.all(torque == 0.0)


def test_speed_limit_behaviour(params):
    wmax = params.max_speed
    seg = wh.wheel_segment(np.array([[wmax - 1.0, -wmax + 1.0, wmax, 0.0]]),
                           np.array([[0.1, -0.1, 0.1, 0.0]]), 1.0, params)
    end = seg.speed[0, :, -1]
    assert end.tolist() == [wmax, -wmax, wmax, 0.0]
    # held at the limit: net torque zero, the motor only balances friction
    assert seg.accel[0, 2, 0] == 0.0
    assert seg.motor_torque[0, 2, 0] == pytest.approx(params.sliding_friction)
    assert params.max_speed_rpm == 3500.0
    with pytest.raises(ParameterError, match="wheels.speed"):
        wh.wheel_segment(np.array([[wmax * 1.01, 0, 0, 0]]), np.zeros((1, 4)), 0.1, params)
    with pytest.raises(ParameterError, match="wheels.motor_torque"):
        wh.wheel_segment(np.zeros((1, 4)), np.array([[np.nan, 0, 0, 0]]), 0.1, params)


@settings(max_examples=40, deadline=None)
@given(
    w0=st.one_of(st.just(0.0), st.floats(-370.0, 370.0)),
    tm=st.floats(-0.12, 0.12),
    h=st.floats(0.01, 2.0),
)
def test_segment_end_speed_property(w0, tm, h):
    p = wh.WheelParams(distribution=wh.distribution_from_angles(35.26438968, 45.0))
    w0 = float(np.clip(w0, -p.max_speed, p.max_speed))
    n = 4000
    _, speeds, _ = fine_reference(w0, tm, h, p, n)
    seg = wh.wheel_segment(np.full((1, 4), w0), np.full((1, 4), tm), h, p)
    amax = (abs(tm) + p.sliding_friction) / p.inertia
    assert abs(seg.speed[0, 0, -1] - speeds[-1]) <= 2 * amax * h / n + 1e-9


def test_momentum_bookkeeping(params, rng):
    n = 64
    w0 = rng.uniform(-params.max_speed, params.max_speed, (n, 4))
    w0[rng.random((n, 4)) < 0.2] = 0.0
    w0[:, 0] = np.clip(w0[:, 0] * 0.01, -5, 5)  # many zero crossings on wheel 1
    tm = rng.uniform(-0.12, 0.12, (n, 4))
    h = 0.25
    seg = wh.wheel_segment(w0, tm, h, params)
    bounds, torque = wh.body_torque_segments(seg, params)
    assert np.all(np.diff(bounds, axis=-1) >= 0) and np.allclose(bounds[:, -1], h)
    impulse = np.einsum("ns,nsi->ni", np.diff(bounds, axis=-1), torque)
    dh = wh.wheel_momentum(seg.speed[..., -1], params) - wh.wheel_momentum(w0, params)
    np.testing.assert_allclose(impulse, -dh, rtol=1e-12, atol=1e-14)
    # and the per-wheel bookkeeping: J (w_end - w0) = integral of (motor - friction)
    net = np.sum((seg.motor_torque - seg.friction_torque) * np.diff(seg.bounds, axis=-1), -1)
    np.testing.assert_allclose(net, params.inertia * (seg.speed[..., -1] - w0), atol=1e-14)


def test_batch_equals_per_run(params, rng):
    w0 = rng.uniform(-50, 50, (30, 4))
    w0[::3] = 0.0
    tm = rng.uniform(-0.1, 0.1, (30, 4))
    batch = wh.wheel_segment(w0, tm, 0.25, params)
    for n in range(30):
        one = wh.wheel_segment(w0[n:n + 1], tm[n:n + 1], 0.25, params)
        for a, b in zip(one, batch, strict=True):
            assert np.array_equal(a[0], b[n])


# --------------------------------------------------------------------------- tachometer
def test_tacho_carry_over_sums_to_total_angle(params, rng):
    n, cycles = 8, 2000
    phase0 = rng.random((n, 4))
    phase = phase0.copy()
    total_pulses = np.zeros((n, 4), dtype=np.int64)
    total_angle = np.zeros((n, 4))
    for _ in range(cycles):
        angle = rng.normal(0, 3.0, (n, 4))  # rad per cycle, both signs
        r = wh.tacho_step(phase, angle, params)
        np.testing.assert_array_equal(
            r.measured_speed, r.pulses * (2 * math.pi / 90) / 0.25)
        assert np.all((r.phase >= 0) & (r.phase < 1))
        phase = r.phase
        total_pulses += r.pulses
        total_angle += angle
    np.testing.assert_allclose(total_pulses + phase - phase0,
                               total_angle / params.rad_per_pulse, atol=1e-8)


def test_tacho_fractional_pulses(params):
    # a quarter pulse per cycle: one pulse every fourth cycle
    pulses = []
    phase = np.zeros((1, 4))
    for _ in range(12):
        r = wh.tacho_step(phase, np.full((1, 4), 0.25 * params.rad_per_pulse), params)
        phase = r.phase
        pulses.append(int(r.pulses[0, 0]))
    assert sum(pulses) == 3 and set(pulses) == {0, 1}


def test_body_torque_without_events(params, rng):
    # spinning wheels far from zero and from the limit: a single phase, constant reaction torque
    w0 = rng.uniform(50, 100, (5, 4)) * rng.choice([-1, 1], (5, 4))
    tm = rng.uniform(-0.05, 0.05, (5, 4))
    seg = wh.wheel_segment(w0, tm, 0.25, params)
    bounds, torque = wh.body_torque_segments(seg, params)
    assert bounds.shape == (5, 10) and torque.shape == (5, 9, 3)
    assert np.all(bounds[:, 0] == 0) and np.all(bounds[:, 1:] == 0.25)
    accel = (tm - params.sliding_friction * np.sign(w0)) / params.inertia
    np.testing.assert_allclose(torque[:, 0], -params.inertia * accel @ params.distribution.T,
                               rtol=1e-12, atol=1e-15)


def test_from_description_equals_from_constants(constants):
    from flexctl.spacecraft import ets6_description

    desc = ets6_description()
    a = wh.WheelParams.from_description(desc.wheels, desc.simulation.control_period_s)
    b = wh.WheelParams.from_constants(constants)
    for name in a.__dataclass_fields__:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_event_times_equal_closed_forms(params):
    j, ts, wmax = params.inertia, params.sliding_friction, params.max_speed
    w0 = np.array([[10.0, -2.0, wmax - 0.5, 3.0]])
    tm = np.array([[-0.05, 0.1, 0.1, -0.12]])
    seg = wh.wheel_segment(w0, tm, 60.0, params)
    b = seg.bounds[0]
    assert b[0, 1] == pytest.approx(10.0 * j / (0.05 + ts), rel=1e-15)  # zero crossing
    assert b[0, 2] == 60.0  # then reversed: -wmax not reached in 60 s at 1.95 rad/s^2
    assert b[1, 1] == pytest.approx(2.0 * j / (0.1 + ts), rel=1e-15)
    assert b[2, 1] == pytest.approx(0.5 * j / (0.1 - ts), rel=1e-13)  # limit reached
    t_zero = 3.0 * j / (0.12 + ts)
    assert b[3, 1] == pytest.approx(t_zero, rel=1e-15)
    assert b[3, 2] == pytest.approx(t_zero + wmax * j / (0.12 - ts), rel=1e-14)  # opposite limit
    assert seg.speed[0, 3, -1] == -wmax and seg.speed[0, 2, -1] == wmax
