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
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexctl import _validate as v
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


# --------------------------------------------------------------------------------------------
# Dataclasses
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

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass", v.positive("body.mass", self.mass))
        object.__setattr__(self, "inertia", _frozen(_inertia("body.inertia", self.inertia)))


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
    field_path: str = "rotation"

    def __post_init__(self) -> None:
        p = self.field_path
        if self.axis not in (1, 2, 3) or isinstance(self.axis, bool):
            raise ParameterError(f"{p}.axis", self.axis, "must be 1, 2 or 3")
        if self.sign not in (1, -1) or isinstance(self.sign, bool):
            raise ParameterError(f"{p}.sign", self.sign, "must be +1 or -1")
        object.__setattr__(self, "offset_rad", v.finite(f"{p}.offset_deg", self.offset_rad))
        object.__setattr__(self, "post", _frozen(_rotation_matrix(f"{p}.post", self.post)))
        object.__setattr__(self, "pre", _frozen(_rotation_matrix(f"{p}.pre", self.pre)))

    def dcm(self, gamma_rad: float) -> Array:
        """Direction-cosine matrix C(gamma), ``{a} = C {b}`` (gamma in rad)."""
        r = elementary_rotation(self.axis, self.sign * gamma_rad + self.offset_rad)
        return np.asarray(self.post @ r @ self.pre)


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


@dataclass(frozen=True)
class CantileverModes:
    """Cantilever (interface-fixed) modes of an appendage type.

    Parameters
    ----------
    names : tuple of str
        Mode names, e.g. ``"out-of-plane 1"`` (family + index).
    frequency_hz : ndarray, shape (n,)
        Cantilever frequencies [Hz], > 0.
    damping : ndarray, shape (n,)
        Damping ratios, in [0, 1).
    translational_coupling : ndarray, shape (3, n)
        delta0 = int phi dm, appendage frame [kg^0.5].
    rotational_coupling : ndarray, shape (3, n)
        delta1 = int rho~ phi dm about the interface point, appendage frame [kg^0.5 m].
    sensor_points : tuple of SensorPoint
        Optional mode shapes at named points.
    """

    names: tuple[str, ...]
    frequency_hz: Array
    damping: Array
    translational_coupling: Array
    rotational_coupling: Array
    sensor_points: tuple[SensorPoint, ...] = ()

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
        for p in self.sensor_points:
            if p.name == name:
                return p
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

    def dcm(self, gamma_rad: float) -> Array:
        """C(gamma), ``{a} = C {b}``."""
        return self.rotation.dcm(gamma_rad)


@dataclass(frozen=True)
class InertiaTable:
    """Tabulated total inertia at given appendage angles.

    Parameters
    ----------
    angles_rad : ndarray, shape (k,)
        Distinct angles in [0, 2 pi) [rad].
    inertia : ndarray, shape (k, 3, 3)
        Total inertia of the undeformed system at those angles [kg m^2].
    """

    angles_rad: Array
    inertia: Array


