"""ETS-VI reaction wheels: skewed 4-wheel set, speed loop, quantisation, friction, tachometer.

Source: ``ets6.md`` section 4.2, eqs. (94)-(101), and ``[wheels]`` of ``ets6_constants.toml``.
All functions are pure kernels with a leading batch axis of ``N`` runs and a wheel axis of 4;
the engine owns the states (wheel speeds, commanded momenta, tachometer phase) and passes them in
and out.

Per control cycle (``dt`` = 0.25 s) the engine calls, in this order:

1. :func:`tacho_step` with the wheel-angle increment of the cycle just propagated
   (:func:`angle_increment`) -> pulses and the measured speed ``w^p`` (eq. 99's input);
2. :func:`wheel_control_step` with the controller's body torque command -> motor torques
   ``T^m`` (constant over the next cycle) and the new commanded momentum (state);
3. :func:`wheel_segment` for each propagation segment (the whole cycle, or pieces of it) -> the
   exact event times, wheel speeds and the piecewise-constant reaction torque on the body
   (:func:`body_torque_segments` merges the four wheels' events).

Sign inversion
--------------
The body feels ``-H J w'`` (the wheels' reaction). To make the body torque equal the command
``T^c``, the per-wheel command is negated: ``T^h = -H^+ T^c`` (applied in
:func:`wheel_control_step`, i.e. at the drive-signal input of the momentum integrator (98)). In
steady state ``J w' -> T^h`` so the body torque ``-H J w' -> H H^+ T^c = T^c``.

Friction and stiction (101)
---------------------------
Coulomb friction against the wheel's spin: ``J w' = T^m - T_s sign(w)`` with ``T_s`` the sliding
friction (0.018 N m) while ``w != 0``. At ``w = 0`` the wheel sticks while
``|T^m| <= max(T_static, T_s)``: it sticks for ``|T^m| <= T_static`` (0.015 N m) by the static
limit, and, because sliding friction here exceeds static friction, any breakaway with
``|T^m| <= T_s`` would decelerate straight back to zero (the Filippov solution stays at rest), so it
is held too. A spinning wheel whose net torque opposes its spin reaches zero at an exact time; it
then sticks or reverses by the rule above.

Speed limit
-----------
At ``|w| = max_speed`` (3500 rpm) the drive electronics cut the motor torque whenever it would push
the speed beyond the limit; the limit of that cut-and-resume cycle is a motor torque equal to the
friction, so the wheel is **held at exactly the limit** with zero net torque (zero reaction on the
body) for as long as the command pushes outward. A command pushing inward releases it at once.

Speed loop quantisation (99)-(100)
----------------------------------
``T^w = K^w (J w^h - J w^p)``; ``c = clip(round_half_even(K^c T^w), -127, 127)`` (8-bit, 127
counts = 0.1 N m); ``T^m = K^t c`` (127 counts = 0.12 N m). Saturation at 127 counts is the DAC's
physical range and is reported in :class:`WheelControlResult`.

Tachometer
----------
90 pulses per revolution. The wheel's angle in pulse units is ``p``; the pulses counted in a cycle
are ``floor(p_end) - floor(p_start)`` (signed), the fractional phase is carried to the next cycle,
so the counted pulses plus the phase always sum to the total angle. ``w^p = pulses * K^p / dt``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexctl import _validate as v
from flexctl.errors import ParameterError
from flexctl.sim.rowwise import matmul_rows

__all__ = [
    "N_WHEELS",
    "N_PHASES",
    "WheelParams",
    "WheelControlResult",
    "WheelSegment",
    "TachoResult",
    "distribution_from_angles",
    "pseudo_inverse",
    "distribute",
    "wheel_control_step",
    "wheel_segment",
    "speed_at",
    "angle_increment",
    "body_torque_segments",
    "wheel_momentum",
    "tacho_step",
]

N_WHEELS = 4
N_PHASES = 3  # at most: decelerate to 0, accelerate to the opposite limit, held at the limit
_RPM = 2.0 * np.pi / 60.0


def _frozen(arr: NDArray[np.float64]) -> NDArray[np.float64]:
    out = np.array(arr, dtype=float, copy=True)
    out.flags.writeable = False
    return out


def distribution_from_angles(elevation_deg: float, azimuth_deg: float) -> NDArray[np.float64]:
    """Spin axes of the skewed pyramid, shape (3, 4) (eq. 94's ``H^w``).

    Wheel ``j`` (0-based) has azimuth ``azimuth + 90 deg * j`` from ``+b1`` about ``+b3`` and
    elevation above the b1-b2 plane toward ``+b3``:
    ``h_j = [cos el cos az_j, cos el sin az_j, sin el]``.
    """
    el = np.deg2rad(v.finite("wheels.elevation_deg", elevation_deg))
    az = np.deg2rad(v.finite("wheels.azimuth_deg", azimuth_deg) + 90.0 * np.arange(N_WHEELS))
    return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az),
                     np.full(N_WHEELS, np.sin(el))])


def pseudo_inverse(distribution: ArrayLike) -> NDArray[np.float64]:
    """``H^+ = H^T (H H^T)^-1``, shape (4, 3) (eq. 96)."""
    h = np.asarray(distribution, dtype=float)
    return np.asarray(np.linalg.solve(h @ h.T, h).T)


@dataclass(frozen=True, eq=False)
class WheelParams:
    """Reaction-wheel set constants (frozen, validated). SI units.

    Parameters
    ----------
    distribution : array_like, shape (3, 4)
        Unit spin axes ``H^w`` (columns) in the body frame; must have rank 3.
    inertia : float
        Wheel spin inertia ``J`` [kg m^2], > 0.
    speed_loop_gain : float
        ``K^w`` [1/s], > 0.
    quantizer_counts_per_nm : float
        ``K^c`` [counts / N m], > 0 (1270: 127 counts = 0.1 N m).
    counts_limit : int
        DAC limit [counts], >= 1 (127).
    torque_per_count : float
        ``K^t`` [N m / count], > 0 (0.12 / 127).
    static_friction : float
        Friction bound at zero speed [N m], >= 0.
    sliding_friction : float
        Coulomb friction while spinning [N m], >= 0.
    tacho_pulses_per_rev : int
        Tachometer pulses per revolution, >= 1 (90).
    max_speed_rpm : float
        Speed limit [rpm], > 0.
    control_period_s : float
        Speed-loop period [s], > 0 (0.25).
    """

    distribution: NDArray[np.float64]
    inertia: float = 0.0164
    speed_loop_gain: float = 1.0
    quantizer_counts_per_nm: float = 1270.0
    counts_limit: int = 127
    torque_per_count: float = 0.12 / 127.0
    static_friction: float = 0.015
    sliding_friction: float = 0.018
    tacho_pulses_per_rev: int = 90
    max_speed_rpm: float = 3500.0
    control_period_s: float = 0.25

    def __post_init__(self) -> None:
        h = v.matrix_shape("wheels.distribution", self.distribution, (3, N_WHEELS))
        if np.linalg.matrix_rank(h) < 3:
            raise ParameterError("wheels.distribution", h.tolist(), "must have rank 3")
        norms = np.linalg.norm(h, axis=0)
        if np.any(np.abs(norms - 1.0) > 1e-3):
            raise ParameterError("wheels.distribution", norms.tolist(),
                                 "columns must be unit vectors (to 1e-3)")
        object.__setattr__(self, "distribution", _frozen(h))
        for name in ("inertia", "speed_loop_gain", "quantizer_counts_per_nm",
                     "torque_per_count", "max_speed_rpm", "control_period_s"):
            object.__setattr__(self, name, v.positive(f"wheels.{name}", getattr(self, name)))
        for name in ("static_friction", "sliding_friction"):
            object.__setattr__(self, name, v.nonnegative(f"wheels.{name}", getattr(self, name)))
        for name in ("counts_limit", "tacho_pulses_per_rev"):
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, int | np.integer) or val < 1:
                raise ParameterError(f"wheels.{name}", val, "must be an integer >= 1")
            object.__setattr__(self, name, int(val))

    @classmethod
    def from_constants(cls, constants: Mapping[str, Any], **overrides: Any) -> WheelParams:
        """Build from the parsed constants document (``[wheels]``; ``simulation.control_period_s``).

        ``distribution`` is taken as tabulated when present, else computed from
        ``elevation_deg`` / ``azimuth_deg`` (:func:`distribution_from_angles`).
        """
        if "wheels" not in constants or not isinstance(constants["wheels"], Mapping):
            raise ParameterError("wheels", None, "is missing from the constants", show_value=False)
        t = constants["wheels"]
        if "count" in t and t["count"] != N_WHEELS:
            raise ParameterError("wheels.count", t["count"], f"must be {N_WHEELS}")
        kwargs: dict[str, Any] = {}
        if "distribution" in t:
            kwargs["distribution"] = t["distribution"]
        elif "elevation_deg" in t and "azimuth_deg" in t:
            kwargs["distribution"] = distribution_from_angles(t["elevation_deg"], t["azimuth_deg"])
        else:
            raise ParameterError("wheels.distribution", None,
                                 "is missing (give it or elevation_deg and azimuth_deg)",
                                 show_value=False)
        for key in ("inertia", "speed_loop_gain", "quantizer_counts_per_nm", "counts_limit",
                    "torque_per_count", "static_friction", "sliding_friction",
                    "tacho_pulses_per_rev", "max_speed_rpm"):
            if key in t:
                kwargs[key] = t[key]
        sim = constants.get("simulation")
        if isinstance(sim, Mapping) and "control_period_s" in sim:
            kwargs["control_period_s"] = sim["control_period_s"]
        kwargs.update(overrides)
        return cls(**kwargs)

    @classmethod
    def from_description(
        cls, wheels: Any, control_period_s: float = 0.25, **overrides: Any
    ) -> WheelParams:
        """Build from a validated ``flexctl.spacecraft`` ``Wheels`` record (duck-typed, same
        field names as this class) and the speed-loop period [s]."""
        if getattr(wheels, "count", N_WHEELS) != N_WHEELS:
            raise ParameterError("wheels.count", wheels.count, f"must be {N_WHEELS}")
        kwargs: dict[str, Any] = {
            name: getattr(wheels, name)
            for name in ("distribution", "inertia", "speed_loop_gain", "quantizer_counts_per_nm",
                         "counts_limit", "torque_per_count", "static_friction",
                         "sliding_friction", "tacho_pulses_per_rev", "max_speed_rpm")
        }
        kwargs["control_period_s"] = control_period_s
        kwargs.update(overrides)
        return cls(**kwargs)

    @cached_property
    def pinv(self) -> NDArray[np.float64]:
        """``H^+``, shape (4, 3) (computed once)."""
        return _frozen(pseudo_inverse(self.distribution))

    @cached_property
    def max_speed(self) -> float:
        """Speed limit [rad/s]."""
        return self.max_speed_rpm * _RPM

    @cached_property
    def hold_friction(self) -> float:
        """Largest motor torque a wheel at rest cannot overcome: ``max(static, sliding)`` [N m]."""
        return max(self.static_friction, self.sliding_friction)

    @property
    def rad_per_pulse(self) -> float:
        """``K^p = 2 pi / pulses_per_rev`` [rad]."""
        return 2.0 * np.pi / self.tacho_pulses_per_rev


class WheelControlResult(NamedTuple):
    """Output of :func:`wheel_control_step` (all shape (N, 4)).

    Attributes
    ----------
    momentum_cmd : ndarray
        New commanded wheel momentum ``J w^h`` [N m s] (state for the next cycle).
    loop_torque : ndarray
        ``T^w`` [N m] before quantisation.
    counts : ndarray of int64
        DAC counts in ``[-counts_limit, counts_limit]``.
    motor_torque : ndarray
        ``T^m = K^t * counts`` [N m], to hold constant over the next cycle.
    saturated : ndarray of bool
        Where the DAC limit was reached.
    """

    momentum_cmd: NDArray[np.float64]
    loop_torque: NDArray[np.float64]
    counts: NDArray[np.int64]
    motor_torque: NDArray[np.float64]
    saturated: NDArray[np.bool_]


class WheelSegment(NamedTuple):
    """Exact wheel motion over one segment of constant motor torque (shapes (N, 4, ...)).

    Attributes
    ----------
    bounds : ndarray, shape (N, 4, N_PHASES + 1)
        Phase boundaries [s] from the segment start; ``bounds[..., 0] = 0``,
        ``bounds[..., -1] = duration``; unused phases have zero length.
    speed : ndarray, shape (N, 4, N_PHASES + 1)
        Wheel speed [rad/s] at each boundary (``speed[..., -1]`` is the end speed; exactly 0 or
        ``+-max_speed`` after those events).
    accel : ndarray, shape (N, 4, N_PHASES)
        Constant ``w'`` [rad/s^2] within each phase.
    motor_torque : ndarray, shape (N, 4, N_PHASES)
        Effective motor torque [N m] (reduced to the friction at the speed limit).
    friction_torque : ndarray, shape (N, 4, N_PHASES)
        Friction torque on the wheel [N m] (the signed value that acts, so that
        ``J accel = motor_torque - friction_torque``).
    """

    bounds: NDArray[np.float64]
    speed: NDArray[np.float64]
    accel: NDArray[np.float64]
    motor_torque: NDArray[np.float64]
    friction_torque: NDArray[np.float64]


class TachoResult(NamedTuple):
    """Output of :func:`tacho_step` (shape (N, 4)).

    Attributes
    ----------
    pulses : ndarray of int64
        Signed pulses counted in the cycle.
    phase : ndarray
        Fractional pulse phase in ``[0, 1)`` carried to the next cycle.
    measured_speed : ndarray
        ``w^p = pulses * K^p / dt`` [rad/s].
    """

    pulses: NDArray[np.int64]
    phase: NDArray[np.float64]
    measured_speed: NDArray[np.float64]


def distribute(torque_cmd: ArrayLike, params: WheelParams) -> NDArray[np.float64]:
    """Per-wheel torque command ``T^h = H^+ T^c`` (97), shape (..., 4) [N m]; no sign inversion."""
    return matmul_rows(np.asarray(torque_cmd, dtype=float), params.pinv.T)


def wheel_control_step(
    momentum_cmd: ArrayLike,
    torque_cmd: ArrayLike,
    measured_speed: ArrayLike,
    params: WheelParams,
) -> WheelControlResult:
    """One 4 Hz speed-loop cycle: (97)-(100) with the sign inversion.

    ``T^h = -H^+ T^c``; ``J w^h <- J w^h + T^h dt`` (the command is constant over the cycle, so the
    rectangle sum is the exact integral (98)); ``T^w = K^w (J w^h - J w^p)`` with the **updated**
    command; ``T^m = K^t clip(round(K^c T^w), +-counts_limit)``.

    Parameters
    ----------
    momentum_cmd : array_like, shape (N, 4)
        Commanded wheel momentum ``J w^h`` [N m s] from the previous cycle.
    torque_cmd : array_like, shape (N, 3)
        Body torque command ``T^c`` [N m] (roll, pitch, yaw).
    measured_speed : array_like, shape (N, 4)
        Tachometer speed ``w^p`` [rad/s] (:func:`tacho_step`).
    params : WheelParams

    Returns
    -------
    WheelControlResult
    """
    hc = np.asarray(momentum_cmd, dtype=float)
    tc = np.asarray(torque_cmd, dtype=float)
    wp = np.asarray(measured_speed, dtype=float)
    for name, arr in (("momentum_cmd", hc), ("torque_cmd", tc), ("measured_speed", wp)):
        _check_finite(f"wheels.{name}", arr)
    th = -matmul_rows(tc, params.pinv.T)
    h_new = hc + th * params.control_period_s
    tw = params.speed_loop_gain * (h_new - params.inertia * wp)
    raw = np.rint(params.quantizer_counts_per_nm * tw)
    lim = float(params.counts_limit)
    clipped = np.clip(raw, -lim, lim)
    return WheelControlResult(
        momentum_cmd=h_new,
        loop_torque=tw,
        counts=clipped.astype(np.int64),
        motor_torque=clipped * params.torque_per_count,
        saturated=np.abs(raw) >= lim,
    )


def _phase(
    w: NDArray[np.float64], tm: NDArray[np.float64], params: WheelParams
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Acceleration, effective motor torque, time to the next event and the speed there.

    Written with as few NumPy calls as possible: it runs every control cycle.
    """
    ts = params.sliding_friction
    wmax = params.max_speed
    d = np.sign(w)
    rest = d == 0.0
    any_rest = bool(rest.any())
    if any_rest:  # breakaway where the motor overcomes the hold torque; stuck otherwise
        d = np.where(rest & (np.abs(tm) > params.hold_friction), np.sign(tm), d)
    a = (tm - ts * d) / params.inertia
    if any_rest:
        a = np.where(d == 0.0, 0.0, a)
    ad = a * d
    motor = tm
    if w.size and float(np.max(np.abs(w))) >= wmax:  # held at the limit while pushing outward
        held = (ad > 0.0) & (np.abs(w) >= wmax)
        a = np.where(held, 0.0, a)
        ad = np.where(held, 0.0, ad)
        motor = np.where(held, ts * d, tm)
    to_zero = ad < 0.0
    outward = ad > 0.0
    target = wmax * d
    t_ev = np.full(w.shape, np.inf)
    np.divide(-w, a, out=t_ev, where=to_zero)
    np.divide(target - w, a, out=t_ev, where=outward)
    w_ev = np.where(to_zero, 0.0, target)
    return a, motor, t_ev, w_ev


def _check_finite(field: str, arr: NDArray[np.float64]) -> None:
    if not math.isfinite(float(np.sum(arr))) and not np.all(np.isfinite(arr)):
        raise ParameterError(field, arr[~np.isfinite(arr)].flat[0], "must be finite")


def wheel_segment(
    speed0: ArrayLike, motor_torque: ArrayLike, duration: float, params: WheelParams
) -> WheelSegment:
    """Exact wheel motion over a segment of constant motor torque, with its events.

    Between events ``J w' = T^m - T_s sign(w)`` is constant, so the speed is piecewise linear.
    Events: zero crossing (friction switches sign or the wheel sticks), breakaway from rest, and
    reaching the speed limit (then held, see the module docstring). At most ``N_PHASES`` = 3
    phases per segment; phases after the last event have zero length at ``duration`` and repeat
    the last phase's acceleration and torques.

    Parameters
    ----------
    speed0 : array_like, shape (N, 4)
        Wheel speeds at the segment start [rad/s]; ``|speed0| <= max_speed``. A wheel at rest must
        have exactly 0.0 (speeds returned by this function are exact at events).
    motor_torque : array_like, shape (N, 4)
        Motor torque ``T^m`` [N m], constant over the segment.
    duration : float
        Segment length [s], >= 0.
    params : WheelParams

    Returns
    -------
    WheelSegment
        Phase boundaries, speeds at the boundaries, accelerations and torques per phase.

    Raises
    ------
    ParameterError
        For non-finite inputs or a speed beyond the limit.
    """
    w = np.asarray(speed0, dtype=float)
    tm = np.asarray(motor_torque, dtype=float)
    if tm.shape != w.shape:
        tm = np.broadcast_to(tm, w.shape)
    h = float(duration)
    if not (math.isfinite(h) and h >= 0.0):
        raise ParameterError("wheels.segment_duration", duration, "must be finite and >= 0")
    _check_finite("wheels.speed", w)
    _check_finite("wheels.motor_torque", tm)
    wmax = params.max_speed
    if w.size and float(np.max(np.abs(w))) > wmax:
        over = np.abs(w) > wmax * (1.0 + 1e-12)
        if np.any(over):
            raise ParameterError("wheels.speed", float(w[over][0]),
                                 f"must be within the speed limit +-{wmax:.6g} rad/s")
        w = np.clip(w, -wmax, wmax)  # removes only rounding within the 1e-12 tolerance
    shape = w.shape
    bounds = np.empty(shape + (N_PHASES + 1,))
    speed = np.empty(shape + (N_PHASES + 1,))
    accel = np.empty(shape + (N_PHASES,))
    motor = np.empty(shape + (N_PHASES,))
    bounds[..., 0] = 0.0
    speed[..., 0] = w
    t: Any = 0.0
    for k in range(N_PHASES):
        a, m, t_ev, w_ev = _phase(w, tm, params)
        accel[..., k] = a
        motor[..., k] = m
        end = t + t_ev
        reached = end <= h
        if k == N_PHASES - 1 or not reached.any():
            bounds[..., k + 1:] = h
            speed[..., k + 1:] = (w + a * (h - t))[..., None]
            accel[..., k + 1:] = a[..., None]
            motor[..., k + 1:] = m[..., None]
            break
        w = np.where(reached, w_ev, w + a * (h - t))
        t = np.where(reached, end, h)
        bounds[..., k + 1] = t
        speed[..., k + 1] = w
    friction = motor - params.inertia * accel
    return WheelSegment(bounds=bounds, speed=speed, accel=accel, motor_torque=motor,
                        friction_torque=friction)


def speed_at(segment: WheelSegment, t: ArrayLike) -> NDArray[np.float64]:
    """Wheel speed [rad/s] at time ``t`` [s] from the segment start.

    Parameters
    ----------
    segment : WheelSegment
    t : float or array_like, shape (N,) or (N, 4)
        Times within ``[0, duration]``.

    Returns
    -------
    ndarray, shape (N, 4)
    """
    b = segment.bounds
    tt = np.asarray(t, dtype=float)
    if tt.ndim == b.ndim - 2:
        tt = tt[..., None]
    tt = np.broadcast_to(tt, b.shape[:-1])
    k = np.sum(tt[..., None] >= b[..., 1:-1], axis=-1)[..., None]
    s0 = np.take_along_axis(segment.speed[..., :-1], k, axis=-1)[..., 0]
    a = np.take_along_axis(segment.accel, k, axis=-1)[..., 0]
    lo = np.take_along_axis(b[..., :-1], k, axis=-1)[..., 0]
    return np.asarray(s0 + a * (tt - lo))


def angle_increment(segment: WheelSegment) -> NDArray[np.float64]:
    """Exact wheel rotation over the segment [rad], shape (N, 4) (trapezoid of each phase)."""
    dt = np.diff(segment.bounds, axis=-1)
    return np.sum(0.5 * (segment.speed[..., :-1] + segment.speed[..., 1:]) * dt, axis=-1)


def wheel_momentum(speed: ArrayLike, params: WheelParams) -> NDArray[np.float64]:
    """Wheel angular momentum in the body frame ``J H w`` [N m s], shape (..., 3)."""
    return matmul_rows(params.inertia * np.asarray(speed, dtype=float), params.distribution.T)


def body_torque_segments(
    segment: WheelSegment, params: WheelParams
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Merge the four wheels' events into piecewise-constant body reaction torques.

    Parameters
    ----------
    segment : WheelSegment
        From :func:`wheel_segment`, shapes (N, 4, ...).
    params : WheelParams

    Returns
    -------
    bounds : ndarray, shape (N, 4 * (N_PHASES - 1) + 2)
        Sorted boundaries [s]: 0, every wheel's interior phase boundaries, the duration
        (zero-length sub-segments occur).
    torque : ndarray, shape (N, 4 * (N_PHASES - 1) + 1, 3)
        Reaction torque on the body [N m] in each sub-segment: ``-J H w'``.
    """
    b = segment.bounds
    lead = b.shape[:-2]
    n_sub = b.shape[-2] * (N_PHASES - 1) + 1
    h = b[..., 0, -1]  # (N,) segment durations
    if b.size and bool(np.all(b[..., 1] >= h[..., None])):
        # no event in any wheel (the common case): one constant torque, then zero-length pieces
        merged = np.empty(lead + (n_sub + 1,))
        merged[..., 0] = 0.0
        merged[..., 1:] = h[..., None]
        t0 = matmul_rows(-params.inertia * segment.accel[..., 0], params.distribution.T)
        return merged, np.repeat(t0[..., None, :], n_sub, axis=-2)
    interior = b[..., 1:-1].reshape(lead + (-1,))
    merged = np.concatenate([b[..., 0, :1], np.sort(interior, axis=-1), b[..., 0, -1:]], axis=-1)
    mid = 0.5 * (merged[..., :-1] + merged[..., 1:])[..., :, None]  # (N, S, 1)
    acc = np.broadcast_to(segment.accel[..., None, :, 0], mid.shape[:-1] + b.shape[-2:-1])
    for k in range(1, N_PHASES):  # phase of each wheel at each midpoint
        acc = np.where(mid >= b[..., None, :, k], segment.accel[..., None, :, k], acc)
    torque = matmul_rows(-params.inertia * acc, params.distribution.T)
    return merged, torque


def tacho_step(phase: ArrayLike, angle: ArrayLike, params: WheelParams) -> TachoResult:
    """Count tachometer pulses over one control cycle, carrying the fractional pulse.

    Parameters
    ----------
    phase : array_like, shape (N, 4)
        Fractional pulse phase in ``[0, 1)`` from the previous cycle (zeros at start, or drawn).
    angle : array_like, shape (N, 4)
        Wheel rotation over the cycle [rad] (:func:`angle_increment`, summed over the cycle's
        segments).
    params : WheelParams

    Returns
    -------
    TachoResult
        Signed pulses, carried phase, measured speed ``pulses * K^p / control_period_s``.
    """
    p = np.asarray(phase, dtype=float) + np.asarray(angle, dtype=float) / params.rad_per_pulse
    _check_finite("wheels.tacho_angle", p)
    pulses = np.floor(p)
    frac = p - pulses
    return TachoResult(
        pulses=pulses.astype(np.int64),
        phase=frac,
        measured_speed=pulses * params.rad_per_pulse / params.control_period_s,
    )
