"""The one-run float twins of the wheel kernels (``_tacho_one``, ``_control_one``,
``_segment_one``) equal the array kernels bit for bit (signs of zero included), and leave to the
array kernels exactly the cases they do not cover (an event inside the segment, a wheel at or
near its speed limit, values that are not finite)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tests.actuators.test_wheels import loop_sets, mixed_params

from flexctl.actuators import wheels as wh


def _bits(values) -> list[int]:
    """The float64 bit patterns (so that -0.0 != 0.0 and every ulp counts)."""
    return np.asarray(values, dtype=float).view(np.int64).ravel().tolist()


def _sets(constants):
    ets, five, three = loop_sets(constants)
    return {"ets6": ets, "five": five, "three-ideal": three,
            "mixed-4": mixed_params(4, np.random.default_rng(3)),
            "mixed-5-loop": mixed_params(5, speed_loop_gain=1.0, quantizer_counts_per_nm=1270.0,
                                         counts_limit=127, torque_per_count=0.12 / 127,
                                         tacho_pulses_per_rev=90)}


def _specials(rng, scale, size):
    """Values with zeros of both signs, tiny and ordinary magnitudes."""
    v = rng.normal(0.0, scale, size)
    pick = rng.integers(0, 6, size)
    v[pick == 0] = 0.0
    v[pick == 1] = -0.0
    v[pick == 2] *= 1e-12
    return v


@pytest.mark.parametrize("name", ["ets6", "five", "mixed-5-loop"])
def test_tacho_one_equals_tacho_step(constants, name) -> None:
    p = _sets(constants)[name]
    if not p.has_tachometer:
        pytest.skip("no tachometer")
    rng = np.random.default_rng(1)
    k1 = p._k1
    w = p.n_wheels
    for _ in range(3000):
        phase = rng.uniform(0.0, 1.0, w)
        phase[rng.integers(0, 3, w) == 0] = 0.0
        angle = _specials(rng, 30.0, w)
        if rng.integers(0, 4) == 0:  # whole pulses and p = -0.0 (np.floor keeps its sign)
            angle = np.round(angle / np.asarray(k1.rad_per_pulse)) * np.asarray(k1.rad_per_pulse)
            phase[:] = -0.0 if rng.integers(0, 2) else 0.0
        ref = wh.tacho_step(phase[None], angle[None], p)
        one = wh._tacho_one(phase.tolist(), angle.tolist(), k1)
        assert one is not None
        assert one[0] == ref.pulses[0].tolist()
        assert _bits(one[1]) == _bits(ref.phase[0])
        assert _bits(one[2]) == _bits(ref.measured_speed[0])
    bad = wh._tacho_one([0.0] * w, [math.inf] + [0.0] * (w - 1), k1)
    assert bad is None


@pytest.mark.parametrize("name", ["ets6", "five", "three-ideal", "mixed-5-loop"])
def test_control_one_equals_wheel_control_step(constants, name) -> None:
    p = _sets(constants)[name]
    rng = np.random.default_rng(2)
    k1 = p._k1
    w = p.n_wheels
    for _ in range(3000):
        hc = _specials(rng, 0.05, w)
        tc = _specials(rng, 0.05, 3)
        if rng.integers(0, 5) == 0:
            tc *= 1e-6  # counts near zero: rint of small negatives gives -0.0
        wp = _specials(rng, 50.0, w)
        ref = wh.wheel_control_step(hc[None], tc[None], wp[None], p)
        if p.has_torque_limit and ref.torque_saturated.any():
            continue  # the float path leaves the torque limit to the array kernel
        th = [-v for v in (tc[None] @ p.pinv.T).tolist()[0]]
        h_new, motor = wh._control_one(hc.tolist(), th, wp.tolist(), k1)
        assert _bits(h_new) == _bits(ref.momentum_cmd[0])
        assert _bits(motor) == _bits(ref.motor_torque[0])
    assert k1.limited == p.has_torque_limit


@pytest.mark.parametrize("name", ["ets6", "five", "three-ideal", "mixed-4", "mixed-5-loop"])
def test_segment_one_equals_the_array_kernels_or_defers(constants, name) -> None:
    p = _sets(constants)[name]
    rng = np.random.default_rng(3)
    k1 = p._k1
    w = p.n_wheels
    wmax = p.per_wheel("max_speed")
    h = p.control_period_s
    covered = deferred = events = 0
    for i in range(4000):
        speed = np.clip(_specials(rng, 1.0, w) * rng.choice([1e-4, 1e-2, 0.3]), -1.0, 1.0) * wmax
        if i % 11 == 0:  # at the limit
            speed[0] = wmax[0] * (1.0 if i % 2 else -1.0)
        motor = _specials(rng, 0.03, w) * rng.choice([0.1, 1.0, 5.0])
        seg = wh.wheel_segment(speed[None], motor[None], h, p)
        one = wh._segment_one(speed.tolist(), motor.tolist(), h, k1)
        interior = bool(np.any(seg.bounds[0, :, 1] < h))
        near = bool(np.any(np.abs(speed) >= k1.max_speed_min))
        if one is None:
            deferred += 1
            # deferred exactly when some wheel has an event in the segment or is near a limit
            assert interior or near
            events += interior
            continue
        covered += 1
        assert not interior and not near
        end, acc, ang = one
        assert _bits(end) == _bits(seg.speed[0, :, -1])
        assert _bits(acc) == _bits(seg.accel[0, :, 0])
        assert _bits(ang) == _bits(wh.angle_increment(seg)[0])
        # the body torque of the one constant piece, as body_torque_segments has it
        bounds, torque = wh.body_torque_segments(seg, p)
        neg = [-j * a for j, a in zip(k1.inertia, acc, strict=True)]
        t0 = np.array((neg,)) @ p.distribution.T
        assert _bits(t0[0]) == _bits(torque[0, 0]) and np.all(bounds[0, 1:] == h)
    assert covered > 1000 and events > 100 and deferred > events
    assert wh._segment_one([math.nan] + [0.0] * (w - 1), [0.0] * w, h, k1) is None
    assert wh._segment_one([0.0] * w, [math.inf] + [0.0] * (w - 1), h, k1) is None


def _segment_fields(seg) -> list[list[int]]:
    return [_bits(getattr(seg, f)) for f in wh.WheelSegment._fields]


@pytest.mark.parametrize("name", ["ets6", "five", "three-ideal", "mixed-4", "mixed-5-loop"])
def test_segment_events_one_equals_wheel_segment_or_defers(constants, name) -> None:
    # events included: zero crossings, sticking, breakaway, reaching the limit and held there
    p = _sets(constants)[name]
    rng = np.random.default_rng(4)
    k1 = p._k1
    w = p.n_wheels
    wmax = p.per_wheel("max_speed")
    inertia = p.per_wheel("inertia")
    h = p.control_period_s
    covered = events = phases3 = 0
    for i in range(4000):
        speed = np.clip(_specials(rng, 1.0, w) * rng.choice([1e-4, 1e-2, 0.3, 0.99]), -1.0,
                        1.0) * wmax
        if i % 11 == 0:  # at the limit: the array kernel's (it clips within its tolerance)
            speed[0] = wmax[0] * (1.0 if i % 2 else -1.0)
        motor = _specials(rng, 0.03, w) * rng.choice([0.1, 1.0, 5.0, 50.0])
        if i % 7 == 0:  # through zero, breakaway, then to the limit and held: three phases
            sign = 1.0 if i % 2 else -1.0
            speed[0] = -sign * wmax[0] * rng.uniform(1e-3, 0.3)
            motor[0] = sign * inertia[0] * wmax[0] / h * rng.uniform(1.5, 5.0)
        seg = wh.wheel_segment(speed[None], motor[None], h, p)
        one = wh._segment_events_one(speed.tolist(), motor.tolist(), h, k1)
        if one is None:  # exactly the speeds at or beyond the smallest limit
            assert np.any(np.abs(speed) >= k1.max_speed_min)
            continue
        assert not np.any(np.abs(speed) >= k1.max_speed_min)
        covered += 1
        events += bool(np.any(seg.bounds[0, :, 1] < h))
        phases3 += bool(np.any(seg.bounds[0, :, 2] < h))
        assert _segment_fields(one) == _segment_fields(seg)
    assert covered > 2000 and events > 300 and phases3 > 10
    assert wh._segment_events_one([math.nan] + [0.0] * (w - 1), [0.0] * w, h, k1) is None
    assert wh._segment_events_one([0.0] * w, [math.inf] + [0.0] * (w - 1), h, k1) is None


def _batch_segments(p, rng, n: int = 64, batches: int = 40):
    """Batches of ``n`` segments of set ``p`` (many with events) and each row as a one-run
    segment: [(batch segment, [row segments])]."""
    w = p.n_wheels
    wmax = p.per_wheel("max_speed")
    inertia = p.per_wheel("inertia")
    h = p.control_period_s
    out = []
    for _ in range(batches):
        speed = np.clip(_specials(rng, 1.0, (n, w)) * rng.choice([1e-4, 1e-2, 0.3, 0.99]),
                        -1.0, 1.0) * wmax
        motor = _specials(rng, 0.03, (n, w)) * rng.choice([0.1, 1.0, 5.0, 50.0])
        # every 5th row: wheel 0 through zero, breakaway, to the limit (three phases); the
        # next: wheel 1 a copy of wheel 0 (the same event times where their constants agree:
        # zero-length pieces inside the segment)
        sign = rng.choice([-1.0, 1.0], n // 5 + 1)[: len(range(0, n, 5))]
        speed[::5, 0] = -sign * wmax[0] * rng.uniform(1e-3, 0.3, sign.size)
        motor[::5, 0] = sign * inertia[0] * wmax[0] / h * rng.uniform(1.5, 5.0, sign.size)
        speed[1::5, 1] = np.clip(speed[1::5, 0], -wmax[1], wmax[1])
        motor[1::5, 1] = motor[1::5, 0]
        seg = wh.wheel_segment(speed, motor, h, p)
        out.append((seg, [wh.WheelSegment(*(getattr(seg, f)[r: r + 1]
                                            for f in wh.WheelSegment._fields))
                          for r in range(n)]))
    return out


@pytest.mark.parametrize("name", ["ets6", "five", "mixed-4"])
def test_body_torque_segments_of_one_run_equal_the_batch_rows(constants, name) -> None:
    # one run with events takes the float path; a batch's rows the array path
    p = _sets(constants)[name]
    h = p.control_period_s
    with_events = 0
    for seg, rows in _batch_segments(p, np.random.default_rng(5)):
        bounds, torque = wh.body_torque_segments(seg, p)
        for r, one in enumerate(rows):
            b1, t1 = wh.body_torque_segments(one, p)
            with_events += bool(np.any(one.bounds[0, :, 1] < h))
            assert b1.shape == (1,) + bounds.shape[1:] and t1.shape == (1,) + torque.shape[1:]
            assert _bits(b1) == _bits(bounds[r]) and _bits(t1) == _bits(torque[r])
    assert with_events > 300


@pytest.mark.parametrize("name", ["ets6", "five", "mixed-4"])
def test_angle_increment_of_one_run_equals_the_batch_rows(constants, name) -> None:
    # one run (shape (1, W, ...)) in floats; a batch's rows through the array sum
    p = _sets(constants)[name]
    for seg, rows in _batch_segments(p, np.random.default_rng(6)):
        ref = wh.angle_increment(seg)
        for r, one in enumerate(rows):
            got = wh.angle_increment(one)
            assert got.shape == (1, p.n_wheels) and _bits(got) == _bits(ref[r])


@pytest.mark.parametrize("name", ["ets6", "mixed-4"])
def test_segment_events_one_with_an_event_exactly_at_the_segment_end(constants, name) -> None:
    # a wheel coasting to rest exactly at h (end == h is an event: the next phase is at rest)
    p = _sets(constants)[name]
    k1 = p._k1
    w = p.n_wheels
    h = p.control_period_s
    j, ts = float(p.per_wheel("inertia")[0]), float(p.per_wheel("sliding_friction")[0])
    a = (0.0 - ts * 1.0) / j
    found = 0
    for up in range(-4, 5):  # speeds around -a h: those whose time to zero is exactly h
        w0 = float(np.nextafter(-a * h, np.inf if up > 0 else -np.inf)) if up else -a * h
        for _ in range(abs(up) - 1):
            w0 = float(np.nextafter(w0, np.inf if up > 0 else -np.inf))
        if -w0 / a != h:
            continue
        found += 1
        speed = [w0] + [0.0] * (w - 1)
        motor = [0.0] * w
        seg = wh.wheel_segment(np.array((speed,)), np.array((motor,)), h, p)
        assert seg.bounds[0, 0, 1] == h and seg.accel[0, 0, 1] == 0.0  # at rest after h
        one = wh._segment_events_one(speed, motor, h, k1)
        assert one is not None and _segment_fields(one) == _segment_fields(seg)
        assert wh._segment_one(speed, motor, h, k1) is None  # an event: not the plain path
    assert found