@dataclass(frozen=True)
class PaddleFrameParams:
    """Simplified symmetric model of the source's section 4.4 (eqs. 70-89).

    Parameters
    ----------
    appendage_type : str
        Appendage type whose mass and modes the model uses.
    body_inertia, paddle_inertia : ndarray, shape (3,)
        Diagonals of I^b and I^p [kg m^2].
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


@dataclass(frozen=True)
class ThrusterPWM:
    """Pulse-width-modulation rules of the thrusters (see ets6.md section 4.1)."""

    count_ms: int
    even_counts_only: bool
    min_counts: int
    max_counts: int
    torque_at_max_counts: Array  # roll, pitch, yaw [N m]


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
        Tilt from +b3 and azimuth from +b1 of ``directions`` [deg].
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
    """Reaction wheels (see ets6.md section 4.2); ``distribution`` columns are spin axes."""

    count: int
    elevation_deg: float
    azimuth_deg: float
    distribution: Array  # (3, count)
    inertia: float  # J [kg m^2]
    speed_loop_gain: float  # K^w [1/s]
    quantizer_counts_per_nm: float  # K^c [counts / N m]
    counts_limit: int
    torque_per_count: float  # K^t [N m / count]
    static_friction: float  # [N m]
    sliding_friction: float  # [N m]
    tacho_pulses_per_rev: int
    max_speed_rpm: float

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


@dataclass(frozen=True)
class Sensors:
    """Attitude sensors (ets6.md section 5)."""

    earth_sensor_lsb_deg: float
    riga_lsb_deg_s: float
    earth_sensor_noise_3sigma_deg: float
    riga_noise_3sigma_deg_s: float
    orbit_rate_rad_s: float


@dataclass(frozen=True)
class PitchFilter:
    """Steady-state pitch Kalman filter gains (108)-(111): K1 [1/s], K2 [1/s^2], dt [s]."""

    K1: float
    K2: float
    dt: float


@dataclass(frozen=True)
class Simulation:
    """Simulation settings (ets6.md section 7)."""

    integrator: str
    dynamics_step_s: float
    control_period_s: float
    duration_s: float
    step_interval_s: float
    step_sequence_deg: Array


@dataclass(frozen=True)
class SpacecraftDescription:
    """A complete, validated flexible-spacecraft description.

    Parameters
    ----------
    name : str
    body : Body
    appendages : tuple of Appendage
    nominal_angle_rad : float
        Nominal appendage angle gamma [rad] (ETS-VI: 180 deg).
    inertia_table : InertiaTable or None
    paddle_frame : PaddleFrameParams or None
    thrusters, wheels, sensors, pitch_filter, simulation : optional sections
    accelerometers : tuple of Accelerometer
    provenance : tuple of str
    source : str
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
# Parsing
# --------------------------------------------------------------------------------------------
_RESERVED = {
    "meta", "body", "system", "mounts", "paddle_frame_model", "thrusters", "wheels",
    "accelerometers", "pitch_filter", "sensors", "simulation", "provenance",
}  # fmt: skip


def _parse_modes(t: _Table) -> CantileverModes:
    names_raw = t.get("names")
    if not isinstance(names_raw, list) or not names_raw:
        raise ParameterError(t.key("names"), names_raw, "must be a non-empty list of strings")
    names = tuple(_str(f"{t.key('names')}[{i}]", s) for i, s in enumerate(names_raw))
    if len(set(names)) != len(names):
        raise ParameterError(t.key("names"), names_raw, "must be distinct")
    n = len(names)
    f = v.matrix_shape(t.key("frequency_hz"), t.get("frequency_hz"), (n,))
    if np.any(f <= 0):
        raise ParameterError(t.key("frequency_hz"), f.tolist(), "must be > 0")
    z = v.matrix_shape(t.key("damping"), t.get("damping"), (n,))
    if np.any(z < 0) or np.any(z >= 1):
        raise ParameterError(t.key("damping"), z.tolist(), "must be in [0, 1)")
    d0 = v.matrix_shape(t.key("translational_coupling"), t.get("translational_coupling"), (3, n))
    d1 = v.matrix_shape(t.key("rotational_coupling"), t.get("rotational_coupling"), (3, n))
    points: list[SensorPoint] = []
    raw_points = t.get("sensor_points", [])
    if not isinstance(raw_points, list):
        raise ParameterError(t.key("sensor_points"), raw_points, "must be an array of tables")
    for i, rp in enumerate(raw_points):
        pt = _Table(f"{t.key('sensor_points')}[{i}]", rp)
        pname = _str(pt.key("name"), pt.get("name"))
        if any(p.name == pname for p in points):
            raise ParameterError(pt.key("name"), pname, "must be distinct among sensor points")
        pos = _vector(pt.key("position"), pt.get("position"))
        shape = v.matrix_shape(pt.key("mode_shape"), pt.get("mode_shape"), (3, n))
        pt.finish()
        points.append(SensorPoint(pname, _frozen(pos), _frozen(shape)))
    t.finish()
    return CantileverModes(
        names, _frozen(f), _frozen(z), _frozen(d0), _frozen(d1), tuple(points)
    )


