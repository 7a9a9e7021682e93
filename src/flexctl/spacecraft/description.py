"""Flexible-spacecraft description: TOML schema -> frozen, validated dataclasses.

A description holds a main body, any number of appendages (instances of appendage *types*, each
with mass, inertia, CG offset and cantilever modes), the direction-cosine law of each appendage
as a function of its rotation angle, an optional tabulated total inertia, and the actuator,
sensor, pitch-filter and simulation sections the simulator reads. See ``docs/spacecraft.md`` for
the schema and ``presets/ets6.toml`` for a complete example.

Every validation error is a :class:`flexctl.errors.ParameterError` whose field is the TOML key
path, e.g. ``paddle.modes.translational_coupling: expected 3 x 7, got 3 x 6``.
"""

from __future__ import annotations

import functools
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexctl import _validate as v
from flexctl._io import read_toml
from flexctl.errors import ParameterError

__all__ = [
    "Body",
    "RotationLaw",
    "SensorPoint",
    "CantileverModes",
    "Appendage",
    "InertiaTable",
    "PaddleFrameParams",
    "ThrusterPWM",
    "Thrusters",
    "Wheels",
    "Accelerometer",
    "Sensors",
    "PitchFilter",
    "Simulation",
    "SpacecraftDescription",
    "load_description",
    "parse_description",
    "ets6_description",
    "elementary_rotation",
]

Array = NDArray[np.float64]

_ORTHO_TOL = 1e-9


def _frozen(a: Array) -> Array:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def elementary_rotation(axis: int, angle_rad: float) -> Array:
    """Elementary frame rotation about body axis ``axis`` (1, 2 or 3) by ``angle_rad`` [rad].

    ``{a} = R {b}`` for a frame {a} turned by +angle about axis k of {b}; e.g.
    ``R_2(a) = [[cos a, 0, -sin a], [0, 1, 0], [sin a, 0, cos a]]``.
    """
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    if axis == 1:
        return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])
    if axis == 2:
        return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])
    if axis == 3:
        return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    raise ParameterError("axis", axis, "must be 1, 2 or 3")


def _rotation_matrix(fld: str, value: Any) -> Array:
    r = v.matrix_shape(fld, value, (3, 3))
    if np.max(np.abs(r @ r.T - np.eye(3))) > 1e-9:
        raise ParameterError(fld, r.tolist(), "must be orthonormal (R R^T = U to 1e-9)")
    if np.linalg.det(r) < 0.0:
        raise ParameterError(fld, r.tolist(), "must be right-handed (det = +1)")
    return r


def _vector(fld: str, value: Any, n: int = 3) -> Array:
    return v.matrix_shape(fld, value, (n,))


def _inertia(fld: str, value: Any) -> Array:
    arr = v.matrix_shape(fld, value, (3, 3))
    return v.symmetric_positive_definite(fld, arr)


# --------------------------------------------------------------------------------------------
# TOML table reader that knows its key path and rejects unknown keys
# --------------------------------------------------------------------------------------------
class _Table:
    def __init__(self, path: str, data: Any) -> None:
        if not isinstance(data, Mapping):
            raise ParameterError(path or "<root>", data, "must be a table")
        self.path = path
        self.data = dict(data)
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def has(self, name: str) -> bool:
        return name in self.data

    def get(self, name: str, default: Any = ...) -> Any:
        self.used.add(name)
        if name in self.data:
            return self.data[name]
        if default is ...:
            raise ParameterError(self.key(name), None, "is required", show_value=False)
        return default

    def table(self, name: str) -> _Table:
        return _Table(self.key(name), self.get(name))

    def finish(self, allowed_extra: set[str] | None = None) -> None:
        extra = set(self.data) - self.used - (allowed_extra or set())
        if extra:
            bad = sorted(extra)[0]
            raise ParameterError(self.key(bad), self.data[bad], "unknown key")


