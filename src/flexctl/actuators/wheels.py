"""Reaction wheels: any set of W >= 3 wheels; ETS-VI's skewed 4-wheel set is one case.

Source: ``ets6.md`` section 4.2, eqs. (94)-(101), and ``[wheels]`` of ``ets6_constants.toml`` (the
ETS-VI set); the generalisation to any spin-axis matrix and to ideal torque wheels is documented
in ``docs/actuators_sensors.md``. All functions are pure kernels with a leading batch axis of ``N``
runs and a wheel axis of ``W`` (the columns of the spin-axis matrix ``H``, shape (3, W)); the
engine owns the states (wheel speeds, commanded momenta, tachometer phase) and passes them in and
out. Every wheel constant may differ per wheel (a scalar, or one value per wheel).

Per control cycle (``dt``, 0.25 s for ETS-VI) the engine calls, in this order:

1. :func:`measure_speed` (:func:`tacho_step` when the set has tachometers) with the wheel-angle
   increment of the cycle just propagated (:func:`angle_increment`) -> the measured speed ``w^p``;
2. :func:`wheel_control_step` with the controller's body torque command -> motor torques ``T^m``
   (constant over the next cycle) and the new commanded momentum (state). With a speed loop this
   is (97)-(100); without one (ideal torque wheels) ``T^m = -H^+ T^c`` (:func:`ideal_wheel_step`);
3. :func:`wheel_segment` for each propagation segment (the whole cycle, or pieces of it) -> the
   exact event times, wheel speeds and the piecewise-constant reaction torque on the body
   (:func:`body_torque_segments` merges all the wheels' events).

Distribution and sign inversion
-------------------------------
``H^+ = H^T (H H^T)^-1`` is the minimum-norm right inverse of any rank-3 ``H`` (ETS-VI's
``(3/4) H^T`` is the case of the 4-wheel pyramid). The body feels ``-H J w'`` (the wheels'
reaction). To make the body torque equal the command ``T^c``, the per-wheel command is negated:
``T^h = -H^+ T^c``. With a speed loop it enters the momentum integrator (98) and in steady state
``J w' -> T^h``; an ideal wheel applies it directly. Either way the body torque
``-H J w' -> H H^+ T^c = T^c``.

Torque limit (optional ``max_torque`` per wheel)
-------------------------------------------------
When a distributed wheel torque ``|T^h_j|`` would exceed its ``max_torque_j``, the **whole**
command of that run is scaled by the one factor ``s = min_j max_torque_j / |T^h_j|`` (its
direction is kept; the wheel that sets ``s`` sits exactly at its limit) and the run is flagged
(:class:`WheelControlResult` ``torque_scale``, ``torque_saturated``). With a speed loop the scaling
acts before the momentum integrator. The DAC clip of the speed loop (``counts_limit``) is the
hardware's own saturation, applied per wheel as before and reported in ``saturated``.

Friction and stiction (101)
---------------------------
Coulomb friction against the wheel's spin: ``J w' = T^m - T_s sign(w)`` with ``T_s`` the sliding
friction (ETS-VI: 0.018 N m; default 0) while ``w != 0``. At ``w = 0`` the wheel sticks while
``|T^m| <= max(T_static, T_s)``: it sticks for ``|T^m| <= T_static`` by the static limit, and,
when sliding friction exceeds static friction (ETS-VI's constants), any breakaway with
``|T^m| <= T_s`` would decelerate straight back to zero (the Filippov solution stays at rest), so
it is held too. A spinning wheel whose net torque opposes its spin reaches zero at an exact time;
it then sticks or reverses by the rule above.

Speed limit
-----------
At ``|w| = max_speed`` the drive electronics cut the motor torque whenever it would push the speed
beyond the limit; the limit of that cut-and-resume cycle is a motor torque equal to the friction,
so the wheel is **held at exactly the limit** with zero net torque (zero reaction on the body) for
as long as the command pushes outward. A command pushing inward releases it at once.

Speed loop quantisation (99)-(100), optional
--------------------------------------------
``T^w = K^w (J w^h - J w^p)``; ``c = clip(round_half_even(K^c T^w), -counts_limit,
counts_limit)``; ``T^m = K^t c`` (ETS-VI: 127 counts = 0.1 N m commanded, 0.12 N m delivered).
The four constants ``speed_loop_gain``, ``quantizer_counts_per_nm``, ``counts_limit``,
``torque_per_count`` are given all or none (for the whole set).

Tachometer, optional
--------------------
``tacho_pulses_per_rev`` pulses per revolution (ETS-VI: 90). The wheel's angle in pulse units is
``p``; the pulses counted in a cycle are ``floor(p_end) - floor(p_start)`` (signed), the fractional
phase is carried to the next cycle, so the counted pulses plus the phase always sum to the total
angle. ``w^p = pulses * K^p / dt``. Without a tachometer the measured speed is the exact wheel
speed at the sample (:func:`measure_speed`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import KW_ONLY, dataclass
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexctl import _validate as v
from flexctl.errors import ParameterError
from flexctl.sim.rowwise import matmul_rows

__all__ = [
    "N_PHASES",
    "WheelParams",
    "WheelControlResult",
    "IdealWheelResult",
    "LimitedTorque",
    "WheelSegment",
    "TachoResult",
    "distribution_from_angles",
    "stack_axes",
    "pseudo_inverse",
    "distribute",
    "distribute_limited",
    "wheel_control_step",
    "ideal_wheel_step",
    "wheel_segment",
    "speed_at",
    "angle_increment",
    "body_torque_segments",
    "wheel_momentum",
    "tacho_step",
    "measure_speed",
]

N_PHASES = 3  # at most: decelerate to 0, accelerate to the opposite limit, held at the limit
_RPM = 2.0 * np.pi / 60.0
_UNIT_TOL = 1e-6  # |axis| = 1 to this (the description's rule)
_RANK_RTOL = 1e-6  # smallest / largest singular value of H below this counts as rank-deficient
_SPEED_LOOP = ("speed_loop_gain", "quantizer_counts_per_nm", "counts_limit", "torque_per_count")
_PER_WHEEL_KEY = {"distribution": "axis", "names": "name"}  # field -> key of one [[wheels]] table


def _frozen(arr: ArrayLike) -> NDArray[Any]:
    out = np.array(arr, copy=True)
    out.flags.writeable = False
    return out


def _items(value: Any) -> list[Any]:
    """The entries of a per-wheel sequence as given (an array's as Python numbers)."""
    return np.asarray(value).tolist() if isinstance(value, np.ndarray) else list(value)


def _uniform(value: Any) -> Any:
    """A per-wheel array whose entries are one float64 bit pattern -> that float (the kernels
    then broadcast a scalar: the same arithmetic, fewer array operands); else unchanged."""
    if isinstance(value, np.ndarray) and value.size:
        flat = np.asarray(value, dtype=float).ravel()
        if np.all(flat.view(np.int64) == flat[:1].view(np.int64)):
            return float(flat[0])
    return value


def _integer(field: str, value: Any) -> int:
    """``value`` as an int >= 1 (an integer type: 127.0 is refused like 12.5)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ParameterError(field, value, "must be an integer >= 1")
    return int(value)


def _positive_or_inf(field: str, value: Any) -> float:
    """``value`` as a float > 0; ``inf`` allowed (``max_torque``: no limit for that wheel)."""
    if not isinstance(value, bool) and isinstance(value, float | np.floating) and value == math.inf:
        return math.inf
    x = v.finite(field, value)
    if not x > 0.0:
        raise ParameterError(field, value, "must be > 0 (inf: no limit)")
    return x


def distribution_from_angles(
    elevation_deg: float, azimuth_deg: float, *, count: int = 4
) -> NDArray[np.float64]:
    """Spin axes of a skewed pyramid of ``count`` wheels, shape (3, count) (eq. 94's ``H^w``).

    Wheel ``j`` (0-based) has azimuth ``azimuth + (360 deg / count) * j`` from ``+b1`` about
    ``+b3`` and elevation above the b1-b2 plane toward ``+b3``:
    ``h_j = [cos el cos az_j, cos el sin az_j, sin el]``. ETS-VI: ``count = 4`` (90 deg apart).
    """
    if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 3:
        raise ParameterError("wheels.count", count, "must be an integer >= 3")
    el = np.deg2rad(v.finite("wheels.elevation_deg", elevation_deg))
    az = np.deg2rad(v.finite("wheels.azimuth_deg", azimuth_deg)
                    + (360.0 / int(count)) * np.arange(int(count)))
    return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az),
                     np.full(int(count), np.sin(el))])


def stack_axes(axes: Sequence[ArrayLike], key_prefix: str = "wheels") -> NDArray[np.float64]:
    """The spin-axis matrix ``H`` (3, W) from one 3-vector per wheel, each checked for shape.

    A wrong axis is named ``{key_prefix}[k].axis`` (e.g. ``wheels[2].axis: expected 3, got 2``).
    Unit length and rank are checked by :class:`WheelParams`.
    """
    if isinstance(axes, str | bytes) or not isinstance(axes, Sequence) or not axes:
        raise ParameterError(f"{key_prefix}[*].axis", axes, "must be a list of 3-vectors")
    cols = [v.matrix_shape(f"{key_prefix}[{k}].axis", a, (3,)) for k, a in enumerate(axes)]
    return np.stack(cols, axis=1)


def pseudo_inverse(distribution: ArrayLike) -> NDArray[np.float64]:
    """Minimum-norm right inverse ``H^+ = H^T (H H^T)^-1``, shape (W, 3) (eq. 96)."""
    h = np.asarray(distribution, dtype=float)
    return np.asarray(np.linalg.solve(h @ h.T, h).T)


class _Kernel(NamedTuple):
    """Kernel-facing constants: a float where the constant is one scalar, else shape (W,)."""

    inertia: Any
    sliding: Any
    hold: Any
    max_speed: Any
    max_speed_min: float
    max_torque: Any  # None: no limit
    gain: Any
    kc: Any
    lim: Any  # counts limit as float(s)
    kt: Any
    rad_per_pulse: Any
    dt: float
    frictionless: bool  # some wheel without sliding friction (event times may overflow to inf)
    inertia_col: Any  # inertia broadcasting against (..., W, phases)


class _KernelOne(NamedTuple):
    """:class:`_Kernel` as lists of one Python float per wheel (None: absent), for the
    one-run float twins of the kernels (:func:`_tacho_one`, :func:`_control_one`,
    :func:`_segment_one`)."""

    inertia: list[float]
    sliding: list[float]
    hold: list[float]
    max_speed: list[float]
    max_speed_min: float
    gain: list[float] | None
    kc: list[float] | None
    lim: list[float] | None
    kt: list[float] | None
    rad_per_pulse: list[float] | None
    dt: float
    limited: bool  # some wheel has a torque limit (the float path does not apply it)
    friction: list[tuple[float, float, float, float]]  # per wheel (sliding, hold, inertia,
    # max_speed), for :func:`_segment_one`
    loop: list[tuple[float, float, float, float, float]] | None  # per wheel (gain, inertia,
    # kc, lim, kt) of the speed loop (None: ideal torque wheels), for :func:`_control_one`


@dataclass(frozen=True, eq=False)
class WheelParams:
    """Reaction-wheel set constants (frozen, validated). SI units; any number ``W >= 3`` of wheels.

    Every per-wheel constant is one number (the same for every wheel) or a sequence of ``W``
    numbers (wheel ``j`` = column ``j`` of ``distribution``); a scalar stays a float, a sequence
    becomes a read-only array of shape (W,) (:meth:`per_wheel` always gives shape (W,)). Without
    the optional constants a wheel is an ideal torque actuator: no speed loop, no quantiser, no
    friction, the exact speed as measurement; the speed limit always applies.

    Parameters
    ----------
    distribution : array_like, shape (3, W)
        Unit spin axes ``H`` (columns) in the body frame; rank 3 (so ``W >= 3``).
    inertia : float or array_like (W,)
        Wheel spin inertia ``J`` [kg m^2], > 0. Default 0.0164 (ETS-VI's).
    max_speed_rpm : float or array_like (W,)
        Speed limit [rpm], > 0. Default 3500 (ETS-VI's).
    max_torque : float or array_like (W,), optional
        Largest wheel torque command ``|T^h|`` [N m], > 0 (``inf`` = no limit for that wheel).
        Default None: no limit. Exceeding it scales the run's whole command (module docstring).
    static_friction : float or array_like (W,)
        Friction bound at zero speed [N m], >= 0. Default 0.
    sliding_friction : float or array_like (W,)
        Coulomb friction while spinning [N m], >= 0. Default 0.
    speed_loop_gain : float or array_like (W,), optional
        ``K^w`` [1/s], > 0 (ETS-VI: 1).
    quantizer_counts_per_nm : float or array_like (W,), optional
        ``K^c`` [counts / N m], > 0 (ETS-VI: 1270, 127 counts = 0.1 N m).
    counts_limit : int or array_like of int (W,), optional
        DAC limit [counts], >= 1 (ETS-VI: 127).
    torque_per_count : float or array_like (W,), optional
        ``K^t`` [N m / count], > 0 (ETS-VI: 0.12 / 127). The four speed-loop constants are given
        all or none; none (default) = ideal torque wheels.
    tacho_pulses_per_rev : int or array_like of int (W,), optional
        Tachometer pulses per revolution, >= 1 (ETS-VI: 90). None (default): the measured speed
        is the exact speed at the sample.
    control_period_s : float
        Speed-loop and tachometer period [s], > 0 (0.25).
    names : sequence of str, optional
        One unique non-empty name per wheel; default ``"1"`` ... ``"W"``.
    key_prefix : str
        Prefix of the keys named in errors (default ``"wheels"``).
    key_per_wheel : bool
        Name errors as keys of one ``[[wheels]]`` table, ``{key_prefix}[k].axis`` /
        ``{key_prefix}[k].inertia`` (True), or as this class's fields,
        ``{key_prefix}.distribution[:, k]`` / ``{key_prefix}.inertia[k]`` (False, default).
    """

    distribution: NDArray[np.float64]
    _: KW_ONLY
    inertia: Any = 0.0164
    max_speed_rpm: Any = 3500.0
    max_torque: Any = None
    static_friction: Any = 0.0
    sliding_friction: Any = 0.0
    speed_loop_gain: Any = None
    quantizer_counts_per_nm: Any = None
    counts_limit: Any = None
    torque_per_count: Any = None
    tacho_pulses_per_rev: Any = None
    control_period_s: float = 0.25
    names: Any = None
    key_prefix: str = "wheels"
    key_per_wheel: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.key_prefix, str) or not self.key_prefix:
            raise ParameterError("wheels.key_prefix", self.key_prefix, "must be a non-empty string")
        if not isinstance(self.key_per_wheel, bool):
            raise ParameterError(f"{self.key_prefix}.key_per_wheel", self.key_per_wheel,
                                 "must be true or false")
        h = self._check_axes(self.distribution)
        object.__setattr__(self, "distribution", _frozen(h))
        pos, nonneg = v.positive, v.nonnegative
        for name, rule, optional in (
            ("inertia", pos, False), ("max_speed_rpm", pos, False),
            ("max_torque", _positive_or_inf, True),
            ("static_friction", nonneg, False), ("sliding_friction", nonneg, False),
            ("speed_loop_gain", pos, True), ("quantizer_counts_per_nm", pos, True),
            ("torque_per_count", pos, True),
        ):
            object.__setattr__(self, name, self._per_wheel(name, rule, optional))
        for name in ("counts_limit", "tacho_pulses_per_rev"):
            object.__setattr__(self, name, self._per_wheel(name, _integer, True, np.int64))
        given = [n for n in _SPEED_LOOP if getattr(self, n) is not None]
        if given and len(given) < len(_SPEED_LOOP):
            missing = next(n for n in _SPEED_LOOP if getattr(self, n) is None)
            raise ParameterError(
                self._key(missing), None,
                f"is required with {given[0]} (the speed-loop constants "
                + ", ".join(_SPEED_LOOP) + " are given all or none)", show_value=False)
        object.__setattr__(self, "control_period_s",
                           v.positive(self._key("control_period_s"), self.control_period_s))
        object.__setattr__(self, "names", self._check_names(self.names))

    # ------------------------------------------------------------------ validation helpers
    def _key(self, field: str, k: int | None = None) -> str:
        if k is None:
            return f"{self.key_prefix}.{field}"
        if self.key_per_wheel:
            return f"{self.key_prefix}[{k}].{_PER_WHEEL_KEY.get(field, field)}"
        if field == "distribution":
            return f"{self.key_prefix}.distribution[:, {k}]"
        return f"{self.key_prefix}.{field}[{k}]"

    def _check_axes(self, value: Any) -> NDArray[np.float64]:
        field = "distribution"
        whole = f"{self.key_prefix}[*].axis" if self.key_per_wheel else self._key(field)
        h = v.finite_array(whole, value)
        if h.ndim != 2 or h.shape[0] != 3:
            got = " x ".join(str(n) for n in h.shape) if h.ndim else "a scalar"
            raise ParameterError(whole, h.shape,
                                 f"expected 3 x W (one column per wheel), got {got}",
                                 show_value=False)
        norms = np.linalg.norm(h, axis=0)
        for k in range(h.shape[1]):
            if abs(norms[k] - 1.0) > _UNIT_TOL:
                raise ParameterError(self._key(field, k), h[:, k].tolist(),
                                     f"must be a unit vector (norm 1 to {_UNIT_TOL:g}, "
                                     f"norm {norms[k]:.9g})")
        sv = np.linalg.svd(h, compute_uv=False)
        rank = int(np.count_nonzero(sv > _RANK_RTOL * sv[0]))
        if rank < 3:
            raise ParameterError(
                whole, h.T.tolist(),
                f"the {h.shape[1]} spin axes must span three dimensions (rank 3, smallest "
                f"singular value > {_RANK_RTOL:g} of the largest; rank {rank})")
        return h

    def _shape_error(self, field: str, arr: NDArray[Any]) -> ParameterError:
        w = self.n_wheels
        return ParameterError(self._key(field), list(arr.shape),
                              f"must be one number or {w} (one per wheel), got shape "
                              f"{tuple(arr.shape)}", show_value=False)

    def _per_wheel(self, field: str, rule: Any, optional: bool, dtype: Any = float) -> Any:
        """One number (kept a Python number) or one per wheel (a read-only (W,) array), each
        checked by ``rule(key, x)``. ``None`` entries: ``max_torque`` -> inf (no limit); all
        ``None`` -> absent (optional fields); else the wheel is named."""
        value = getattr(self, field)
        if value is not None and np.ndim(value) == 0 and not isinstance(value, np.ndarray):
            return rule(self._key(field), value)
        if value is not None and isinstance(value, np.ndarray) and value.ndim == 0:
            return rule(self._key(field), value.item())
        items = None if value is None else _items(value)
        if items is not None and (len(items) != self.n_wheels
                                  or any(np.ndim(x) != 0 for x in items)):
            raise self._shape_error(field, np.asarray(value, dtype=object))
        if items is None or all(x is None for x in items):
            if optional:
                return None
            raise ParameterError(self._key(field), None, "is required", show_value=False)
        if field == "max_torque":
            items = [math.inf if x is None else x for x in items]
        for k, x in enumerate(items):
            if x is None:
                raise ParameterError(self._key(field, k), None,
                                     "is required like the other wheels (all or none)",
                                     show_value=False)
        return _frozen(np.array([rule(self._key(field, k), x) for k, x in enumerate(items)],
                                dtype=dtype))

    def _check_names(self, names: Any) -> tuple[str, ...]:
        w = self.n_wheels
        if names is None:
            return tuple(str(k + 1) for k in range(w))
        if isinstance(names, str) or not isinstance(names, Sequence | np.ndarray):
            raise ParameterError(self._key("names"), names, f"must be a list of {w} names")
        out = list(names)
        if len(out) != w:
            raise ParameterError(self._key("names"), out, f"must have {w} entries (one per wheel)")
        for k, name in enumerate(out):
            if not isinstance(name, str) or not name.strip():
                raise ParameterError(self._key("names", k), name, "must be a non-empty string")
            if name in out[:k]:
                raise ParameterError(self._key("names", k), name, "must be unique")
        return tuple(str(x) for x in out)

    # ------------------------------------------------------------------ builders
    @classmethod
    def from_constants(cls, constants: Mapping[str, Any], **overrides: Any) -> WheelParams:
        """Build from the parsed constants document (``[wheels]``; ``simulation.control_period_s``).

        ``distribution`` is taken as tabulated when present, else computed from
        ``elevation_deg`` / ``azimuth_deg`` (:func:`distribution_from_angles`, ``count`` wheels,
        default 4). Keys of the table not given take this class's defaults (ideal wheels). A
        ``[[wheels]]`` array of tables (one per wheel, the description schema's keys) goes to
        :meth:`from_wheels` (errors then name ``wheels.<field>[k]``, as for the table).
        """
        t = constants.get("wheels")
        sim = constants.get("simulation")
        period = sim.get("control_period_s", 0.25) if isinstance(sim, Mapping) else 0.25
        if isinstance(t, list) and t and all(isinstance(x, Mapping) for x in t):
            return cls.from_wheels(t, period, key_per_wheel=False, **overrides)
        if not isinstance(t, Mapping):
            raise ParameterError("wheels", None, "is missing from the constants", show_value=False)
        kwargs: dict[str, Any] = {}
        if "distribution" in t:
            kwargs["distribution"] = t["distribution"]
        elif "elevation_deg" in t and "azimuth_deg" in t:
            kwargs["distribution"] = distribution_from_angles(
                t["elevation_deg"], t["azimuth_deg"], count=t.get("count", 4))
        else:
            raise ParameterError("wheels.distribution", None,
                                 "is missing (give it or elevation_deg and azimuth_deg)",
                                 show_value=False)
        for key in ("inertia", "max_speed_rpm", "max_torque", "static_friction",
                    "sliding_friction", *_SPEED_LOOP, "tacho_pulses_per_rev", "names"):
            if key in t:
                kwargs[key] = t[key]
        kwargs["control_period_s"] = period
        kwargs.update(overrides)
        out = cls(**kwargs)
        if "count" in t and t["count"] != out.n_wheels:
            raise ParameterError("wheels.count", t["count"],
                                 f"must equal the {out.n_wheels} columns of wheels.distribution")
        return out

    @classmethod
    def from_wheels(
        cls, wheels: Sequence[Any], control_period_s: float = 0.25, *,
        key_prefix: str = "wheels", key_per_wheel: bool = True, **overrides: Any,
    ) -> WheelParams:
        """Build from one record per wheel (an object or a mapping with ``name``, ``axis`` (3,)
        and the per-wheel fields of this class, each a number or None/absent), e.g. the
        description's ``[[wheels]]`` tables. Errors name ``{key_prefix}[k].<key>``
        (``key_per_wheel=False``: ``{key_prefix}.<field>[k]``).
        """
        if isinstance(wheels, str | bytes) or not isinstance(wheels, Sequence) or not wheels:
            raise ParameterError(key_prefix, wheels, "must be a non-empty list of wheels")

        def get(w: Any, name: str, default: Any = None) -> Any:
            return w.get(name, default) if isinstance(w, Mapping) else getattr(w, name, default)

        kwargs: dict[str, Any] = {
            name: [get(w, name) for w in wheels]
            for name in ("inertia", "max_speed_rpm", "max_torque", "static_friction",
                         "sliding_friction", *_SPEED_LOOP, "tacho_pulses_per_rev")
        }
        for name in ("static_friction", "sliding_friction"):  # absent = 0
            kwargs[name] = [0.0 if x is None else x for x in kwargs[name]]
        kwargs.update(
            distribution=stack_axes([get(w, "axis", []) for w in wheels], key_prefix),
            names=[get(w, "name") for w in wheels], control_period_s=control_period_s,
            key_prefix=key_prefix, key_per_wheel=key_per_wheel)
        kwargs.update(overrides)
        return cls(**kwargs)

    # ------------------------------------------------------------------ derived constants
    @property
    def n_wheels(self) -> int:
        """Number of wheels ``W``."""
        return int(np.shape(self.distribution)[1])

    @property
    def has_speed_loop(self) -> bool:
        """Whether the set has the speed loop (97)-(100) (else: ideal torque wheels)."""
        return self.speed_loop_gain is not None

    @property
    def has_tachometer(self) -> bool:
        """Whether the speed is measured by a pulse tachometer (else exactly)."""
        return self.tacho_pulses_per_rev is not None

    @property
    def has_torque_limit(self) -> bool:
        """Whether any wheel has a finite ``max_torque``."""
        return self._k.max_torque is not None

    def per_wheel(self, name: str) -> NDArray[Any] | None:
        """A per-wheel constant as a read-only array of shape (W,) (None if not given).

        ``name`` is a field (``"inertia"``, ``"max_torque"``, ...) or ``"max_speed"`` [rad/s] /
        ``"hold_friction"`` [N m].
        """
        allowed = ("inertia", "max_speed_rpm", "max_torque", "static_friction", "sliding_friction",
                   *_SPEED_LOOP, "tacho_pulses_per_rev", "max_speed", "hold_friction")
        if name not in allowed:
            raise ParameterError("wheels.per_wheel", name, "must be one of " + ", ".join(allowed))
        val = getattr(self, name)
        if val is None:
            return None
        return _frozen(np.broadcast_to(val, (self.n_wheels,)))

    @cached_property
    def pinv(self) -> NDArray[np.float64]:
        """``H^+``, shape (W, 3) (computed once)."""
        return _frozen(pseudo_inverse(self.distribution))

    @cached_property
    def max_speed(self) -> Any:
        """Speed limit [rad/s] (float, or shape (W,) when given per wheel)."""
        if isinstance(self.max_speed_rpm, float):
            return self.max_speed_rpm * _RPM
        return _frozen(self.max_speed_rpm * _RPM)

    @cached_property
    def hold_friction(self) -> Any:
        """Largest motor torque a wheel at rest cannot overcome: ``max(static, sliding)`` [N m]."""
        if isinstance(self.static_friction, float) and isinstance(self.sliding_friction, float):
            return max(self.static_friction, self.sliding_friction)
        return _frozen(np.maximum(self.static_friction, self.sliding_friction))

    @property
    def rad_per_pulse(self) -> Any:
        """``K^p = 2 pi / pulses_per_rev`` [rad] (None without a tachometer)."""
        if self.tacho_pulses_per_rev is None:
            return None
        return 2.0 * np.pi / self.tacho_pulses_per_rev

    @cached_property
    def momentum_matrix(self) -> NDArray[np.float64]:
        """``(J H)^T``, shape (W, 3) [N m s / (rad/s)]: body-frame momentum = ``speed @ this``."""
        j = np.asarray(self.inertia, dtype=float)
        return _frozen(j[..., None] * self.distribution.T)

    @cached_property
    def _k1(self) -> _KernelOne:
        """The kernel constants as one Python float per wheel (the one-run float path)."""
        w = self.n_wheels

        def per(value: Any) -> Any:
            return None if value is None else np.broadcast_to(
                np.asarray(value, dtype=float), (w,)).tolist()

        k = self._k
        return _KernelOne(
            inertia=per(k.inertia), sliding=per(k.sliding), hold=per(k.hold),
            max_speed=per(k.max_speed), max_speed_min=k.max_speed_min,
            gain=per(k.gain), kc=per(k.kc), lim=per(k.lim), kt=per(k.kt),
            rad_per_pulse=per(k.rad_per_pulse), dt=k.dt, limited=k.max_torque is not None,
            friction=list(zip(per(k.sliding), per(k.hold), per(k.inertia), per(k.max_speed),
                              strict=True)),
            loop=None if k.gain is None else list(zip(
                per(k.gain), per(k.inertia), per(k.kc), per(k.lim), per(k.kt), strict=True)))

    @cached_property
    def _k(self) -> _Kernel:
        mt = self.max_torque
        if mt is not None and not np.any(np.isfinite(mt)):
            mt = None  # every wheel unlimited
        inertia = _uniform(self.inertia)
        lim = None if self.counts_limit is None else _uniform(
            np.asarray(self.counts_limit, dtype=float))
        return _Kernel(
            inertia=inertia, sliding=_uniform(self.sliding_friction),
            hold=_uniform(self.hold_friction), max_speed=_uniform(self.max_speed),
            max_speed_min=float(np.min(self.max_speed)), max_torque=mt,
            gain=_uniform(self.speed_loop_gain), kc=_uniform(self.quantizer_counts_per_nm),
            lim=lim, kt=_uniform(self.torque_per_count),
            rad_per_pulse=_uniform(self.rad_per_pulse), dt=self.control_period_s,
            frictionless=bool(np.any(np.asarray(self.sliding_friction) == 0.0)),
            inertia_col=inertia if isinstance(inertia, float) else _frozen(inertia[:, None]))


class WheelControlResult(NamedTuple):
    """Output of :func:`wheel_control_step` (shape (N, W) unless noted).

    Attributes
    ----------
    momentum_cmd : ndarray
        New commanded wheel momentum ``J w^h`` [N m s] (state for the next cycle; for ideal wheels
        the integral of the applied wheel torque command).
    loop_torque : ndarray
        ``T^w`` [N m] before quantisation (ideal wheels: the motor torque).
    counts : ndarray of int64
        DAC counts in ``[-counts_limit, counts_limit]`` (ideal wheels: zeros).
    motor_torque : ndarray
        ``T^m`` [N m], to hold constant over the next cycle.
    saturated : ndarray of bool
        Where the DAC limit was reached (ideal wheels: False).
    torque_scale : ndarray, shape (N,)
        Factor in ``(0, 1]`` applied to the run's body torque command by the ``max_torque`` limit
        (1 where nothing saturated or no limit is set).
    torque_saturated : ndarray of bool, shape (N,)
        Where the command was scaled (``torque_scale < 1``, or a wheel at exactly its limit after
        rounding).
    """

    momentum_cmd: NDArray[np.float64]
    loop_torque: NDArray[np.float64]
    counts: NDArray[np.int64]
    motor_torque: NDArray[np.float64]
    saturated: NDArray[np.bool_]
    torque_scale: NDArray[np.float64]
    torque_saturated: NDArray[np.bool_]


class IdealWheelResult(NamedTuple):
    """Output of :func:`ideal_wheel_step`.

    Attributes
    ----------
    motor_torque : ndarray, shape (N, W)
        ``T^m = -H^+ (s T^c)`` [N m], to hold constant over the next cycle.
    torque_scale : ndarray, shape (N,)
        ``s`` in ``(0, 1]`` (see :class:`WheelControlResult`).
    torque_saturated : ndarray of bool, shape (N,)
    """

    motor_torque: NDArray[np.float64]
    torque_scale: NDArray[np.float64]
    torque_saturated: NDArray[np.bool_]


class LimitedTorque(NamedTuple):
    """Output of :func:`distribute_limited`.

    Attributes
    ----------
    wheel_torque : ndarray, shape (N, W)
        ``H^+ (s T^c)`` [N m] (no sign inversion).
    scale : ndarray, shape (N,)
        ``s`` in ``(0, 1]``.
    saturated : ndarray of bool, shape (N,)
    """

    wheel_torque: NDArray[np.float64]
    scale: NDArray[np.float64]
    saturated: NDArray[np.bool_]


class WheelSegment(NamedTuple):
    """Exact wheel motion over one segment of constant motor torque (shapes (N, W, ...)).

    Attributes
    ----------
    bounds : ndarray, shape (N, W, N_PHASES + 1)
        Phase boundaries [s] from the segment start; ``bounds[..., 0] = 0``,
        ``bounds[..., -1] = duration``; unused phases have zero length.
    speed : ndarray, shape (N, W, N_PHASES + 1)
        Wheel speed [rad/s] at each boundary (``speed[..., -1]`` is the end speed; exactly 0 or
        ``+-max_speed`` after those events).
    accel : ndarray, shape (N, W, N_PHASES)
        Constant ``w'`` [rad/s^2] within each phase.
    motor_torque : ndarray, shape (N, W, N_PHASES)
        Effective motor torque [N m] (reduced to the friction at the speed limit).
    friction_torque : ndarray, shape (N, W, N_PHASES)
        Friction torque on the wheel [N m] (the signed value that acts, so that
        ``J accel = motor_torque - friction_torque``).
    """

    bounds: NDArray[np.float64]
    speed: NDArray[np.float64]
    accel: NDArray[np.float64]
    motor_torque: NDArray[np.float64]
    friction_torque: NDArray[np.float64]


class TachoResult(NamedTuple):
    """Output of :func:`tacho_step` / :func:`measure_speed` (shape (N, W)).

    Attributes
    ----------
    pulses : ndarray of int64
        Signed pulses counted in the cycle (zeros without a tachometer).
    phase : ndarray
        Fractional pulse phase in ``[0, 1)`` carried to the next cycle.
    measured_speed : ndarray
        ``w^p = pulses * K^p / dt`` [rad/s] (the exact speed without a tachometer).
    """

    pulses: NDArray[np.int64]
    phase: NDArray[np.float64]
    measured_speed: NDArray[np.float64]


def distribute(torque_cmd: ArrayLike, params: WheelParams) -> NDArray[np.float64]:
    """Per-wheel torque command ``T^h = H^+ T^c`` (97), shape (..., W) [N m]; no sign inversion,
    no torque limit."""
    return matmul_rows(np.asarray(torque_cmd, dtype=float), params.pinv.T)


def _limit(
    th: NDArray[np.float64], params: WheelParams
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Scale each run's wheel torques ``th`` (..., W) by one factor to the ``max_torque`` limit."""
    lead = th.shape[:-1]
    m = params._k.max_torque
    if m is None:
        return th, np.ones(lead), np.zeros(lead, dtype=bool)
    mag = np.abs(th)
    sat = np.any(mag > m, axis=-1)
    if not sat.any():
        return th, np.ones(lead), sat
    ratio = mag / m
    r = np.max(ratio, axis=-1)
    scale = np.where(sat, 1.0 / np.where(sat, r, 1.0), 1.0)
    mb = np.broadcast_to(m, th.shape)
    out = np.clip(th * scale[..., None], -mb, mb)  # the clip only removes a rounding ulp
    top = sat[..., None] & (ratio == r[..., None])  # the wheel(s) setting the factor
    return np.where(top, np.copysign(mb, th), out), scale, sat


def distribute_limited(torque_cmd: ArrayLike, params: WheelParams) -> LimitedTorque:
    """``T^h = H^+ (s T^c)`` with the largest ``s <= 1`` that keeps every ``|T^h_j| <=
    max_torque_j`` (one factor per run: the direction of the command is kept).

    Parameters
    ----------
    torque_cmd : array_like, shape (N, 3)
        Body torque command [N m].
    params : WheelParams

    Returns
    -------
    LimitedTorque
    """
    tc = np.asarray(torque_cmd, dtype=float)
    _check_finite("wheels.torque_cmd", tc)
    th, scale, sat = _limit(distribute(tc, params), params)
    return LimitedTorque(wheel_torque=th, scale=scale, saturated=sat)


def ideal_wheel_step(torque_cmd: ArrayLike, params: WheelParams) -> IdealWheelResult:
    """Ideal torque wheels: ``T^m = -H^+ (s T^c)``, held over the next cycle (no speed loop).

    Parameters
    ----------
    torque_cmd : array_like, shape (N, 3)
        Body torque command ``T^c`` [N m].
    params : WheelParams
        Any set (its speed-loop and tachometer constants are not used).

    Returns
    -------
    IdealWheelResult
        The body torque is ``-H (T^m - friction)``: ``s T^c`` while no wheel is at rest by
        stiction, sliding with friction or held at its speed limit.
    """
    tc = np.asarray(torque_cmd, dtype=float)
    _check_finite("wheels.torque_cmd", tc)
    th, scale, sat = _limit(-matmul_rows(tc, params.pinv.T), params)
    return IdealWheelResult(motor_torque=th, torque_scale=scale, torque_saturated=sat)


def wheel_control_step(
    momentum_cmd: ArrayLike,
    torque_cmd: ArrayLike,
    measured_speed: ArrayLike,
    params: WheelParams,
    *,
    wheel_torque: ArrayLike | None = None,
) -> WheelControlResult:
    """One speed-loop cycle: (97)-(100) with the sign inversion (ideal wheels: the command).

    ``T^h = -H^+ (s T^c)`` (``s`` the ``max_torque`` factor, 1 without a limit);
    ``J w^h <- J w^h + T^h dt`` (the command is constant over the cycle, so the rectangle sum is
    the exact integral (98)); ``T^w = K^w (J w^h - J w^p)`` with the **updated** command;
    ``T^m = K^t clip(round(K^c T^w), +-counts_limit)``. Without a speed loop
    (``params.has_speed_loop`` false) ``T^m = T^h`` (:func:`ideal_wheel_step`) and the momentum
    command still integrates ``T^h``; ``measured_speed`` is then checked but not used.

    Parameters
    ----------
    momentum_cmd : array_like, shape (N, W)
        Commanded wheel momentum ``J w^h`` [N m s] from the previous cycle.
    torque_cmd : array_like, shape (N, 3)
        Body torque command ``T^c`` [N m] (roll, pitch, yaw).
    measured_speed : array_like, shape (N, W)
        Measured speed ``w^p`` [rad/s] (:func:`measure_speed`).
    params : WheelParams
    wheel_torque : array_like, shape (N, W), optional
        Per-wheel commands instead of the body torque: the torque each wheel is to exert on the
        body along its spin axis [N m] (``T^h = -wheel_torque``; ``torque_cmd`` is then unused;
        null-space commands, e.g. for momentum management, are possible).

    Returns
    -------
    WheelControlResult
    """
    hc = np.asarray(momentum_cmd, dtype=float)
    tc = np.asarray(torque_cmd, dtype=float)
    wp = np.asarray(measured_speed, dtype=float)
    for name, arr in (("momentum_cmd", hc), ("torque_cmd", tc), ("measured_speed", wp)):
        _check_finite(f"wheels.{name}", arr)
    k = params._k
    if wheel_torque is None:
        th = -matmul_rows(tc, params.pinv.T)
    else:
        th = -np.asarray(wheel_torque, dtype=float)
        _check_finite("wheels.wheel_torque", th)
    if k.max_torque is None:
        scale, tsat = np.empty(th.shape[:-1]), np.zeros(th.shape[:-1], dtype=bool)
        scale.fill(1.0)
    else:
        th, scale, tsat = _limit(th, params)
    h_new = hc + th * k.dt
    if k.gain is None:  # ideal torque wheels
        return WheelControlResult(
            momentum_cmd=h_new, loop_torque=th, counts=np.zeros(th.shape, dtype=np.int64),
            motor_torque=th, saturated=np.zeros(th.shape, dtype=bool), torque_scale=scale,
            torque_saturated=tsat)
    tw = k.gain * (h_new - k.inertia * wp)
    raw = np.rint(k.kc * tw)
    lim = k.lim
    clipped = np.clip(raw, -lim, lim)
    return WheelControlResult(
        momentum_cmd=h_new,
        loop_torque=tw,
        counts=clipped.astype(np.int64),
        motor_torque=clipped * k.kt,
        saturated=np.abs(raw) >= lim,
        torque_scale=scale,
        torque_saturated=tsat,
    )


def _phase(
    w: NDArray[np.float64], tm: NDArray[np.float64], k: _Kernel, near: bool
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Acceleration, effective motor torque, time to the next event and the speed there.

    ``near``: whether some ``|w|`` reaches the smallest speed limit. Every result element depends
    on that element's inputs only (the batch-wide tests merely skip work that changes nothing).
    Written with as few NumPy calls as possible: it runs every control cycle.
    """
    ts = k.sliding
    wmax = k.max_speed
    d = np.sign(w)
    any_rest = np.count_nonzero(w) < w.size
    if any_rest:  # breakaway where the motor overcomes the hold torque; stuck otherwise
        d = np.where((d == 0.0) & (np.abs(tm) > k.hold), np.sign(tm), d)
    a = (tm - ts * d) / k.inertia
    if any_rest:
        a = np.where(d == 0.0, 0.0, a)
    ad = a * d
    motor = tm
    if near:  # held at the limit while pushing outward
        held = (ad > 0.0) & (np.abs(w) >= wmax)
        a = np.where(held, 0.0, a)
        ad = np.where(held, 0.0, ad)
        motor = np.where(held, ts * d, tm)
    to_zero = ad < 0.0
    outward = ad > 0.0
    target = wmax * d
    t_ev = np.full(w.shape, np.inf)
    # (a tiny |a|, e.g. a subnormal torque on a frictionless wheel, overflows to inf = no event)
    np.divide(-w, a, out=t_ev, where=to_zero)
    np.divide(target - w, a, out=t_ev, where=outward)
    w_ev = np.where(to_zero, 0.0, target)
    return a, motor, t_ev, w_ev


def _check_finite(field: str, arr: NDArray[np.float64]) -> None:
    if not math.isfinite(float(np.sum(arr))) and not np.all(np.isfinite(arr)):
        raise ParameterError(field, float(arr[~np.isfinite(arr)].flat[0]), "must be finite")


def _phases(
    w: NDArray[np.float64], tm: NDArray[np.float64], h: float, kc: _Kernel, near: bool,
    bounds: NDArray[np.float64], speed: NDArray[np.float64], accel: NDArray[np.float64],
    motor: NDArray[np.float64],
) -> None:
    """Fill the phases of :func:`wheel_segment` (``bounds[..., 0]``, ``speed[..., 0]`` given)."""
    t: Any = 0.0
    live: Any = None  # after an event: the wheels still in it (the others keep their last phase)
    for k in range(N_PHASES):
        a, m, t_ev, w_ev = _phase(w, tm, kc, near)
        if live is not None:
            a = np.where(live, a, accel[..., k - 1])
            m = np.where(live, m, motor[..., k - 1])
            t_ev = np.where(live, t_ev, np.inf)
        accel[..., k] = a
        motor[..., k] = m
        end = t + t_ev
        reached = end <= h
        if k == N_PHASES - 1 or not reached.any():
            w_end = w + a * (h - t)
            bounds[..., k + 1:] = h
            speed[..., k + 1:] = (w_end if live is None else np.where(live, w_end, w))[
                ..., None]
            accel[..., k + 1:] = a[..., None]
            motor[..., k + 1:] = m[..., None]
            break
        w = np.where(reached, w_ev, w + a * (h - t) if live is None else np.where(
            live, w + a * (h - t), w))
        t = np.where(reached, end, h)
        bounds[..., k + 1] = t
        speed[..., k + 1] = w
        live = reached
        near = bool(np.any(np.abs(w) >= kc.max_speed_min))


def wheel_segment(
    speed0: ArrayLike, motor_torque: ArrayLike, duration: float, params: WheelParams
) -> WheelSegment:
    """Exact wheel motion over a segment of constant motor torque, with its events.

    Between events ``J w' = T^m - T_s sign(w)`` is constant, so the speed is piecewise linear.
    Events: zero crossing (friction switches sign or the wheel sticks), breakaway from rest, and
    reaching the speed limit (then held, see the module docstring). At most ``N_PHASES`` = 3
    phases per segment and wheel; phases after the last event have zero length at ``duration``
    and repeat the last phase's acceleration and torques.

    Parameters
    ----------
    speed0 : array_like, shape (N, W)
        Wheel speeds at the segment start [rad/s]; ``|speed0| <= max_speed``. A wheel at rest must
        have exactly 0.0 (speeds returned by this function are exact at events).
    motor_torque : array_like, shape (N, W)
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
    kc = params._k
    wmax = kc.max_speed
    top = float(np.max(np.abs(w))) if w.size else 0.0
    if top > kc.max_speed_min:
        over = np.abs(w) > wmax * (1.0 + 1e-12)
        if np.any(over):
            j = np.argwhere(over)[0]
            lim = float(np.broadcast_to(wmax, w.shape)[tuple(j)])
            raise ParameterError("wheels.speed", float(w[tuple(j)]),
                                 f"must be within the speed limit +-{lim:.6g} rad/s (wheel "
                                 f"{params.names[int(j[-1])]})")
        w = np.clip(w, -wmax, wmax)  # removes only rounding within the 1e-12 tolerance
    shape = w.shape
    bounds = np.empty(shape + (N_PHASES + 1,))
    speed = np.empty(shape + (N_PHASES + 1,))
    accel = np.empty(shape + (N_PHASES,))
    motor = np.empty(shape + (N_PHASES,))
    bounds[..., 0] = 0.0
    speed[..., 0] = w
    near = top >= kc.max_speed_min  # (clipping keeps it)
    if kc.frictionless:  # a tiny |a| on a frictionless wheel overflows the event time: no event
        with np.errstate(over="ignore"):
            _phases(w, tm, h, kc, near, bounds, speed, accel, motor)
    else:
        _phases(w, tm, h, kc, near, bounds, speed, accel, motor)
    friction = motor - kc.inertia_col * accel
    return WheelSegment(bounds=bounds, speed=speed, accel=accel, motor_torque=motor,
                        friction_torque=friction)


def speed_at(segment: WheelSegment, t: ArrayLike) -> NDArray[np.float64]:
    """Wheel speed [rad/s] at time ``t`` [s] from the segment start.

    Parameters
    ----------
    segment : WheelSegment
    t : float or array_like, shape (N,) or (N, W)
        Times within ``[0, duration]``.

    Returns
    -------
    ndarray, shape (N, W)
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
    """Exact wheel rotation over the segment [rad], shape (N, W) (trapezoid of each phase)."""
    b = segment.bounds
    if b.shape[0] == 1 and b.ndim == 3:  # one run: in floats, as np.sum adds them (from 0.0)
        rows: list[float] = []
        for bw, sw in zip(b[0].tolist(), segment.speed[0].tolist(), strict=True):
            total = 0.0
            for k in range(N_PHASES):
                total += 0.5 * (sw[k] + sw[k + 1]) * (bw[k + 1] - bw[k])
            rows.append(total)
        return np.array((rows,))
    dt = np.diff(b, axis=-1)
    return np.sum(0.5 * (segment.speed[..., :-1] + segment.speed[..., 1:]) * dt, axis=-1)


def wheel_momentum(speed: ArrayLike, params: WheelParams) -> NDArray[np.float64]:
    """Wheel angular momentum in the body frame ``H J w`` [N m s], shape (..., 3)."""
    return matmul_rows(params.inertia * np.asarray(speed, dtype=float), params.distribution.T)


def body_torque_segments(
    segment: WheelSegment, params: WheelParams
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Merge all the wheels' events into piecewise-constant body reaction torques.

    Parameters
    ----------
    segment : WheelSegment
        From :func:`wheel_segment`, shapes (N, W, ...).
    params : WheelParams

    Returns
    -------
    bounds : ndarray, shape (N, W * (N_PHASES - 1) + 2)
        Sorted boundaries [s]: 0, every wheel's interior phase boundaries, the duration
        (zero-length sub-segments occur).
    torque : ndarray, shape (N, W * (N_PHASES - 1) + 1, 3)
        Reaction torque on the body [N m] in each sub-segment: ``-H J w'``.
    """
    b = segment.bounds
    if b.ndim == 3 and b.shape[0] == 1 and b.size:  # one run with an event: in floats
        rows = b[0].tolist()
        end = rows[0][-1]
        if not all(row[1] >= end for row in rows):
            return _body_torque_one(rows, segment.accel[0].tolist(), params)
    lead = b.shape[:-2]
    n_sub = b.shape[-2] * (N_PHASES - 1) + 1
    h = b[..., 0, -1]  # (N,) segment durations
    inertia = params._k.inertia
    if b.size and bool(np.all(b[..., 1] >= h[..., None])):
        # no event in any wheel (the common case): one constant torque, then zero-length pieces
        merged = np.empty(lead + (n_sub + 1,))
        merged[..., 0] = 0.0
        merged[..., 1:] = h[..., None]
        t0 = matmul_rows(-inertia * segment.accel[..., 0], params.distribution.T)
        return merged, np.repeat(t0[..., None, :], n_sub, axis=-2)
    interior = b[..., 1:-1].reshape(lead + (-1,))
    merged = np.concatenate([b[..., 0, :1], np.sort(interior, axis=-1), b[..., 0, -1:]], axis=-1)
    mid = 0.5 * (merged[..., :-1] + merged[..., 1:])[..., :, None]  # (N, S, 1)
    acc = np.broadcast_to(segment.accel[..., None, :, 0], mid.shape[:-1] + b.shape[-2:-1])
    for k in range(1, N_PHASES):  # phase of each wheel at each midpoint
        acc = np.where(mid >= b[..., None, :, k], segment.accel[..., None, :, k], acc)
    torque = matmul_rows(-inertia * acc, params.distribution.T)
    return merged, torque


def _body_torque_one(bounds: list[list[float]], accel: list[list[float]], params: WheelParams
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`body_torque_segments` of one run with some event (``bounds``, ``accel``: the
    segment's per-wheel rows as floats): the merged boundaries sorted, each wheel's phase at
    each sub-segment's midpoint, and the body torque rows in one :func:`matmul_rows` product,
    as the array path has them (shapes (1, S + 1) and (1, S, 3))."""
    interior = sorted([v for row in bounds for v in row[1:-1]])
    merged = [bounds[0][0], *interior, bounds[0][-1]]
    # each wheel's -J a per phase, with its interior boundaries
    phases = [([-j * a for a in aw], bw[1:-1]) for bw, aw, j in zip(
        bounds, accel, params._k1.inertia, strict=True)]
    rows: list[list[float]] = []
    seen: dict[float, list[float]] = {}  # the row of each midpoint (most pieces: [h, h])
    for lo, hi in zip(merged[:-1], merged[1:], strict=True):
        mid = 0.5 * (lo + hi)
        row = seen.get(mid)
        if row is not None:
            rows.append(row)
            continue
        row = seen[mid] = []
        for neg, inner in phases:
            k = 0
            for i, b in enumerate(inner, 1):  # the wheel's phase at the midpoint: the last
                if mid >= b:  # boundary at or before it
                    k = i
            row.append(neg[k])
        rows.append(row)
    return np.array((merged,)), matmul_rows(np.array((rows,)), params.distribution.T)


def tacho_step(phase: ArrayLike, angle: ArrayLike, params: WheelParams) -> TachoResult:
    """Count tachometer pulses over one control cycle, carrying the fractional pulse.

    Parameters
    ----------
    phase : array_like, shape (N, W)
        Fractional pulse phase in ``[0, 1)`` from the previous cycle (zeros at start, or drawn).
    angle : array_like, shape (N, W)
        Wheel rotation over the cycle [rad] (:func:`angle_increment`, summed over the cycle's
        segments).
    params : WheelParams
        A set with a tachometer (``tacho_pulses_per_rev``); else use :func:`measure_speed`.

    Returns
    -------
    TachoResult
        Signed pulses, carried phase, measured speed ``pulses * K^p / control_period_s``.
    """
    k = params._k
    if k.rad_per_pulse is None:
        raise ParameterError(f"{params.key_prefix}.tacho_pulses_per_rev", None,
                             "is not given (no tachometer: use measure_speed)", show_value=False)
    p = np.asarray(phase, dtype=float) + np.asarray(angle, dtype=float) / k.rad_per_pulse
    _check_finite("wheels.tacho_angle", p)
    pulses = np.floor(p)
    frac = p - pulses
    return TachoResult(
        pulses=pulses.astype(np.int64),
        phase=frac,
        measured_speed=pulses * k.rad_per_pulse / k.dt,
    )


def measure_speed(
    phase: ArrayLike, angle: ArrayLike, speed: ArrayLike, params: WheelParams
) -> TachoResult:
    """The speed-loop measurement: :func:`tacho_step` with a tachometer, else the exact speed.

    Parameters
    ----------
    phase, angle : array_like, shape (N, W)
        As :func:`tacho_step` (ignored without a tachometer; ``phase`` is returned unchanged).
    speed : array_like, shape (N, W)
        Exact wheel speed at the sample [rad/s] (the end speed of the cycle just propagated).
    params : WheelParams

    Returns
    -------
    TachoResult
        Without a tachometer: zero pulses, the phase unchanged and ``measured_speed = speed``.
    """
    if params.has_tachometer:
        return tacho_step(phase, angle, params)
    sp = np.array(speed, dtype=float)
    _check_finite("wheels.speed", sp)
    return TachoResult(pulses=np.zeros(sp.shape, dtype=np.int64),
                       phase=np.asarray(phase, dtype=float), measured_speed=sp)


# --------------------------------------------------------------------------------------------
# One run in Python floats: the same IEEE operations in the same order as the array kernels
# above (bit for bit, tested against them), without the per-call cost of NumPy on (1, W)
# arrays. The closed loop of a single run uses them every cycle and falls back to the array
# kernels in the rare cases they leave out (returning None).


def _tacho_one(phase: list[float], angle: list[float], k1: _KernelOne
               ) -> tuple[list[int], list[float], list[float]] | None:
    """:func:`tacho_step` of one run: (pulses, carried phase, measured speed [rad/s]); None
    when a pulse count is not finite (the array kernel names the error)."""
    rpp = k1.rad_per_pulse
    assert rpp is not None
    dt = k1.dt
    floor, copysign, isfinite = math.floor, math.copysign, math.isfinite
    pulses: list[int] = []
    frac: list[float] = []
    speed: list[float] = []
    for ph, an, r in zip(phase, angle, rpp, strict=True):
        p = ph + an / r
        if not isfinite(p):
            return None
        i = floor(p)  # (exact: a float this large is a whole number)
        f = float(i)
        if i == 0:  # np.floor keeps the sign of zero (-0.0 -> -0.0)
            f = copysign(0.0, p)
        pulses.append(i)
        frac.append(p - f)
        speed.append(f * r / dt)
    return pulses, frac, speed


def _control_one(momentum_cmd: list[float], th: list[float], measured: list[float],
                 k1: _KernelOne) -> tuple[list[float], list[float]]:
    """:func:`wheel_control_step` of one run without a torque limit, from the wheel torque
    command ``th`` = ``T^h`` (the negated distributed command): (new momentum command [N m s],
    motor torque [N m])."""
    dt = k1.dt
    loop = k1.loop
    if loop is None:  # ideal torque wheels
        return [h + t * dt for h, t in zip(momentum_cmd, th, strict=True)], th
    h_new: list[float] = []
    motor: list[float] = []
    for h, t, wp, (g, j, kc, lim, kt) in zip(momentum_cmd, th, measured, loop, strict=True):
        hn = h + t * dt
        h_new.append(hn)
        q = kc * (g * (hn - j * wp))
        r = float(round(q))  # round half to even, as np.rint
        if r == 0.0:
            r = math.copysign(0.0, q)  # np.rint(-0.4) is -0.0
        if not -lim < r < lim:  # np.clip: min(max(r, -lim), lim)
            r = lim if r > 0.0 else -lim
        motor.append(r * kt)
    return h_new, motor


def _segment_one(speed: list[float], motor: list[float], h: float, k1: _KernelOne
                 ) -> tuple[list[float], list[float], list[float]] | None:
    """:func:`wheel_segment` and :func:`angle_increment` of one run over ``h`` [s] when no wheel
    has an event in it and every speed is below the smallest speed limit: (end speeds [rad/s],
    accelerations [rad/s^2], rotation [rad]). None otherwise (an event, a wheel near its limit,
    a value that is not finite): then the array kernels apply.

    :func:`_phase_one` with the friction direction ``d`` of each case written out (``ts * 1.0``
    is ``ts``, ``tm - ts * -1.0`` is ``tm + ts``, ``wmax * -1.0 - w`` is ``-wmax - w``)."""
    isfinite = math.isfinite
    lim = k1.max_speed_min
    end: list[float] = []
    acc: list[float] = []
    ang: list[float] = []
    for w, tm, (ts, hold, j, wmax) in zip(speed, motor, k1.friction, strict=True):
        if not (-lim < w < lim and isfinite(tm)):  # near the limit, not finite: the arrays
            return None
        if w > 0.0 or (w == 0.0 and tm > hold):  # turning (or breaking away) forward
            a = (tm - ts) / j
            if a < 0.0:  # decelerating: zero reached at -w / a
                if -w / a <= h:
                    return None
            elif a > 0.0 and (wmax - w) / a <= h:  # the limit reached
                return None
        elif w < 0.0 or -tm > hold:  # backward
            a = (tm + ts) / j
            if a > 0.0:
                if -w / a <= h:
                    return None
            elif a < 0.0 and (-wmax - w) / a <= h:
                return None
        else:  # at rest and held
            a = 0.0
        w_end = w + a * h
        end.append(w_end)
        acc.append(a)
        # angle_increment: the trapezoids of the phases [0, h], [h, h], [h, h] summed by np.sum
        # from 0.0; the last two are zeros, which change nothing after 0.0 + (the first)
        ang.append(0.0 + 0.5 * (w + w_end) * h)
    return end, acc, ang


def _phase_one(w: float, tm: float, ts: float, hold: float, j: float, wmax: float
               ) -> tuple[float, float, float, float]:
    """:func:`_phase` of one wheel: (acceleration, effective motor torque, time to the next
    event (inf: none), speed there). The held test is made whatever ``near`` (it holds only
    where ``|w| >= wmax``, which ``near`` covers)."""
    d = 1.0 if w > 0.0 else (-1.0 if w < 0.0 else 0.0)
    if d == 0.0:  # at rest: breakaway where the motor overcomes the hold torque
        if (tm if tm >= 0.0 else -tm) > hold:
            d = 1.0 if tm > 0.0 else -1.0
    a = (tm - ts * d) / j
    if d == 0.0:
        a = 0.0
    ad = a * d
    motor = tm
    if ad > 0.0 and (w if w >= 0.0 else -w) >= wmax:  # held at the limit while pushing outward
        a = ad = 0.0
        motor = ts * d
    target = wmax * d
    if ad < 0.0:
        return a, motor, -w / a, 0.0
    if ad > 0.0:
        return a, motor, (target - w) / a, target
    return a, motor, math.inf, target


def _segment_events_one(speed: list[float], motor: list[float], h: float, k1: _KernelOne
                        ) -> WheelSegment | None:
    """:func:`wheel_segment` of one run (arrays of shape (1, W, ...)) computed in Python floats,
    events included, when every speed is finite and below the smallest speed limit and every
    motor torque finite; None otherwise (then the array kernel applies). Each wheel's phases
    depend on that wheel alone (see :func:`_phases`), so they are computed wheel by wheel with
    the same IEEE operations."""
    isfinite = math.isfinite
    lim = k1.max_speed_min
    last = N_PHASES - 1
    bounds: list[list[float]] = []
    speeds: list[list[float]] = []
    accel: list[list[float]] = []
    torque: list[list[float]] = []
    friction: list[list[float]] = []
    for w, tm, ts, hold, j, wmax in zip(speed, motor, k1.sliding, k1.hold, k1.inertia,
                                        k1.max_speed, strict=True):
        if not ((w if w >= 0.0 else -w) < lim and isfinite(tm)):
            return None
        t = 0.0
        b = [0.0]
        s = [w]
        ac: list[float] = []
        mo: list[float] = []
        for k in range(N_PHASES):
            a, m, t_ev, w_ev = _phase_one(w, tm, ts, hold, j, wmax)
            end = t + t_ev
            if k == last or not end <= h:  # the last phase: to the segment's end
                w_end = w + a * (h - t)
                n = N_PHASES - k
                b += [h] * n
                s += [w_end] * n
                ac += [a] * n
                mo += [m] * n
                break
            ac.append(a)
            mo.append(m)
            w, t = w_ev, end
            b.append(t)
            s.append(w)
        bounds.append(b)
        speeds.append(s)
        accel.append(ac)
        torque.append(mo)
        friction.append([m - j * a for m, a in zip(mo, ac, strict=True)])
    return WheelSegment(bounds=np.array((bounds,)), speed=np.array((speeds,)),
                        accel=np.array((accel,)), motor_torque=np.array((torque,)),
                        friction_torque=np.array((friction,)))