def _parse_type(t: _Table) -> tuple[float, Array, Array, CantileverModes]:
    mass = v.positive(t.key("mass"), t.get("mass"))
    inertia = _inertia(t.key("inertia"), t.get("inertia"))
    cg = _vector(t.key("cg_offset"), t.get("cg_offset"))
    modes = _parse_modes(t.table("modes"))
    t.finish()
    return mass, _frozen(inertia), _frozen(cg), modes


def _parse_rotation(t: _Table) -> RotationLaw:
    law = RotationLaw(
        axis=t.get("axis"),
        sign=t.get("sign", 1),
        offset_rad=math.radians(v.finite(t.key("offset_deg"), t.get("offset_deg", 0.0))),
        post=t.get("post", np.eye(3)),
        pre=t.get("pre", np.eye(3)),
        field_path=t.path,
    )
    t.finish()
    return law


def _parse_thrusters(t: _Table) -> Thrusters:
    pos = v.finite_array(t.key("positions"), t.get("positions"), ndim=2)
    n = pos.shape[0]
    pos = v.matrix_shape(t.key("positions"), pos, (n, 3))
    dirs = v.matrix_shape(t.key("directions"), t.get("directions"), (n, 3))
    norms = np.linalg.norm(dirs, axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-3):
        raise ParameterError(t.key("directions"), norms.tolist(), "rows must be unit vectors")
    alpha = v.matrix_shape(t.key("alpha_deg"), t.get("alpha_deg"), (n,))
    beta = v.matrix_shape(t.key("beta_deg"), t.get("beta_deg"), (n,))
    a, b = np.radians(alpha), np.radians(beta)
    from_angles = np.column_stack([np.sin(a) * np.cos(b), np.sin(a) * np.sin(b), np.cos(a)])
    if np.max(np.abs(from_angles - dirs)) > 2e-3:
        raise ParameterError(
            t.key("directions"),
            dirs.tolist(),
            "must equal [sin a cos b, sin a sin b, cos a] of alpha_deg/beta_deg to 2e-3",
        )
    axis_raw = t.get("axis_of")
    if not isinstance(axis_raw, list) or len(axis_raw) != n:
        raise ParameterError(t.key("axis_of"), axis_raw, f"must be a list of {n} strings")
    axis_of = tuple(
        v.one_of(f"{t.key('axis_of')}[{i}]", s, ["+roll", "-roll", "+pitch", "-pitch", "+yaw",
                                                 "-yaw"])
        for i, s in enumerate(axis_raw)
    )
    pt = t.table("pwm")
    pwm = ThrusterPWM(
        count_ms=_int(pt.key("count_ms"), pt.get("count_ms"), 1),
        even_counts_only=_bool(pt.key("even_counts_only"), pt.get("even_counts_only")),
        min_counts=_int(pt.key("min_counts"), pt.get("min_counts"), 0),
        max_counts=_int(pt.key("max_counts"), pt.get("max_counts"), 1),
        torque_at_max_counts=_frozen(
            _vector(pt.key("torque_at_max_counts"), pt.get("torque_at_max_counts"))
        ),
    )
    if np.any(pwm.torque_at_max_counts <= 0):
        raise ParameterError(pt.key("torque_at_max_counts"), pwm.torque_at_max_counts.tolist(),
                             "must be > 0")
    if pwm.min_counts > pwm.max_counts:
        raise ParameterError(pt.key("min_counts"), pwm.min_counts, "must be <= max_counts")
    pt.finish()
    out = Thrusters(
        nominal_force=v.positive(t.key("nominal_force"), t.get("nominal_force")),
        force_dispersion=v.nonnegative(t.key("force_dispersion"), t.get("force_dispersion")),
        positions=_frozen(pos),
        directions=_frozen(dirs),
        alpha_deg=_frozen(alpha),
        beta_deg=_frozen(beta),
        axis_of=axis_of,
        rise_delay_s=v.nonnegative(t.key("rise_delay_s"), t.get("rise_delay_s", 0.0)),
        fall_delay_s=v.nonnegative(t.key("fall_delay_s"), t.get("fall_delay_s", 0.0)),
        pwm=pwm,
    )
    t.finish()
    return out