def _str(fld: str, value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ParameterError(fld, value, "must be a non-empty string")
    return value


def _int(fld: str, value: Any, low: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ParameterError(fld, value, "must be an integer")
    if low is not None and value < low:
        raise ParameterError(fld, value, f"must be >= {low}")
    return int(value)


def _bool(fld: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ParameterError(fld, value, "must be true or false")
    return value


def _set(obj: Any, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


def _path_field(default: str) -> Any:
    """A dataclass field holding the TOML key path used in error messages (not compared)."""
    return field(default=default, repr=False, compare=False)


# --------------------------------------------------------------------------------------------
# Dataclasses (each validates itself in __post_init__; ``path`` is the key prefix of messages)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Body:
    """Main body.

    Parameters
    ----------
    mass : float
        Mass m0 [kg].
    inertia : ndarray, shape (3, 3)
        Inertia I0 about the satellite origin, body frame [kg m^2]; symmetric positive definite.
    """

    mass: float
    inertia: Array
    path: str = _path_field("body")

    def __post_init__(self) -> None:
        _set(self, "mass", v.positive(f"{self.path}.mass", self.mass))
        _set(self, "inertia", _frozen(_inertia(f"{self.path}.inertia", self.inertia)))


@dataclass(frozen=True)
class RotationLaw:
    """Direction-cosine law: ``C(gamma) = post @ R_axis(sign*gamma + offset) @ pre``.

    ``{a} = C {b}`` maps body-frame components to appendage-frame components. ``R_axis`` is
    :func:`elementary_rotation`. No user text is ever evaluated: the law is data.

    Parameters
    ----------
    axis : int
        Drive (rotation) axis 1, 2 or 3 of the intermediate frame.
    sign : int
        +1 or -1: sense in which the appendage angle gamma turns the frame.
    offset_rad : float
        Fixed angle added to ``sign * gamma`` [rad].
    post, pre : ndarray, shape (3, 3)
        Fixed rotations (orthonormal, right-handed) applied after / before the drive rotation.
    """

    axis: int = 2
    sign: int = 1
    offset_rad: float = 0.0
    post: Array = field(default_factory=lambda: np.eye(3))
    pre: Array = field(default_factory=lambda: np.eye(3))
    path: str = _path_field("rotation")

    def __post_init__(self) -> None:
        p = self.path
        if isinstance(self.axis, bool) or self.axis not in (1, 2, 3):
            raise ParameterError(f"{p}.axis", self.axis, "must be 1, 2 or 3")
        if isinstance(self.sign, bool) or self.sign not in (1, -1):
            raise ParameterError(f"{p}.sign", self.sign, "must be +1 or -1")
        _set(self, "offset_rad", v.finite(f"{p}.offset_deg", self.offset_rad))
        _set(self, "post", _frozen(_rotation_matrix(f"{p}.post", self.post)))
        _set(self, "pre", _frozen(_rotation_matrix(f"{p}.pre", self.pre)))

    def dcm(self, gamma_rad: float) -> Array:
        """Direction-cosine matrix C(gamma), ``{a} = C {b}`` (gamma in rad)."""
        r = elementary_rotation(self.axis, self.sign * gamma_rad + self.offset_rad)
        return np.asarray(self.post @ r @ self.pre)


def _three_rows(fld: str, value: Any) -> Array:
    arr = v.finite_array(fld, value)
    if arr.ndim != 2 or arr.shape[0] != 3:
        got = " x ".join(str(n) for n in arr.shape) if arr.ndim else "a scalar"
        raise ParameterError(fld, arr.shape, f"expected 3 x n, got {got}", show_value=False)
    return arr


@dataclass(frozen=True)
class SensorPoint:
    """A point of an appendage with the cantilever mode shapes there.

    Parameters
    ----------
    name : str
    position : ndarray, shape (3,)
        Position relative to the undeformed appendage CG, appendage frame [m].
    mode_shape : ndarray, shape (3, n_modes)
        Displacement per unit modal coordinate, appendage frame [m kg^-0.5].
    """

    name: str
    position: Array
    mode_shape: Array
    path: str = _path_field("sensor_point")

    def __post_init__(self) -> None:
        p = self.path
        _set(self, "name", _str(f"{p}.name", self.name))
        _set(self, "position", _frozen(_vector(f"{p}.position", self.position)))
        _set(self, "mode_shape", _frozen(_three_rows(f"{p}.mode_shape", self.mode_shape)))


@dataclass(frozen=True)
class CantileverModes:
    """Cantilever (interface-fixed) modes of an appendage type.

    Parameters
    ----------
    names : tuple of str
        Mode names, e.g. ``"out-of-plane 1"`` (family + index); distinct.
    frequency_hz : ndarray, shape (n,)
        Cantilever frequencies [Hz], > 0.
    damping : ndarray, shape (n,)
        Damping ratios, in [0, 1).
    translational_coupling : ndarray, shape (3, n)
        delta0 = int phi dm, appendage frame [kg^0.5].
    rotational_coupling : ndarray, shape (3, n)
        delta1 = int rho~ phi dm about the interface point, appendage frame [kg^0.5 m].
    sensor_points : tuple of SensorPoint
        Optional mode shapes at named points (each 3 x n).
    """

    names: tuple[str, ...]
    frequency_hz: Array
    damping: Array
    translational_coupling: Array
    rotational_coupling: Array
    sensor_points: tuple[SensorPoint, ...] = ()
    path: str = _path_field("modes")

    def __post_init__(self) -> None:
        p = self.path
        raw = self.names
        if isinstance(raw, str) or not isinstance(raw, list | tuple) or not raw:
            raise ParameterError(f"{p}.names", raw, "must be a non-empty list of strings")
        names = tuple(_str(f"{p}.names[{i}]", s) for i, s in enumerate(raw))
        if len(set(names)) != len(names):
            raise ParameterError(f"{p}.names", list(names), "must be distinct")
        _set(self, "names", names)
        n = len(names)
        f = v.matrix_shape(f"{p}.frequency_hz", self.frequency_hz, (n,))
        if np.any(f <= 0):
            raise ParameterError(f"{p}.frequency_hz", f.tolist(), "must be > 0")
        z = v.matrix_shape(f"{p}.damping", self.damping, (n,))
        if np.any(z < 0) or np.any(z >= 1):
            raise ParameterError(f"{p}.damping", z.tolist(), "must be in [0, 1)")
        _set(self, "frequency_hz", _frozen(f))
        _set(self, "damping", _frozen(z))
        for name in ("translational_coupling", "rotational_coupling"):
            arr = v.matrix_shape(f"{p}.{name}", getattr(self, name), (3, n))
            _set(self, name, _frozen(arr))
        pts = tuple(self.sensor_points)
        seen: set[str] = set()
        for i, sp in enumerate(pts):
            if not isinstance(sp, SensorPoint):
                raise ParameterError(f"{p}.sensor_points[{i}]", sp, "must be a SensorPoint")
            if sp.name in seen:
                raise ParameterError(f"{sp.path}.name", sp.name,
                                     "must be distinct among sensor points")
            seen.add(sp.name)
            v.matrix_shape(f"{sp.path}.mode_shape", sp.mode_shape, (3, n))
        _set(self, "sensor_points", pts)

    @property
    def count(self) -> int:
        """Number of modes."""
        return len(self.names)

    @property
    def omega(self) -> Array:
        """Cantilever angular frequencies [rad/s]."""
        return 2.0 * math.pi * self.frequency_hz

    def point(self, name: str) -> SensorPoint:
        """The sensor point called ``name``."""
        for pt in self.sensor_points:
            if pt.name == name:
                return pt
        raise ParameterError("point", name, "must name a sensor point of the appendage type")


@dataclass(frozen=True)
class Appendage:
    """One mounted appendage (instance of an appendage type).

    Parameters
    ----------
    name : str
        Instance name, e.g. ``"south"``.
    type_name : str
        Appendage type, e.g. ``"paddle"``.
    mass : float
        [kg].
    inertia : ndarray, shape (3, 3)
        About the appendage CG, appendage frame [kg m^2].
    cg_offset : ndarray, shape (3,)
        r: interface point -> undeformed CG, appendage frame [m].
    interface_point : ndarray, shape (3,)
        R: satellite origin -> interface point, body frame [m].
    rotation : RotationLaw
        Direction-cosine law C(gamma).
    modes : CantileverModes
    """

    name: str
    type_name: str
    mass: float
    inertia: Array
    cg_offset: Array
    interface_point: Array
    rotation: RotationLaw
    modes: CantileverModes
    path: str = _path_field("mount")

    def __post_init__(self) -> None:
        p, tp = self.path, self.type_name
        _set(self, "name", _str(f"{p}.name", self.name))
        _str(f"{p}.type", tp)
        _set(self, "mass", v.positive(f"{tp}.mass", self.mass))
        _set(self, "inertia", _frozen(_inertia(f"{tp}.inertia", self.inertia)))
        _set(self, "cg_offset", _frozen(_vector(f"{tp}.cg_offset", self.cg_offset)))
        _set(self, "interface_point",
             _frozen(_vector(f"{p}.interface_point", self.interface_point)))
        if not isinstance(self.rotation, RotationLaw):
            raise ParameterError(f"{p}.rotation", self.rotation, "must be a RotationLaw")
        if not isinstance(self.modes, CantileverModes):
            raise ParameterError(f"{tp}.modes", self.modes, "must be CantileverModes")

    def dcm(self, gamma_rad: float) -> Array:
        """C(gamma), ``{a} = C {b}``."""
        return self.rotation.dcm(gamma_rad)


@dataclass(frozen=True)
class InertiaTable:
    """Tabulated total inertia at given appendage angles.

    Parameters
    ----------
    angles_rad : ndarray, shape (k,)
        Distinct angles (mod 2 pi) [rad]; stored reduced to [0, 2 pi) and sorted.
    inertia : ndarray, shape (k, 3, 3)
        Total inertia of the undeformed system at those angles [kg m^2], each SPD.
    """

    angles_rad: Array
    inertia: Array
    path: str = _path_field("system.inertia_table")

    def __post_init__(self) -> None:
        p = self.path
        ang = v.finite_array(f"{p}.angles_deg", self.angles_rad, ndim=1)
        k = ang.size
        if k == 0:
            raise ParameterError(f"{p}.angles_deg", [], "must not be empty")
        mats = v.matrix_shape(f"{p}.inertia", self.inertia, (k, 3, 3))
        for j in range(k):
            _inertia(f"{p}.inertia[{j}]", mats[j])
        rad = np.mod(ang, 2 * math.pi)
        if np.unique(np.round(rad, 12)).size != k:
            raise ParameterError(f"{p}.angles_deg", np.degrees(ang).tolist(),
                                 "must be distinct mod 360")
        order = np.argsort(rad)
        _set(self, "angles_rad", _frozen(rad[order]))
        _set(self, "inertia", _frozen(mats[order]))


@dataclass(frozen=True)
class PaddleFrameParams:
    """Simplified symmetric model of the source's section 4.4 (eqs. 70-89).

    Parameters
    ----------
    appendage_type : str
        Appendage type whose mass and modes the model uses.
    body_inertia, paddle_inertia : ndarray, shape (3,)
        Diagonals of I^b and I^p [kg m^2], > 0.
    interface_distance : float
        R [m], body origin -> interface point, along axis 2.
    cg_distance : float
        r [m], interface point -> paddle CG, along axis 2.
    printed_inertia : ndarray, shape (3,) or None
        I-bar diagonal as printed (reference only).
    printed_coupling_south : ndarray, shape (3, n) or None
        delta-bar^1 as printed (reference only).
    """

    appendage_type: str
    body_inertia: Array
    paddle_inertia: Array
    interface_distance: float
    cg_distance: float
    printed_inertia: Array | None = None
    printed_coupling_south: Array | None = None
    path: str = _path_field("paddle_frame_model")

    def __post_init__(self) -> None:
        p = self.path
        _str(f"{p}.appendage_type", self.appendage_type)
        for key in ("body_inertia", "paddle_inertia"):
            arr = _vector(f"{p}.{key}", getattr(self, key))
            if np.any(arr <= 0):
                raise ParameterError(f"{p}.{key}", arr.tolist(), "must be > 0")
            _set(self, key, _frozen(arr))
        _set(self, "interface_distance",
             v.positive(f"{p}.interface_distance", self.interface_distance))
        _set(self, "cg_distance", v.positive(f"{p}.cg_distance", self.cg_distance))
        if self.printed_inertia is not None:
            _set(self, "printed_inertia",
                 _frozen(_vector(f"{p}.printed_inertia", self.printed_inertia)))
        if self.printed_coupling_south is not None:
            _set(self, "printed_coupling_south", _frozen(
                _three_rows(f"{p}.printed_coupling_south", self.printed_coupling_south)))


@dataclass(frozen=True)
class ThrusterPWM:
    """Pulse-width-modulation rules of the thrusters (see ets6.md section 4.1).

    Parameters
    ----------
    count_ms : int
        Length of one count [ms].
    even_counts_only : bool
        Odd counts are replaced by the even count below them.
    min_counts, max_counts : int
        Smallest fired width (below it the command accumulates) and largest (excess is cut).
    torque_at_max_counts : ndarray, shape (3,)
        Roll, pitch, yaw torque corresponding to ``max_counts`` [N m].
    """

    count_ms: int
    even_counts_only: bool
    min_counts: int
    max_counts: int
    torque_at_max_counts: Array
    path: str = _path_field("thrusters.pwm")

    def __post_init__(self) -> None:
        p = self.path
        _set(self, "count_ms", _int(f"{p}.count_ms", self.count_ms, 1))
        _set(self, "even_counts_only", _bool(f"{p}.even_counts_only", self.even_counts_only))
        _set(self, "min_counts", _int(f"{p}.min_counts", self.min_counts, 0))
        _set(self, "max_counts", _int(f"{p}.max_counts", self.max_counts, 1))
        tq = _vector(f"{p}.torque_at_max_counts", self.torque_at_max_counts)
        if np.any(tq <= 0):
            raise ParameterError(f"{p}.torque_at_max_counts", tq.tolist(), "must be > 0")
        _set(self, "torque_at_max_counts", _frozen(tq))
        if self.min_counts > self.max_counts:
            raise ParameterError(f"{p}.min_counts", self.min_counts, "must be <= max_counts")


_AXES = ["+roll", "-roll", "+pitch", "-pitch", "+yaw", "-yaw"]


@dataclass(frozen=True)
class Thrusters:
    """Reaction-control thrusters.

    Parameters
    ----------
    nominal_force : float
        f^k [N].
    force_dispersion : float
        Relative 1-sigma dispersion.
    positions : ndarray, shape (n, 3)
        Mounting points d^k, body frame [m].
    directions : ndarray, shape (n, 3)
        Printed unit vectors, pointing along the EXHAUST. Force on the body: ``-f * direction``.
    alpha_deg, beta_deg : ndarray, shape (n,)
        Tilt from +b3 and azimuth from +b1 of ``directions`` [deg] (checked to 2e-3).
    axis_of : tuple of str
        Control axis of each thruster, e.g. ``"+roll"``.
    rise_delay_s, fall_delay_s : float
        Thrust rise / fall delays [s] (not quantified in the source; default 0).
    pwm : ThrusterPWM
    """

    nominal_force: float
    force_dispersion: float
    positions: Array
    directions: Array
    alpha_deg: Array
    beta_deg: Array
    axis_of: tuple[str, ...]
    rise_delay_s: float
    fall_delay_s: float
    pwm: ThrusterPWM
    path: str = _path_field("thrusters")

    def __post_init__(self) -> None:
        p = self.path
        _set(self, "nominal_force", v.positive(f"{p}.nominal_force", self.nominal_force))
        _set(self, "force_dispersion",
             v.nonnegative(f"{p}.force_dispersion", self.force_dispersion))
        pos = v.finite_array(f"{p}.positions", self.positions, ndim=2)
        n = pos.shape[0]
        pos = v.matrix_shape(f"{p}.positions", pos, (n, 3))
        dirs = v.matrix_shape(f"{p}.directions", self.directions, (n, 3))
        norms = np.linalg.norm(dirs, axis=1)
        if np.any(np.abs(norms - 1.0) > 1e-3):
            raise ParameterError(f"{p}.directions", norms.tolist(), "rows must be unit vectors")
        alpha = v.matrix_shape(f"{p}.alpha_deg", self.alpha_deg, (n,))
        beta = v.matrix_shape(f"{p}.beta_deg", self.beta_deg, (n,))
        a, b = np.radians(alpha), np.radians(beta)
        from_angles = np.column_stack([np.sin(a) * np.cos(b), np.sin(a) * np.sin(b), np.cos(a)])
        if np.max(np.abs(from_angles - dirs)) > 2e-3:
            raise ParameterError(
                f"{p}.directions", dirs.tolist(),
                "must equal [sin a cos b, sin a sin b, cos a] of alpha_deg/beta_deg to 2e-3",
            )
        raw = self.axis_of
        if isinstance(raw, str) or not isinstance(raw, list | tuple) or len(raw) != n:
            raise ParameterError(f"{p}.axis_of", raw, f"must be a list of {n} strings")
        axis_of = tuple(v.one_of(f"{p}.axis_of[{i}]", s, _AXES) for i, s in enumerate(raw))
        for key, arr in (("positions", pos), ("directions", dirs), ("alpha_deg", alpha),
                         ("beta_deg", beta)):
            _set(self, key, _frozen(arr))
        _set(self, "axis_of", axis_of)
        _set(self, "rise_delay_s", v.nonnegative(f"{p}.rise_delay_s", self.rise_delay_s))
        _set(self, "fall_delay_s", v.nonnegative(f"{p}.fall_delay_s", self.fall_delay_s))
        if not isinstance(self.pwm, ThrusterPWM):
            raise ParameterError(f"{p}.pwm", self.pwm, "must be a ThrusterPWM")

    @property
    def count(self) -> int:
        """Number of thrusters."""
        return int(self.positions.shape[0])

    @property
    def force_directions(self) -> Array:
        """Unit direction of the force ON the body, shape (n, 3) (= ``-directions``)."""
        return -self.directions

    def generalized_force_matrix(self) -> Array:
        """Map from thrust magnitudes f (n,) [N] to [F; T] (6,) body force [N] and torque [N m].

        Column k is ``[u_k; d_k x u_k]`` with ``u_k = force_directions[k]``.
        """
        u = self.force_directions
        return np.vstack([u.T, np.cross(self.positions, u).T])


@dataclass(frozen=True)
class Wheels:
    """Reaction wheels (see ets6.md section 4.2).

    Parameters
    ----------
    count : int
    elevation_deg, azimuth_deg : float
        Pyramid angles [deg] (informative; ``distribution`` is authoritative).
    distribution : ndarray, shape (3, count)
        Spin axes (unit columns, rank 3), body frame.
    inertia : float
        Wheel inertia J [kg m^2].
    speed_loop_gain : float
        K^w [1/s].
    quantizer_counts_per_nm : float
        K^c [counts / (N m)].
    counts_limit : int
        Quantiser saturation [counts].
    torque_per_count : float
        K^t [N m / count].
    static_friction, sliding_friction : float
        [N m].
    tacho_pulses_per_rev : int
    max_speed_rpm : float
    """

    count: int
    elevation_deg: float
    azimuth_deg: float
    distribution: Array
    inertia: float
    speed_loop_gain: float
    quantizer_counts_per_nm: float
    counts_limit: int
    torque_per_count: float
    static_friction: float
    sliding_friction: float
    tacho_pulses_per_rev: int
    max_speed_rpm: float
    path: str = _path_field("wheels")

    def __post_init__(self) -> None:
        p = self.path
        count = _int(f"{p}.count", self.count, 1)
        _set(self, "count", count)
        h = v.matrix_shape(f"{p}.distribution", self.distribution, (3, count))
        if np.any(np.abs(np.linalg.norm(h, axis=0) - 1.0) > 1e-6):
            raise ParameterError(f"{p}.distribution", h.tolist(), "columns must be unit vectors")
        if np.linalg.matrix_rank(h) < 3:
            raise ParameterError(f"{p}.distribution", h.tolist(), "must have rank 3")
        _set(self, "distribution", _frozen(h))
        for key in ("elevation_deg", "azimuth_deg"):
            _set(self, key, v.finite(f"{p}.{key}", getattr(self, key)))
        for key in ("inertia", "speed_loop_gain", "quantizer_counts_per_nm", "torque_per_count",
                    "max_speed_rpm"):
            _set(self, key, v.positive(f"{p}.{key}", getattr(self, key)))
        for key in ("static_friction", "sliding_friction"):
            _set(self, key, v.nonnegative(f"{p}.{key}", getattr(self, key)))
        _set(self, "counts_limit", _int(f"{p}.counts_limit", self.counts_limit, 1))
        _set(self, "tacho_pulses_per_rev",
             _int(f"{p}.tacho_pulses_per_rev", self.tacho_pulses_per_rev, 1))

    @property
    def pseudo_inverse(self) -> Array:
        """H^w+ = H^T (H H^T)^-1, shape (count, 3) (eq. 96)."""
        h = self.distribution
        return np.asarray(h.T @ np.linalg.inv(h @ h.T))


@dataclass(frozen=True)
class Accelerometer:
    """One PACC accelerometer, resolved from a mount and a sensor point.

    Parameters
    ----------
    name : str
    mount : str
        Appendage instance name.
    point : str
        Sensor point name of that appendage's type.
    position : ndarray, shape (3,)
        p^n relative to the undeformed appendage CG, appendage frame [m].
    sensitive_axis : ndarray, shape (3,)
        s^n, unit vector, appendage frame.
    mode_shape : ndarray, shape (3, n_modes)
        phi at the point, appendage frame [m kg^-0.5].
    """

    name: str
    mount: str
    point: str
    position: Array
    sensitive_axis: Array
    mode_shape: Array
    path: str = _path_field("accelerometer")

    def __post_init__(self) -> None:
        p = self.path
        for key in ("name", "mount", "point"):
            _set(self, key, _str(f"{p}.{key}", getattr(self, key)))
        _set(self, "position", _frozen(_vector(f"{p}.position", self.position)))
        s = _vector(f"{p}.sensitive_axis", self.sensitive_axis)
        if abs(float(np.linalg.norm(s)) - 1.0) > 1e-9:
            raise ParameterError(f"{p}.sensitive_axis", s.tolist(), "must be a unit vector")
        _set(self, "sensitive_axis", _frozen(s))
        _set(self, "mode_shape", _frozen(_three_rows(f"{p}.mode_shape", self.mode_shape)))


@dataclass(frozen=True)
class Sensors:
    """Attitude sensors (ets6.md section 5).

    Parameters
    ----------
    earth_sensor_lsb_deg : float
        Earth-sensor A/D resolution [deg].
    riga_lsb_deg_s : float
        RIGA resolution [deg/s].
    earth_sensor_noise_3sigma_deg, riga_noise_3sigma_deg_s : float
        3-sigma noise [deg], [deg/s].
    orbit_rate_rad_s : float
        Orbit rate added to the RIGA output as a bias [rad/s].
    """

    earth_sensor_lsb_deg: float
    riga_lsb_deg_s: float
    earth_sensor_noise_3sigma_deg: float
    riga_noise_3sigma_deg_s: float
    orbit_rate_rad_s: float
    path: str = _path_field("sensors")

    def __post_init__(self) -> None:
        p = self.path
        for key in ("earth_sensor_lsb_deg", "riga_lsb_deg_s"):
            _set(self, key, v.positive(f"{p}.{key}", getattr(self, key)))
        for key in ("earth_sensor_noise_3sigma_deg", "riga_noise_3sigma_deg_s"):
            _set(self, key, v.nonnegative(f"{p}.{key}", getattr(self, key)))
        _set(self, "orbit_rate_rad_s", v.finite(f"{p}.orbit_rate_rad_s", self.orbit_rate_rad_s))


@dataclass(frozen=True)
class PitchFilter:
    """Steady-state pitch Kalman filter gains (108)-(111): K1 [1/s], K2 [1/s^2], dt [s]."""

    K1: float
    K2: float
    dt: float
    path: str = _path_field("pitch_filter")

    def __post_init__(self) -> None:
        for key in ("K1", "K2", "dt"):
            _set(self, key, v.positive(f"{self.path}.{key}", getattr(self, key)))


@dataclass(frozen=True)
class Simulation:
    """Simulation settings (ets6.md section 7); times in [s], steps in [deg]."""

    integrator: str
    dynamics_step_s: float
    control_period_s: float
    duration_s: float
    step_interval_s: float
    step_sequence_deg: Array
    path: str = _path_field("simulation")

    def __post_init__(self) -> None:
        p = self.path
        _set(self, "integrator", _str(f"{p}.integrator", self.integrator))
        for key in ("dynamics_step_s", "control_period_s", "duration_s", "step_interval_s"):
            _set(self, key, v.positive(f"{p}.{key}", getattr(self, key)))
        _set(self, "step_sequence_deg", _frozen(
            v.finite_array(f"{p}.step_sequence_deg", self.step_sequence_deg, ndim=1)))


@dataclass(frozen=True)
class SpacecraftDescription:
    """A complete, validated flexible-spacecraft description.

    Parameters
    ----------
    name : str
    body : Body
    appendages : tuple of Appendage
        Distinct names; all turn with the one appendage angle gamma.
    nominal_angle_rad : float
        Nominal appendage angle gamma [rad] (ETS-VI: 180 deg).
    inertia_table : InertiaTable or None
    paddle_frame : PaddleFrameParams or None
        Its ``appendage_type`` must be the type of a mounted appendage.
    thrusters, wheels, sensors, pitch_filter, simulation : optional sections
    accelerometers : tuple of Accelerometer
        Each on a mounted appendage, mode shape 3 x (that appendage's modes).
    provenance : tuple of str
    source : str

    Raises
    ------
    ParameterError
        Also if the mass matrix M(nominal gamma) is not symmetric positive definite.
    """

    name: str
    body: Body
    appendages: tuple[Appendage, ...]
    nominal_angle_rad: float = 0.0
    inertia_table: InertiaTable | None = None
    paddle_frame: PaddleFrameParams | None = None
    thrusters: Thrusters | None = None
    wheels: Wheels | None = None
    accelerometers: tuple[Accelerometer, ...] = ()
    sensors: Sensors | None = None
    pitch_filter: PitchFilter | None = None
    simulation: Simulation | None = None
    provenance: tuple[str, ...] = ()
    source: str = ""

    def __post_init__(self) -> None:
        _set(self, "name", _str("meta.name", self.name))
        if not isinstance(self.body, Body):
            raise ParameterError("body", self.body, "must be a Body")
        apps = tuple(self.appendages)
        names = [a.name for a in apps]
        for i, a in enumerate(apps):
            if not isinstance(a, Appendage):
                raise ParameterError(f"mounts[{i}]", a, "must be an Appendage")
            if names.index(a.name) != i:
                raise ParameterError(f"{a.path}.name", a.name, "must be distinct among mounts")
        _set(self, "appendages", apps)
        _set(self, "nominal_angle_rad",
             v.finite("system.paddle_angle_deg", self.nominal_angle_rad))
        pf = self.paddle_frame
        if pf is not None:
            app = next((a for a in apps if a.type_name == pf.appendage_type), None)
            if app is None:
                raise ParameterError(f"{pf.path}.appendage_type", pf.appendage_type,
                                     "must be the type of a mounted appendage")
            if pf.printed_coupling_south is not None:
                v.matrix_shape(f"{pf.path}.printed_coupling_south", pf.printed_coupling_south,
                               (3, app.modes.count))
        accs = tuple(self.accelerometers)
        for acc in accs:
            if acc.mount not in names:
                raise ParameterError(f"{acc.path}.mount", acc.mount,
                                     "must name a mount ([[mounts]] name)")
            n = apps[names.index(acc.mount)].modes.count
            v.matrix_shape(f"{acc.path}.mode_shape", acc.mode_shape, (3, n))
        _set(self, "accelerometers", accs)
        _set(self, "provenance", tuple(str(s) for s in self.provenance))
        # The assembled mass matrix must be SPD at the nominal angle (couplings vs masses)
        from flexctl.spacecraft.assembly import mass_matrix

        lam = float(np.linalg.eigvalsh(mass_matrix(self, self.nominal_angle_rad)).min())
        if not lam > 0.0:
            raise ParameterError(
                f"mass matrix M(gamma = {math.degrees(self.nominal_angle_rad):g} deg)",
                lam,
                "must be symmetric positive definite (couplings too large for the masses and "
                "inertias); smallest eigenvalue",
            )

    @property
    def total_mass(self) -> float:
        """m = m0 + sum m^i [kg]."""
        return self.body.mass + sum(a.mass for a in self.appendages)

    @property
    def n_modes(self) -> int:
        """Total number of cantilever modes over all appendages."""
        return sum(a.modes.count for a in self.appendages)

    def appendage(self, name: str) -> Appendage:
        """The appendage instance called ``name``."""
        for a in self.appendages:
            if a.name == name:
                return a
        raise ParameterError("mount", name, "must name an appendage instance ([[mounts]])")


# --------------------------------------------------------------------------------------------
# Parsing: read the TOML tables (required/unknown keys), the dataclasses validate the values
# --------------------------------------------------------------------------------------------
_RESERVED = {
    "meta", "body", "system", "mounts", "paddle_frame_model", "thrusters", "wheels",
    "accelerometers", "pitch_filter", "sensors", "simulation", "provenance",
}  # fmt: skip


def _array_of_tables(path: str, raw: Any) -> list[Any]:
    if not isinstance(raw, list):
        raise ParameterError(path, raw, "must be an array of tables")
    return raw


def _parse_modes(t: _Table) -> CantileverModes:
    sp_path = t.key("sensor_points")
    points = []
    for i, rp in enumerate(_array_of_tables(sp_path, t.get("sensor_points", []))):
        pt = _Table(f"{sp_path}[{i}]", rp)
        points.append(SensorPoint(pt.get("name"), pt.get("position"), pt.get("mode_shape"),
                                  path=pt.path))
        pt.finish()
    modes = CantileverModes(
        names=t.get("names"),
        frequency_hz=t.get("frequency_hz"),
        damping=t.get("damping"),
        translational_coupling=t.get("translational_coupling"),
        rotational_coupling=t.get("rotational_coupling"),
        sensor_points=tuple(points),
        path=t.path,
    )
    t.finish()
    return modes


def _parse_rotation(t: _Table) -> RotationLaw:
    law = RotationLaw(
        axis=t.get("axis"),
        sign=t.get("sign", 1),
        offset_rad=math.radians(v.finite(t.key("offset_deg"), t.get("offset_deg", 0.0))),
        post=t.get("post", np.eye(3)),
        pre=t.get("pre", np.eye(3)),
        path=t.path,
    )
    t.finish()
    return law


def _parse_thrusters(t: _Table) -> Thrusters:
    pt = t.table("pwm")
    pwm = ThrusterPWM(pt.get("count_ms"), pt.get("even_counts_only"), pt.get("min_counts"),
                      pt.get("max_counts"), pt.get("torque_at_max_counts"), path=pt.path)
    pt.finish()
    out = Thrusters(
        nominal_force=t.get("nominal_force"),
        force_dispersion=t.get("force_dispersion"),
        positions=t.get("positions"),
        directions=t.get("directions"),
        alpha_deg=t.get("alpha_deg"),
        beta_deg=t.get("beta_deg"),
        axis_of=t.get("axis_of"),
        rise_delay_s=t.get("rise_delay_s", 0.0),
        fall_delay_s=t.get("fall_delay_s", 0.0),
        pwm=pwm,
        path=t.path,
    )
    t.finish()
    return out


def _fields_of(cls: type, t: _Table, defaults: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Read every dataclass field of ``cls`` (except ``path``) from table ``t``."""
    names = [f.name for f in fields(cls) if f.name != "path"]
    d = defaults or {}
    return {n: (t.get(n, d[n]) if n in d else t.get(n)) for n in names}


def _parse_simple(cls: type, t: _Table, defaults: Mapping[str, Any] | None = None) -> Any:
    obj = cls(**_fields_of(cls, t, defaults), path=t.path)
    t.finish()
    return obj


def parse_description(data: Mapping[str, Any]) -> SpacecraftDescription:
    """Validate a parsed TOML document (a mapping) into a :class:`SpacecraftDescription`."""
    root = _Table("", data)
    meta = root.table("meta") if root.has("meta") else _Table("meta", {})
    name = meta.get("name", "spacecraft")
    source = str(meta.get("source", ""))
    meta.finish()

    bt = root.table("body")
    body = Body(mass=bt.get("mass"), inertia=bt.get("inertia"), path=bt.path)
    bt.finish()

    types: dict[str, tuple[Any, Any, Any, CantileverModes]] = {}
    appendages: list[Appendage] = []
    for i, mr in enumerate(_array_of_tables("mounts", root.get("mounts", []))):
        mt = _Table(f"mounts[{i}]", mr)
        tname = _str(mt.key("type"), mt.get("type"))
        if tname in _RESERVED:
            raise ParameterError(mt.key("type"), tname, "must not be a reserved section name")
        if tname not in types:
            if tname not in root.data:
                raise ParameterError(mt.key("type"), tname,
                                     "must name a top-level appendage-type table")
            tt = root.table(tname)
            types[tname] = (tt.get("mass"), tt.get("inertia"), tt.get("cg_offset"),
                            _parse_modes(tt.table("modes")))
            tt.finish()
        mass, inertia, cg, modes = types[tname]
        app = Appendage(mt.get("name"), tname, mass, inertia, cg, mt.get("interface_point"),
                        _parse_rotation(mt.table("rotation")), modes, path=mt.path)
        mt.finish()
        appendages.append(app)
    apps = tuple(appendages)

    st = root.table("system") if root.has("system") else _Table("system", {})
    total_m = body.mass + sum(a.mass for a in apps)
    if st.has("total_mass"):
        given = v.positive(st.key("total_mass"), st.get("total_mass"))
        if abs(given - total_m) > 1e-9 * total_m:
            raise ParameterError(st.key("total_mass"), given,
                                 f"must equal body + appendage masses = {total_m:.6g} kg")
    nominal = math.radians(v.finite(st.key("paddle_angle_deg"), st.get("paddle_angle_deg", 0.0)))
    table: InertiaTable | None = None
    if st.has("inertia_table"):
        it = st.table("inertia_table")
        ang = v.finite_array(it.key("angles_deg"), it.get("angles_deg"), ndim=1)
        table = InertiaTable(np.radians(ang), it.get("inertia"), path=it.path)
        it.finish()
    st.finish()

    pframe = None
    if root.has("paddle_frame_model"):
        pframe = _parse_simple(PaddleFrameParams, root.table("paddle_frame_model"),
                               {"printed_inertia": None, "printed_coupling_south": None})

    thrusters = _parse_thrusters(root.table("thrusters")) if root.has("thrusters") else None
    wheels = _parse_simple(Wheels, root.table("wheels")) if root.has("wheels") else None

    by_name = {a.name: a for a in apps}
    accels: list[Accelerometer] = []
    for i, r in enumerate(_array_of_tables("accelerometers", root.get("accelerometers", []))):
        t = _Table(f"accelerometers[{i}]", r)
        mount = _str(t.key("mount"), t.get("mount"))
        if mount not in by_name:
            raise ParameterError(t.key("mount"), mount, "must name a mount ([[mounts]] name)")
        point = _str(t.key("point"), t.get("point"))
        app = by_name[mount]
        pts = {p.name: p for p in app.modes.sensor_points}
        if point not in pts:
            raise ParameterError(t.key("point"), point,
                                 f"must name a sensor point of appendage type {app.type_name!r}")
        accels.append(Accelerometer(t.get("name"), mount, point, pts[point].position,
                                    t.get("sensitive_axis"), pts[point].mode_shape, path=t.path))
        t.finish()

    sensors = _parse_simple(Sensors, root.table("sensors")) if root.has("sensors") else None
    pf = _parse_simple(PitchFilter, root.table("pitch_filter")) if root.has("pitch_filter") \
        else None
    sim = _parse_simple(Simulation, root.table("simulation")) if root.has("simulation") else None
    notes: tuple[str, ...] = ()
    if root.has("provenance"):
        t = root.table("provenance")
        raw_notes = t.get("notes", [])
        if not isinstance(raw_notes, list) or not all(isinstance(s, str) for s in raw_notes):
            raise ParameterError(t.key("notes"), raw_notes, "must be a list of strings")
        notes = tuple(raw_notes)
        t.finish()

    root.finish(allowed_extra=set(types))
    return SpacecraftDescription(
        name=name,
        body=body,
        appendages=apps,
        nominal_angle_rad=nominal,
        inertia_table=table,
        paddle_frame=pframe,
        thrusters=thrusters,
        wheels=wheels,
        accelerometers=tuple(accels),
        sensors=sensors,
        pitch_filter=pf,
        simulation=sim,
        provenance=notes,
        source=source,
    )


def load_description(path: str | Path) -> SpacecraftDescription:
    """Read and validate a spacecraft description TOML file."""
    return parse_description(read_toml(path, "--description"))


@functools.cache
def ets6_description() -> SpacecraftDescription:
    """The ETS-VI engineering-model description shipped with flexctl (``presets/ets6.toml``).

    The result is immutable, so it is parsed once and shared.
    """
    text = resources.files("flexctl.spacecraft").joinpath("presets/ets6.toml").read_text(
        encoding="utf-8"
    )
    return parse_description(tomllib.loads(text))
