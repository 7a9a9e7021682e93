"""Gain scheduling over the paddle angle gamma: the designed modes on a grid of angles.

The LQG, frequency-shaped and LAC/HAC designs (:mod:`flexctl.control.lqg`,
:mod:`~flexctl.control.freqshape`, :mod:`~flexctl.control.lac_hac`) are made for one paddle angle
(``Requirements.design_gamma_deg``, 180 deg). The paddles of a geostationary satellite turn once
a day, and LQG designed at 180 deg is linearly unstable for gamma in about 69-110 and
249-290 deg (:func:`frozen_radii` shows it). :func:`design_schedule` repeats a design at the
nodes ``gamma_k = k * spacing`` of a uniform grid over one turn; :class:`GainSchedule` gives the
controller at any angle; :class:`ScheduledController` runs it in the closed loop with gamma from
the scenario's drive motion.

**Interpolation, not switching** (``method="interpolate"``, the default): the controller's
matrices at gamma are the linear interpolation, entry by entry, of the two neighbouring nodes'.
This is meaningful because every design's state has the same meaning at every angle and its
matrices are smooth functions of gamma: the design model (85)-(89) is written in the paddle
frame, where its mass, damping and stiffness do not depend on gamma (only its input and output
maps turn with ``C1(gamma)``), and the Riccati solutions (``dlqr``, ``dlqe``) of a smooth
stabilisable family are smooth; the state order and layout (delay state, estimator, filters)
are the same at every node. The matrices are then ``O(spacing^2)`` from the design at gamma.
``method="switch"`` (the nearest node's controller, kept for comparison) is ``O(spacing)`` from
it and makes the command jump at every switch. The LAC gain ``beta`` is chosen on a discrete
grid (60 values) at each node, so it is piecewise constant in gamma and interpolation blends two
stabilising designs; the frozen-angle check covers it like the others.

Frozen-angle stability: the scheduled loop is checked at fixed gamma (the full 20-DOF plant at
gamma with the controller at gamma, :func:`frozen_radii`). The paddles turn 1.8e-5 rad per
0.25 s cycle, 1e-5 of the slowest closed-loop time constants' angle change, so the frozen
analysis is the relevant one (slowly varying systems: stable at every frozen parameter with a
margin and a slow enough variation is stable). The controller state's coordinates turn with the
paddle frame by the same 1.8e-5 rad per cycle; the estimator absorbs it like any model error.

Pure kernels on the designs' arrays; the record (:func:`schedule_record`) is data, plots are
elsewhere.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from flexctl import _validate as v
from flexctl.control.controllers import StateSpaceController, design_mode, runtime_matrices
from flexctl.control.loop import AXES, DiscreteController, loop_model
from flexctl.control.record import _radius, loop_margins, robustness_grid
from flexctl.control.requirements import Requirements
from flexctl.errors import ParameterError
from flexctl.loop.protocol import CommandOne, Commands, Measurements, MeasurementsOne
from flexctl.spacecraft import SpacecraftDescription, assemble

__all__ = ["GainSchedule", "design_schedule", "robust_wheel_design", "ScheduledController",
           "frozen_radii",
           "ScheduleRecord", "schedule_record", "scheduled_mode", "METHODS"]

Array = NDArray[np.float64]
TWO_PI = 2.0 * math.pi
METHODS = ("interpolate", "switch")


@dataclass(frozen=True, eq=False)
class GainSchedule:
    """Designs of one mode at the nodes ``k * spacing`` of one paddle turn.

    Parameters
    ----------
    mode : str
        ``"lqg"``, ``"freqshape"`` or ``"wheel"``.
    spacing_deg : float
        Node spacing [deg]; a divisor of 360.
    controllers : tuple of DiscreteController
        The design at each node (``360 / spacing_deg`` of them), same order and prefilter.
    method : {"interpolate", "switch"}
        See the module docstring.
    """

    mode: str
    spacing_deg: float
    controllers: tuple[DiscreteController, ...]
    method: str = "interpolate"
    _tables: tuple[Array, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        v.one_of("schedule.method", self.method, METHODS)
        sp = v.positive("schedule.spacing_deg", self.spacing_deg)
        n = round(360.0 / sp)
        if abs(n * sp - 360.0) > 1e-9 * 360.0:
            raise ParameterError("schedule.spacing_deg", self.spacing_deg,
                                 "must divide 360 deg")
        if len(self.controllers) != n:
            raise ParameterError("schedule.controllers", len(self.controllers),
                                 f"must hold one design per node ({n})")
        c0 = self.controllers[0]
        for c in self.controllers:
            if (c.A.shape != c0.A.shape or c.actuator != c0.actuator or c.dt != c0.dt
                    or c.reference_tau_s != c0.reference_tau_s):
                raise ParameterError("schedule.controllers", c.name, "must share order, "
                                     "actuator, period and prefilter at every node")
        tabs = tuple(np.stack([getattr(c, m) for c in self.controllers]) for m in "ABCD")
        object.__setattr__(self, "_tables", tabs)

    @property
    def n_nodes(self) -> int:
        """Number of nodes over one turn."""
        return len(self.controllers)

    @property
    def nodes_rad(self) -> Array:
        """Node angles [rad]."""
        return np.radians(self.spacing_deg * np.arange(self.n_nodes))

    def weights(self, gamma_rad: float) -> tuple[int, int, float]:
        """(node i, node j, w): the controller at gamma is ``(1 - w) node_i + w node_j``."""
        g = v.finite("gamma_rad", gamma_rad)
        x = (math.degrees(g) % 360.0) / self.spacing_deg
        i = math.floor(x)
        w = x - i
        n = self.n_nodes
        if self.method == "switch":
            return round(x) % n, round(x) % n, 0.0
        return i % n, (i + 1) % n, w

    def controller_at(self, gamma_rad: float) -> DiscreteController:
        """The scheduled controller at paddle angle ``gamma_rad`` [rad]."""
        i, j, w = self.weights(gamma_rad)
        mats = [(1.0 - w) * t[i] + w * t[j] for t in self._tables]
        c0 = self.controllers[i]
        return replace(c0, A=mats[0], B=mats[1], C=mats[2], D=mats[3],
                       name=f"{self.mode}-scheduled")


def design_schedule(mode: str, description: SpacecraftDescription, spacing_deg: float = 10.0,
                    requirements: Requirements | None = None, *, method: str = "interpolate",
                    robust: bool = False, **design_kw: Any) -> GainSchedule:
    """Design ``mode`` at every node ``k * spacing_deg`` of one turn (``design_kw``: the design's
    keyword arguments, e.g. ``weights=``); the record's analysis is not run per node (see
    :func:`schedule_record`).

    ``robust`` (wheel mode only): at each node whose point design fails the requirements'
    81-plant grid (ETS-VI: 35-140 and 215-320 deg, the corner modal frequency +20 %, damping
    x0.5, inertia -10 %; so does today's design at 180 deg), lower the LAC gain along the
    design's own ``beta`` grid until the grid is stable (:func:`robust_wheel_design`)."""
    req = requirements or Requirements()
    sp = v.positive("schedule.spacing_deg", spacing_deg)
    if robust and mode != "wheel":
        raise ParameterError("schedule.robust", mode, "applies to the wheel mode only (the "
                             "thruster modes pass the 81-plant grid at every angle)")
    n = round(360.0 / sp)
    ctls = []
    for k in range(max(n, 1)):
        rk = replace(req, design_gamma_deg=k * sp)
        if robust:
            ctl, _ = robust_wheel_design(description, rk, **design_kw)
        else:
            ctl, _ = design_mode(mode, description, rk, analyse=False, loci=False, **design_kw)
        ctls.append(ctl)
    return GainSchedule(mode, sp, tuple(ctls), method)


def robust_wheel_design(description: SpacecraftDescription, requirements: Requirements,
                        weights: Any = None) -> tuple[DiscreteController, float]:
    """The LAC/HAC design at ``requirements.design_gamma_deg`` with the largest ``beta`` [1/s]
    of the design's grid, at most the design's own choice, whose loop is stable on every plant
    of the 81-plant grid at that angle. Returns (controller, beta)."""
    from flexctl.control.lac_hac import LacHacWeights

    w = weights or LacHacWeights()
    ctl, rec = design_mode("wheel", description, requirements, analyse=False, loci=False,
                           weights=w)
    from flexctl.control.record import design_inputs

    _, model, _ = design_inputs(description, requirements)  # None: the nominal angle
    beta = float(rec.parameters["beta_1_s"])
    if robustness_grid(model, ctl, requirements).worst_radius < 1.0:
        return ctl, beta
    for b in sorted((float(x) for x in rec.parameters["lac_beta_grid"] if x < beta),
                    reverse=True):
        ctl, _ = design_mode("wheel", description, requirements, analyse=False, loci=False,
                             weights=replace(w, beta=b))
        if robustness_grid(model, ctl, requirements).worst_radius < 1.0:
            return ctl, b
    raise ParameterError("wheel.beta_range", w.beta_range, "no LAC gain is stable on the "
                         f"81-plant grid at {requirements.design_gamma_deg:g} deg")


def frozen_radii(description: SpacecraftDescription, controller_at: Any,
                 gammas_deg: Sequence[float] | Array) -> Array:
    """Spectral radius of the full linear loop (:func:`flexctl.control.loop.loop_model`, the
    conserved eigenvalues at z = 1 not counted) at each paddle angle, with the controller
    ``controller_at(gamma_rad)`` (a :class:`GainSchedule`'s ``controller_at``, or
    ``lambda g: fixed`` for one design)."""
    out = np.empty(len(gammas_deg))
    for k, g in enumerate(gammas_deg):
        gr = math.radians(float(g))
        out[k] = _radius(loop_model(assemble(description, gr), controller_at(gr)).eigenvalues())
    return out


@dataclass(frozen=True, eq=False)
class ScheduleRecord:
    """A schedule's closed-loop analysis across gamma (full plant, frozen angles).

    Attributes
    ----------
    mode, method : str
    spacing_deg : float
    gammas_deg : ndarray
        Angles of the radius sweep [deg].
    radius : ndarray
        Spectral radius of the scheduled loop at each angle.
    radius_fixed : ndarray
        The same with the single design at ``Requirements.design_gamma_deg`` (today's mode).
    margin_gammas_deg : ndarray
        Angles where margins and the robustness grid were computed [deg].
    gain_margin, phase_margin_deg : ndarray (k, 3)
        Per axis (roll, pitch, yaw); gain margin as a factor.
    robust_worst_radius : ndarray (k,)
        Worst radius over the requirements' 81-plant grid at those angles (NaN when skipped).
    """

    mode: str
    method: str
    spacing_deg: float
    gammas_deg: Array
    radius: Array
    radius_fixed: Array
    margin_gammas_deg: Array
    gain_margin: Array
    phase_margin_deg: Array
    robust_worst_radius: Array

    @property
    def stable(self) -> bool:
        """Every sweep angle inside the unit circle."""
        return bool(np.all(self.radius < 1.0))

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        def lst(a: Array) -> Any:
            return [None if not np.isfinite(x) else float(x) for x in np.ravel(a)] if a.ndim < 2 \
                else [lst(r) for r in a]
        fixed_unstable = self.gammas_deg[self.radius_fixed >= 1.0]
        return {"mode": self.mode, "method": self.method, "spacing_deg": self.spacing_deg,
                "stable": self.stable, "worst_radius": float(self.radius.max()),
                "worst_gamma_deg": float(self.gammas_deg[int(np.argmax(self.radius))]),
                "fixed_design_worst_radius": float(self.radius_fixed.max()),
                "fixed_design_unstable_deg": fixed_unstable.tolist(),
                "gammas_deg": self.gammas_deg.tolist(), "radius": lst(self.radius),
                "radius_fixed": lst(self.radius_fixed),
                "margins": {"gammas_deg": self.margin_gammas_deg.tolist(),
                            "axes": list(AXES), "gain_margin": lst(self.gain_margin),
                            "phase_margin_deg": lst(self.phase_margin_deg),
                            "robust_worst_radius": lst(self.robust_worst_radius)}}


def schedule_record(schedule: GainSchedule, description: SpacecraftDescription,
                    gammas_deg: Sequence[float] | None = None,
                    margin_gammas_deg: Sequence[float] = (),
                    requirements: Requirements | None = None, *, robustness: bool = False
                    ) -> ScheduleRecord:
    """Radius of the scheduled and of the fixed design at every angle of ``gammas_deg``
    (default: every degree of the turn), margins per axis at ``margin_gammas_deg`` and, with
    ``robustness``, the 81-plant grid's worst radius there (0.25 s per angle)."""
    req = requirements or Requirements()
    gs = np.arange(360.0) if gammas_deg is None else np.asarray(gammas_deg, dtype=float)
    fixed, _ = design_mode(schedule.mode, description, req, analyse=False, loci=False)
    r_s = frozen_radii(description, schedule.controller_at, gs)
    r_f = frozen_radii(description, lambda g: fixed, gs)
    mg = np.asarray(margin_gammas_deg, dtype=float)
    gm = np.full((mg.size, 3), np.nan)
    pm = np.full((mg.size, 3), np.nan)
    rob = np.full(mg.size, np.nan)
    for k, g in enumerate(mg):
        gr = math.radians(float(g))
        model = assemble(description, gr)
        ctl = schedule.controller_at(gr)
        lm = loop_model(model, ctl)
        for i in range(3):
            m, _ = loop_margins(lm, i)
            gm[k, i], pm[k, i] = m.gain_margin, m.phase_margin_deg
        if robustness:
            rob[k] = robustness_grid(model, ctl, req).worst_radius
    return ScheduleRecord(schedule.mode, schedule.method, schedule.spacing_deg, gs, r_s, r_f,
                          mg, gm, pm, rob)


@dataclass(frozen=True, eq=False)
class ScheduledController:
    """A :class:`GainSchedule` as a closed-loop controller (the ``Controller`` protocol of
    :mod:`flexctl.loop.protocol`): at each cycle the controller at
    ``gamma(t) = angle0_rad + rate_rad_s t`` (one drive), then :class:`StateSpaceController`'s
    arithmetic with those matrices (state in, state out; rows independent).

    Parameters
    ----------
    schedule : GainSchedule
    angle0_rad : float
        Paddle angle at t = 0 [rad].
    rate_rad_s : float
        Paddle rate [rad/s].
    dtype : numpy dtype
        ``np.float64`` or ``np.float32`` (the matrices are interpolated in float64).
    update_deg : float
        The matrices are those at gamma rounded to a multiple of ``update_deg`` [deg]
        (default 0.01 deg: renewed every 2.4 s at one turn a day; the interpolated matrices
        change by 1e-3 of a node-to-node difference per update). Must divide the node spacing.
        The last result is memoised (a pure function of the rounded angle), so a cycle costs a
        lookup, not an interpolation.
    """

    schedule: GainSchedule
    angle0_rad: float
    rate_rad_s: float = 0.0
    dtype: Any = np.float64
    update_deg: float = 0.01
    row_independent: ClassVar[bool] = True
    _base: StateSpaceController = field(init=False, repr=False)
    _node_mats: tuple[tuple[Array, ...], ...] = field(init=False, repr=False)
    _bins: int = field(init=False, repr=False)
    _memo: dict[int, tuple[NDArray[Any], ...]] = field(init=False, repr=False,
                                                        default_factory=dict)

    def __post_init__(self) -> None:
        v.finite("schedule.angle0_rad", self.angle0_rad)
        v.finite("schedule.rate_rad_s", self.rate_rad_s)
        q = v.positive("schedule.update_deg", self.update_deg)
        bins = round(self.schedule.spacing_deg / q)
        sp = self.schedule.spacing_deg
        if bins < 1 or abs(bins * q - sp) > 1e-9 * sp:
            raise ParameterError("schedule.update_deg", self.update_deg,
                                 f"must divide the node spacing ({sp:g} deg)")
        object.__setattr__(self, "_bins", bins)
        object.__setattr__(self, "_base", StateSpaceController(self.schedule.controllers[0],
                                                               self.dtype))
        object.__setattr__(self, "_node_mats", tuple(runtime_matrices(c, np.float64)
                                                     for c in self.schedule.controllers))

    @classmethod
    def from_setup(cls, setup: Any, mode: str = "lqg", spacing_deg: float = 10.0,
                   dtype: Any = np.float64, method: str = "interpolate",
                   robust: bool = False) -> ScheduledController:
        """Design the schedule on the setup's description; gamma from its one drive's motion
        (:attr:`flexctl.loop.LoopSetup.drive_motion`, (angle [deg], rate [deg/day]));
        ``robust``: :func:`design_schedule`'s robust wheel nodes."""
        motion = setup.drive_motion
        if len(motion) != 1:
            raise ParameterError("drives", sorted(motion), "a paddle-angle schedule needs "
                                 "exactly one drive")
        (a0, rate), = motion.values()
        sched = design_schedule(mode, setup.description, spacing_deg, method=method,
                                robust=robust)
        return cls(sched, math.radians(a0), math.radians(rate) / 86400.0, dtype)

    @property
    def actuator(self) -> str:
        """``"thrusters"`` or ``"wheels"``."""
        return self._base.actuator

    def gamma_rad(self, t_s: float) -> float:
        """Paddle angle at ``t_s`` [rad]."""
        return self.angle0_rad + self.rate_rad_s * float(t_s)

    def gamma_used_rad(self, t_s: float) -> float:
        """The angle whose controller runs at ``t_s``: gamma rounded to ``update_deg`` [rad]."""
        return math.radians(self._bin(t_s) * self.update_deg)

    def _bin(self, t_s: float) -> int:
        return round(math.degrees(self.gamma_rad(t_s)) / self.update_deg)

    def matrices_at(self, t_s: float) -> tuple[NDArray[Any], ...]:
        """The runtime matrices (:func:`flexctl.control.controllers.runtime_matrices`) at
        ``t_s`` [s] (at :meth:`gamma_used_rad`)."""
        b = self._bin(t_s)
        hit = self._memo.get(b)
        if hit is not None:
            return hit
        n, bpn = self.schedule.n_nodes, self._bins
        if self.schedule.method == "switch":
            i = j = round(b / bpn) % n
            w = 0.0
        else:  # exact weights from the integer bin (w = 0 exactly at the nodes)
            i, r = divmod(b, bpn)
            i %= n
            j = (i + 1) % n
            w = r / bpn
        dt = np.dtype(self.dtype)
        a, c = self._node_mats[i], self._node_mats[j]
        if w == 0.0:
            out = tuple(np.ascontiguousarray(x, dtype=dt) for x in a)
        else:
            out = tuple(np.ascontiguousarray((1.0 - w) * x + w * y, dtype=dt)
                        for x, y in zip(a, c, strict=True))
        self._memo.clear()  # one slot: the angle moves on
        self._memo[b] = out
        return out

    def initial_state(self, n_runs: int) -> NDArray[Any]:
        """Zero state (as :meth:`StateSpaceController.initial_state`)."""
        return self._base.initial_state(n_runs)

    def step(self, state: NDArray[Any], meas: Measurements) -> tuple[Commands, NDArray[Any]]:
        """One cycle with the controller at this cycle's paddle angle."""
        return self._base.step_with(self.matrices_at(meas.t_s), state, meas)

    def step_one(self, state: NDArray[Any], m: MeasurementsOne
                 ) -> tuple[CommandOne, NDArray[Any]]:
        """:meth:`step` of one run, its measurements as floats: :meth:`step` itself on the
        one-row arrays of those floats (bit for bit its result; the loop then keeps the run on
        its float path, and a wrapper such as ``MomentumManager`` can use its own)."""
        cr = None if m.command_rate is None else np.array((m.command_rate,))
        cmds, new_state = self.step(state, Measurements.unchecked(
            m.t_s, np.array((m.attitude,)), np.array((m.rate,)), np.array((m.command,)),
            np.array((m.wheel_speed,)), cr, {}))
        field_ = "thruster_torque_nm" if self.actuator == "thrusters" else "wheel_torque_nm"
        tq = getattr(cmds, field_)
        return CommandOne(field_, tq.tolist()[0]), new_state


def scheduled_mode(mode: str, spacing_deg: float = 10.0) -> Any:
    """Factory ``factory(setup, dtype) -> ScheduledController`` of a scheduled ``mode`` (for a
    registry such as :data:`flexctl.control.modes.MODES`)."""
    def make(setup: Any, dtype: Any = np.float64) -> ScheduledController:
        return ScheduledController.from_setup(setup, mode, spacing_deg, dtype)

    make.__name__ = f"{mode}_scheduled_mode"
    return make