def _parse_wheels(t: _Table) -> Wheels:
    count = _int(t.key("count"), t.get("count"), 1)
    h = v.matrix_shape(t.key("distribution"), t.get("distribution"), (3, count))
    if np.any(np.abs(np.linalg.norm(h, axis=0) - 1.0) > 1e-6):
        raise ParameterError(t.key("distribution"), h.tolist(), "columns must be unit vectors")
    if np.linalg.matrix_rank(h) < 3:
        raise ParameterError(t.key("distribution"), h.tolist(), "must have rank 3")
    static = v.nonnegative(t.key("static_friction"), t.get("static_friction"))
    out = Wheels(
        count=count,
        elevation_deg=v.finite(t.key("elevation_deg"), t.get("elevation_deg")),
        azimuth_deg=v.finite(t.key("azimuth_deg"), t.get("azimuth_deg")),
        distribution=_frozen(h),
        inertia=v.positive(t.key("inertia"), t.get("inertia")),
        speed_loop_gain=v.positive(t.key("speed_loop_gain"), t.get("speed_loop_gain")),
        quantizer_counts_per_nm=v.positive(t.key("quantizer_counts_per_nm"),
                                           t.get("quantizer_counts_per_nm")),
        counts_limit=_int(t.key("counts_limit"), t.get("counts_limit"), 1),
        torque_per_count=v.positive(t.key("torque_per_count"), t.get("torque_per_count")),
        static_friction=static,
        sliding_friction=v.nonnegative(t.key("sliding_friction"), t.get("sliding_friction")),
        tacho_pulses_per_rev=_int(t.key("tacho_pulses_per_rev"), t.get("tacho_pulses_per_rev"),
                                  1),
        max_speed_rpm=v.positive(t.key("max_speed_rpm"), t.get("max_speed_rpm")),
    )
    t.finish()
    return out


def _parse_paddle_frame(t: _Table, types: Mapping[str, Any]) -> PaddleFrameParams:
    tname = _str(t.key("appendage_type"), t.get("appendage_type"))
    if tname not in types:
        raise ParameterError(t.key("appendage_type"), tname, "must name an appendage type")
    n = types[tname][3].count
    bi = _vector(t.key("body_inertia"), t.get("body_inertia"))
    pi = _vector(t.key("paddle_inertia"), t.get("paddle_inertia"))
    for key, arr in (("body_inertia", bi), ("paddle_inertia", pi)):
        if np.any(arr <= 0):
            raise ParameterError(t.key(key), arr.tolist(), "must be > 0")
    pinertia = t.get("printed_inertia", None)
    pcoup = t.get("printed_coupling_south", None)
    out = PaddleFrameParams(
        appendage_type=tname,
        body_inertia=_frozen(bi),
        paddle_inertia=_frozen(pi),
        interface_distance=v.positive(t.key("interface_distance"), t.get("interface_distance")),
        cg_distance=v.positive(t.key("cg_distance"), t.get("cg_distance")),
        printed_inertia=None
        if pinertia is None
        else _frozen(_vector(t.key("printed_inertia"), pinertia)),
        printed_coupling_south=None
        if pcoup is None
        else _frozen(v.matrix_shape(t.key("printed_coupling_south"), pcoup, (3, n))),
    )
    t.finish()
    return out


