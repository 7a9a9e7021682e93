"""Momentum management: unloading the reaction wheels with the thrusters.

Environmental torques (solar pressure, gravity gradient; :mod:`flexctl.environment`) have a
non-zero mean, so the wheels of a wheel mode store momentum without bound. :class:`MomentumManager`
wraps any wheel-mode controller (the ``Controller`` protocol of :mod:`flexctl.loop.protocol`) and
unloads it, per body axis with hysteresis:

* stored momentum, body frame, from the measured wheel speeds: ``h = J H^w w`` [N m s]
  (``H^w``: spin axes, ``J``: wheel inertia; the tachometers' cycle-average speed);
* axis ``i`` starts unloading when ``|h_i| > threshold_nms`` and stops when ``|h_i| <
  release_nms`` (the release level must exceed a cycle's change, ``unload_torque_nm x`` the
  period, so that it is not jumped over);
* while unloading, the thrusters are commanded ``T_u,i = -sign(h_i) unload_torque_nm_i``
  (``thruster_torque_nm``: the description's thruster selection and the PWM rules apply — the
  minimum pulse, even counts, the signed residue; a command below the minimum pulse is realised
  as sparser pulses with the same mean);
* with ``feedforward`` the wheels are commanded the inner controller's torque minus ``T_u``, so
  the net body torque stays the inner command (``T_w + T_u = T_c``) while the wheels' momentum
  changes by ``dh/dt = -T_w = T_u - T_c``: it runs down at ``unload_torque_nm``. Without it the
  attitude loop sees the thruster torque as a disturbance and the wheels absorb it (the same
  momentum change, with an attitude transient).

Choices where the spec is silent (ETS-VI has no momentum management in the source): per-axis
hysteresis (the PWM is per axis); defaults ``threshold 2.0 N m s``, ``release 0.5 N m s`` per
axis (with all three axes at the threshold the worst wheel turns at ~1 500 rpm, 43 % of its
3 500 rpm limit: ``|w_j| <= (3/4) 0.577 sum_i |h_i| / J``), unload torque 0.05 N m per axis
(below the thrusters' minimum pulse of 0.18 / 0.144 N m, so unloading fires sparse minimum
pulses rather than continuous ones, and well below the wheels' 0.28 N m single-axis torque so
the feedforward does not saturate the speed loop's DAC).

Scenario keys (:func:`parse_momentum_management`, a self-contained parser for the reader that
hooks it in)::

    [momentum_management]
    threshold_nms = 2.0            # or [roll, pitch, yaw] [N m s]
    release_nms = 0.5              # < threshold [N m s]
    unload_torque_nm = 0.05        # or [roll, pitch, yaw] [N m], > 0
    feedforward = true
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexctl import _validate as v
from flexctl.errors import ParameterError
from flexctl.loop.protocol import (
    Commands,
    CommandsOne,
    Controller,
    Measurements,
    MeasurementsOne,
)
from flexctl.sim.rowwise import matmul_rows

__all__ = ["MomentumManagement", "MomentumManager", "parse_momentum_management",
           "stored_momentum"]

Array = NDArray[np.float64]
_KEYS = ("threshold_nms", "release_nms", "unload_torque_nm", "feedforward")


def _per_axis(field_name: str, value: Any) -> Array:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    arr = v.matrix_shape(field_name, arr, (3,))
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ParameterError(field_name, arr.tolist(), "must be finite and > 0")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class MomentumManagement:
    """Unloading rules (module docstring); per axis roll, pitch, yaw.

    Parameters
    ----------
    threshold_nms : float or (3,)
        Stored momentum that starts unloading an axis [N m s], > 0.
    release_nms : float or (3,)
        Stored momentum below which unloading stops [N m s], 0 < release < threshold.
    unload_torque_nm : float or (3,)
        Thruster torque magnitude while unloading [N m], > 0.
    feedforward : bool
        Take the unloading torque off the wheels' command.
    """

    threshold_nms: Any = 2.0
    release_nms: Any = 0.5
    unload_torque_nm: Any = 0.05
    feedforward: bool = True

    def __post_init__(self) -> None:
        thr = _per_axis("momentum_management.threshold_nms", self.threshold_nms)
        rel = _per_axis("momentum_management.release_nms", self.release_nms)
        if np.any(rel >= thr):
            raise ParameterError("momentum_management.release_nms", rel.tolist(),
                                 f"must be below threshold_nms ({thr.tolist()})")
        object.__setattr__(self, "threshold_nms", thr)
        object.__setattr__(self, "release_nms", rel)
        object.__setattr__(self, "unload_torque_nm",
                           _per_axis("momentum_management.unload_torque_nm",
                                     self.unload_torque_nm))
        if not isinstance(self.feedforward, bool):
            raise ParameterError("momentum_management.feedforward", self.feedforward,
                                 "must be true or false")


def parse_momentum_management(table: Mapping[str, Any]) -> MomentumManagement:
    """``[momentum_management]`` (every key optional, defaults of :class:`MomentumManagement`)."""
    for key in table:
        if key not in _KEYS:
            raise ParameterError(f"momentum_management.{key}", table[key],
                                 "is not a known key (allowed: " + ", ".join(_KEYS) + ")")
    return MomentumManagement(**dict(table))


def stored_momentum(speeds_rad_s: Array, spin_axes: Array, inertia_kg_m2: float | Array
                    ) -> Array:
    """Body-frame wheel momentum ``J H^w w`` [N m s], shape (N, 3), from speeds (N, n_wheels)
    [rad/s] and unit spin axes (3, n_wheels)."""
    h_wheels = np.asarray(speeds_rad_s, dtype=float) * np.asarray(inertia_kg_m2, dtype=float)
    return np.asarray(matmul_rows(h_wheels, np.ascontiguousarray(np.asarray(spin_axes).T)))


@dataclass(frozen=True, eq=False)
class MomentumManager:
    """A wheel-mode controller with thruster unloading (module docstring).

    State: ``(inner state, unloading flags (N, 3) bool)``. The inner controller must command
    ``wheel_torque_nm``; the manager adds ``thruster_torque_nm``.

    Parameters
    ----------
    inner : Controller
    rules : MomentumManagement
    spin_axes : ndarray (3, n_wheels)
        Unit spin axes ``H^w`` in the body frame.
    wheel_inertia : float or ndarray (n_wheels,)
        ``J`` [kg m^2], one for all wheels or one per wheel.
    """

    inner: Controller
    rules: MomentumManagement = field(default_factory=MomentumManagement)
    spin_axes: Array = field(default_factory=lambda: np.zeros((3, 0)))
    wheel_inertia: float | Array = 0.0
    _h_operands: tuple[Array, Array] = field(init=False, repr=False)
    _rule_lists: tuple[list[float], list[float], list[float]] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        axes = np.asarray(self.spin_axes, dtype=float)
        if axes.ndim != 2 or axes.shape[0] != 3 or axes.shape[1] == 0:
            raise ParameterError("momentum_management.spin_axes", list(axes.shape),
                                 "must be (3, n_wheels) with at least one wheel")
        object.__setattr__(self, "spin_axes", axes)
        j = v.finite_array("momentum_management.wheel_inertia", self.wheel_inertia)
        if j.ndim > 1 or (j.ndim == 1 and j.size != axes.shape[1]) or not np.all(j > 0):
            raise ParameterError("momentum_management.wheel_inertia", j.tolist(),
                                 f"must be > 0, one value or one per wheel ({axes.shape[1]})")
        object.__setattr__(self, "wheel_inertia", float(j) if j.ndim == 0 else j)
        # stored_momentum's operands, made once for step_one_commands (the same arrays)
        object.__setattr__(self, "_h_operands", (
            np.asarray(self.wheel_inertia, dtype=float), np.ascontiguousarray(axes.T)))
        r = self.rules  # and the rules as floats (_rules_one)
        object.__setattr__(self, "_rule_lists", (r.threshold_nms.tolist(), r.release_nms.tolist(),
                                                 r.unload_torque_nm.tolist()))

    @property
    def row_independent(self) -> bool:
        """As the inner controller (the manager's arithmetic is per row)."""
        return bool(getattr(self.inner, "row_independent", False))

    @classmethod
    def from_setup(cls, setup: Any, inner: Controller,
                   rules: MomentumManagement | None = None) -> MomentumManager:
        """Spin axes and wheel inertia from the setup's wheels (:class:`flexctl.loop.LoopSetup`);
        the setup must have thrusters too."""
        if setup.wheels is None:
            raise ParameterError("momentum_management", "wheels", "needs reaction wheels")
        if not setup.description.thrusters:
            raise ParameterError("momentum_management", "thrusters",
                                 "needs thrusters to unload the wheels")
        return cls(inner, rules or MomentumManagement(), np.asarray(setup.wheels.distribution),
                   np.asarray(setup.wheels.inertia, dtype=float))

    def initial_state(self, n_runs: int) -> tuple[Any, NDArray[np.bool_]]:
        """The inner controller's initial state and no axis unloading."""
        return self.inner.initial_state(n_runs), np.zeros((int(n_runs), 3), dtype=bool)

    def step(self, state: tuple[Any, NDArray[np.bool_]], meas: Measurements
             ) -> tuple[Commands, tuple[Any, NDArray[np.bool_]]]:
        """One cycle: the inner controller, then the unloading rules on the measured momentum."""
        inner_state, active = state
        cmds, inner_new = self.inner.step(inner_state, meas)
        if cmds.wheel_torque_nm is None:
            raise ParameterError("momentum_management.inner", type(self.inner).__name__,
                                 "must command wheel_torque_nm")
        r = self.rules
        h = stored_momentum(meas.wheel_speed_rad_s, self.spin_axes, self.wheel_inertia)
        if h.shape[0] == 1:  # one run: the same rules on its floats
            now, unload_l = self._rules_one(h.tolist()[0], active.tolist()[0])
            active, unload = np.array((now,), dtype=bool), np.array((unload_l,))
        else:
            mag = np.abs(h)
            # hysteresis: start above the threshold, keep going until below the release level
            active = (mag > r.threshold_nms) | (active & (mag >= r.release_nms))
            unload = np.where(active, -np.sign(h) * r.unload_torque_nm, 0.0)
        wheel = cmds.wheel_torque_nm - unload if r.feedforward else cmds.wheel_torque_nm
        thr = unload if cmds.thruster_torque_nm is None else cmds.thruster_torque_nm + unload
        return Commands(thruster_torque_nm=thr, wheel_torque_nm=wheel), (inner_new, active)

    @property
    def step_one_commands(self) -> Any:
        """:meth:`step` of one run on Python floats (``(state, m: MeasurementsOne) ->
        (CommandsOne, state)``, the same operations, bit for bit) when the inner controller has
        ``step_one``; else None (the loop then calls :meth:`step`)."""
        inner_one = getattr(self.inner, "step_one", None)
        if inner_one is None:
            return None

        def step_one_commands(state: tuple[Any, Any], m: MeasurementsOne
                              ) -> tuple[CommandsOne, tuple[Any, list[bool]]]:
            inner_state, active = state
            cmd, inner_new = inner_one(inner_state, m)
            if cmd.field != "wheel_torque_nm":
                raise ParameterError("momentum_management.inner", type(self.inner).__name__,
                                     "must command wheel_torque_nm")
            j, axes_t = self._h_operands  # stored_momentum of the one row
            h = (np.array((m.wheel_speed,)) * j @ axes_t).tolist()[0]
            now, unload = self._rules_one(h, active if type(active) is list
                                          else active.tolist()[0])
            wheel = list(cmd.values)
            if self.rules.feedforward:
                wheel = [w - u for w, u in zip(wheel, unload, strict=True)]
            return (CommandsOne(thruster_torque_nm=unload, wheel_torque_nm=wheel),
                    (inner_new, now))

        return step_one_commands

    def _rules_one(self, hs: list[float], was: list[bool]) -> tuple[list[bool], list[float]]:
        """The unloading rules on one run's floats: the axes unloading now and the thrusters'
        unloading torque (``-sign(h) u`` is ``-u`` or ``u``, ``h`` being non-zero on an active
        axis)."""
        thr_l, rel_l, u_l = self._rule_lists
        now = [abs(hi) > t or (a and abs(hi) >= rl)
               for hi, t, rl, a in zip(hs, thr_l, rel_l, was, strict=True)]
        return now, [(-u if hi > 0.0 else u) if on else 0.0
                     for hi, u, on in zip(hs, u_l, now, strict=True)]