def _parse_accelerometers(raw: Any, appendages: tuple[Appendage, ...]) -> tuple[Accelerometer, ...]:
    if not isinstance(raw, list):
        raise ParameterError("accelerometers", raw, "must be an array of tables")
    out: list[Accelerometer] = []
    by_name = {a.name: a for a in appendages}
    for i, r in enumerate(raw):
        t = _Table(f"accelerometers[{i}]", r)
        name = _str(t.key("name"), t.get("name"))
        mount = _str(t.key("mount"), t.get("mount"))
        if mount not in by_name:
            raise ParameterError(t.key("mount"), mount, "must name a mount ([[mounts]] name)")
        point = _str(t.key("point"), t.get("point"))
        app = by_name[mount]
        pts = {p.name: p for p in app.modes.sensor_points}
        if point not in pts:
            raise ParameterError(t.key("point"), point,
                                 f"must name a sensor point of appendage type {app.type_name!r}")
        s = _vector(t.key("sensitive_axis"), t.get("sensitive_axis"))
        if abs(float(np.linalg.norm(s)) - 1.0) > 1e-9:
            raise ParameterError(t.key("sensitive_axis"), s.tolist(), "must be a unit vector")
        t.finish()
        p = pts[point]
        out.append(Accelerometer(name, mount, point, p.position, _frozen(s), p.mode_shape))
    return tuple(out)


def _positive_fields(t: _Table, names: list[str]) -> dict[str, float]:
    return {n: v.positive(t.key(n), t.get(n)) for n in names}


def parse_description(data: Mapping[str, Any]) -> SpacecraftDescription:
    """Validate a parsed TOML document (a mapping) into a :class:`SpacecraftDescription`."""
    root = _Table("", data)
    meta = root.table("meta") if root.has("meta") else _Table("meta", {})
    name = _str(meta.key("name"), meta.get("name", "spacecraft"))
    source = str(meta.get("source", ""))
    meta.finish()

    bt = root.table("body")
    body = Body(mass=bt.get("mass"), inertia=bt.get("inertia"))
    bt.finish()

    mounts_raw = root.get("mounts", [])
    if not isinstance(mounts_raw, list):
        raise ParameterError("mounts", mounts_raw, "must be an array of tables ([[mounts]])")
    types: dict[str, tuple[float, Array, Array, CantileverModes]] = {}
    appendages: list[Appendage] = []
    for i, mr in enumerate(mounts_raw):
        mt = _Table(f"mounts[{i}]", mr)
        aname = _str(mt.key("name"), mt.get("name"))
        if any(a.name == aname for a in appendages):
            raise ParameterError(mt.key("name"), aname, "must be distinct among mounts")
        tname = _str(mt.key("type"), mt.get("type"))
        if tname in _RESERVED:
            raise ParameterError(mt.key("type"), tname, "must not be a reserved section name")
        if tname not in types:
            if tname not in root.data:
                raise ParameterError(mt.key("type"), tname,
                                     "must name a top-level appendage-type table")
            types[tname] = _parse_type(root.table(tname))
        mass, inertia, cg, modes = types[tname]
        rp = _vector(mt.key("interface_point"), mt.get("interface_point"))
        rot = _parse_rotation(mt.table("rotation"))
        mt.finish()
        appendages.append(Appendage(aname, tname, mass, inertia, cg, _frozen(rp), rot, modes))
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
        k = ang.size
        if k == 0:
            raise ParameterError(it.key("angles_deg"), [], "must not be empty")
        mats = v.matrix_shape(it.key("inertia"), it.get("inertia"), (k, 3, 3))
        for j in range(k):
            _inertia(f"{it.key('inertia')}[{j}]", mats[j])
        rad = np.mod(np.radians(ang), 2 * math.pi)
        if np.unique(np.round(rad, 12)).size != k:
            raise ParameterError(it.key("angles_deg"), ang.tolist(), "must be distinct mod 360")
        order = np.argsort(rad)
        it.finish()
        table = InertiaTable(_frozen(rad[order]), _frozen(mats[order]))
    st.finish()

    pframe = None
    if root.has("paddle_frame_model"):
        pframe = _parse_paddle_frame(root.table("paddle_frame_model"), types)

    thrusters = _parse_thrusters(root.table("thrusters")) if root.has("thrusters") else None
    wheels = _parse_wheels(root.table("wheels")) if root.has("wheels") else None
    accels = _parse_accelerometers(root.get("accelerometers", []), apps)

    sensors = None
    if root.has("sensors"):
        t = root.table("sensors")
        sensors = Sensors(
            **_positive_fields(t, ["earth_sensor_lsb_deg", "riga_lsb_deg_s"]),
            earth_sensor_noise_3sigma_deg=v.nonnegative(
                t.key("earth_sensor_noise_3sigma_deg"), t.get("earth_sensor_noise_3sigma_deg")),
            riga_noise_3sigma_deg_s=v.nonnegative(
                t.key("riga_noise_3sigma_deg_s"), t.get("riga_noise_3sigma_deg_s")),
            orbit_rate_rad_s=v.finite(t.key("orbit_rate_rad_s"), t.get("orbit_rate_rad_s")),
        )
        t.finish()
    pf = None
    if root.has("pitch_filter"):
        t = root.table("pitch_filter")
        pf = PitchFilter(**_positive_fields(t, ["K1", "K2", "dt"]))
        t.finish()
    sim = None
    if root.has("simulation"):
        t = root.table("simulation")
        sim = Simulation(
            integrator=_str(t.key("integrator"), t.get("integrator")),
            **_positive_fields(
                t, ["dynamics_step_s", "control_period_s", "duration_s", "step_interval_s"]
            ),
            step_sequence_deg=_frozen(
                v.finite_array(t.key("step_sequence_deg"), t.get("step_sequence_deg"), ndim=1)
            ),
        )
        t.finish()
    notes: tuple[str, ...] = ()
    if root.has("provenance"):
        t = root.table("provenance")
        raw_notes = t.get("notes", [])
        if not isinstance(raw_notes, list) or not all(isinstance(s, str) for s in raw_notes):
            raise ParameterError(t.key("notes"), raw_notes, "must be a list of strings")
        notes = tuple(raw_notes)
        t.finish()

    root.finish(allowed_extra=set(types))
    desc = SpacecraftDescription(
        name=name,
        body=body,
        appendages=apps,
        nominal_angle_rad=nominal,
        inertia_table=table,
        paddle_frame=pframe,
        thrusters=thrusters,
        wheels=wheels,
        accelerometers=accels,
        sensors=sensors,
        pitch_filter=pf,
        simulation=sim,
        provenance=notes,
        source=source,
    )
    # The assembled mass matrix must be SPD at the nominal angle (a consistency check of the
    # couplings against the masses): checked here so that a bad file fails when loaded.
    from flexctl.spacecraft.assembly import mass_matrix

    lam = float(np.linalg.eigvalsh(mass_matrix(desc, nominal)).min())
    if not lam > 0.0:
        raise ParameterError(
            f"mass matrix M(gamma = {math.degrees(nominal):g} deg)",
            lam,
            "must be symmetric positive definite (couplings too large for the masses and "
            "inertias); smallest eigenvalue",
        )
    return desc


def load_description(path: str | Path) -> SpacecraftDescription:
    """Read and validate a spacecraft description TOML file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ParameterError("--description", str(path), f"cannot read ({exc.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(
            str(path), "", f"is not valid TOML ({exc})", show_value=False
        ) from None
    return parse_description(data)


@functools.cache
def ets6_description() -> SpacecraftDescription:
    """The ETS-VI engineering-model description shipped with flexctl (``presets/ets6.toml``).

    The result is immutable, so it is parsed once and shared.
    """
    text = resources.files("flexctl.spacecraft").joinpath("presets/ets6.toml").read_text(
        encoding="utf-8"
    )
    return parse_description(tomllib.loads(text))
