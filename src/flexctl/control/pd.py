"""The PD baseline controller, and its gains tuned automatically from a description.

:class:`PDController` implements the loop's controller protocol
(:mod:`flexctl.loop.protocol`): ``T = -kp (theta - theta_cmd) - kd (rate - rate_cmd)`` per body
axis, sent to the thrusters or the wheels. It may run its arithmetic in single precision (the
on-board computer's, the source's next step 1): with ``dtype=np.float32`` its measurements are
rounded to float32 on entry and the command is computed in float32 and returned as float64.

:func:`pd_bandwidth` tunes the bandwidth from the description (see its docstring).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from flexctl import _validate as v
from flexctl.errors import ParameterError
from flexctl.loop.protocol import CommandOne, Commands, Measurements, MeasurementsOne

__all__ = ["PDController"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PDController:
    """Proportional-derivative attitude control about each body axis.

    ``T = -kp * (theta - theta_cmd) - kd * (rate - rate_cmd)`` per axis (``rate_cmd`` = 0 unless
    the measurements carry a command rate), sent to the thrusters or the wheels.

    Parameters
    ----------
    kp : tuple of 3 floats
        Proportional gains [N m / rad] (roll, pitch, yaw), >= 0.
    kd : tuple of 3 floats
        Derivative gains [N m s / rad], >= 0.
    actuator : {"thrusters", "wheels"}
    dtype : numpy dtype
        Arithmetic precision, ``np.float64`` (default) or ``np.float32``.
    """

    row_independent: ClassVar[bool] = True  # elementwise arithmetic (see flexctl.loop.protocol)
    kp: tuple[float, float, float]
    kd: tuple[float, float, float]
    actuator: str = "thrusters"
    dtype: Any = np.float64
    _kp: NDArray[Any] = field(init=False, repr=False, compare=False)
    _kd: NDArray[Any] = field(init=False, repr=False, compare=False)
    _kp_list: list[float] = field(init=False, repr=False, compare=False)
    _kd_list: list[float] = field(init=False, repr=False, compare=False)
    #: (float64 arithmetic, the command field) for :meth:`step_one`
    _one: tuple[bool, str] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("kp", "kd"):
            arr = v.matrix_shape(f"controller.{name}", getattr(self, name), (3,))
            if np.any(arr < 0):
                raise ParameterError(f"controller.{name}", arr.tolist(), "must be >= 0")
        v.one_of("controller.actuator", self.actuator, ("thrusters", "wheels"))
        if np.dtype(self.dtype) not in (np.dtype(np.float32), np.dtype(np.float64)):
            raise ParameterError("controller.dtype", str(self.dtype), "must be float32 or float64")
        dt = np.dtype(self.dtype)
        object.__setattr__(self, "_kp", np.asarray(self.kp, dtype=dt))
        object.__setattr__(self, "_kd", np.asarray(self.kd, dtype=dt))
        object.__setattr__(self, "_kp_list", self._kp.astype(np.float64).tolist())
        object.__setattr__(self, "_kd_list", self._kd.astype(np.float64).tolist())
        object.__setattr__(self, "_one", (dt == np.dtype(np.float64), self._field))

    @classmethod
    def from_bandwidth(
        cls, inertia_diag: FloatArray, bandwidth_rad_s: float = 0.04, damping: float = 0.7,
        actuator: str = "thrusters", dtype: Any = np.float64,
    ) -> PDController:
        """Gains for a rigid body: ``kp = I wn^2``, ``kd = 2 zeta wn I`` per axis.

        Parameters
        ----------
        inertia_diag : array_like, shape (3,)
            Principal inertias about roll, pitch, yaw [kg m^2].
        bandwidth_rad_s : float
            Natural frequency wn [rad/s] (default 0.04, well below the first flexible mode).
        damping : float
            Damping ratio zeta (default 0.7).
        """
        inertia = v.matrix_shape("controller.inertia", inertia_diag, (3,))
        wn = v.positive("controller.bandwidth_rad_s", bandwidth_rad_s)
        z = v.positive("controller.damping", damping)
        kp = tuple(float(x) for x in inertia * wn**2)
        kd = tuple(float(x) for x in 2.0 * z * wn * inertia)
        return cls(kp, kd, actuator, dtype)  # type: ignore[arg-type]

    def initial_state(self, n_runs: int) -> None:
        """The PD law has no state."""
        return None

    def step_one(self, state: None, m: MeasurementsOne) -> tuple[CommandOne, None]:
        """:meth:`step` of one run on Python floats (the same operations, bit for bit; float32
        arithmetic goes through :meth:`step`)."""
        f64, fld = self._one
        if not f64:
            cr = None if m.command_rate is None else np.array((m.command_rate,))
            cmds, _ = self.step(None, Measurements.unchecked(
                m.t_s, np.array((m.attitude,)), np.array((m.rate,)), np.array((m.command,)),
                np.array((m.wheel_speed,)), cr, {}))
            tq = cmds.thruster_torque_nm if self.actuator == "thrusters" else cmds.wheel_torque_nm
            assert tq is not None
            return CommandOne(self._field, tq.tolist()[0]), None
        att, cmd, rt = m.attitude, m.command, m.rate
        if m.command_rate is not None:
            rt = [r - c for r, c in zip(rt, m.command_rate, strict=True)]
        kpl, kdl = self._kp_list, self._kd_list
        return CommandOne(fld, [-(kpl[0] * (att[0] - cmd[0])) - kdl[0] * rt[0],
                                        -(kpl[1] * (att[1] - cmd[1])) - kdl[1] * rt[1],
                                        -(kpl[2] * (att[2] - cmd[2])) - kdl[2] * rt[2]]), None

    @property
    def _field(self) -> str:
        return "thruster_torque_nm" if self.actuator == "thrusters" else "wheel_torque_nm"

    def step(self, state: None, meas: Measurements) -> tuple[Commands, None]:
        """One cycle of the PD law (in ``dtype`` arithmetic)."""
        dt = self._kp.dtype
        kp, kd = self._kp, self._kd
        if dt == np.float64 and meas.attitude_rad.shape == (1, 3):
            # one run: the same operations in Python floats (bit for bit), fewer NumPy calls
            cr = meas.command_rate_rad_s
            one, _ = self.step_one(None, MeasurementsOne(
                meas.t_s, meas.attitude_rad[0].tolist(), meas.rate_rad_s[0].tolist(),
                meas.command_rad[0].tolist(), None if cr is None else cr[0].tolist(), []))
            return Commands(**{one.field: np.array((one.values,))}), None
        if dt == np.float64:  # no conversions (the same operations as below, fewer calls)
            err64 = np.subtract(meas.attitude_rad, meas.command_rad)
            rate64 = meas.rate_rad_s
            if meas.command_rate_rad_s is not None:
                rate64 = np.subtract(rate64, meas.command_rate_rad_s)
            torque64 = np.subtract(np.negative(np.multiply(kp, err64)), np.multiply(kd, rate64))
            if self.actuator == "thrusters":
                return Commands(thruster_torque_nm=torque64), None
            return Commands(wheel_torque_nm=torque64), None
        err = meas.attitude_rad.astype(dt) - meas.command_rad.astype(dt)
        rate = meas.rate_rad_s.astype(dt)
        if meas.command_rate_rad_s is not None:
            rate = rate - meas.command_rate_rad_s.astype(dt)
        torque = (-(kp * err) - kd * rate).astype(np.float64)
        if self.actuator == "thrusters":
            return Commands(thruster_torque_nm=torque), None
        return Commands(wheel_torque_nm=torque), None


#: Ratio of the first attitude-coupled elastic mode to the PD bandwidth.
MODE_RATIO = 15.0
#: Attitude step the PD must take within a share of the actuators' torque [rad] (0.1 deg) ...
STEP_RAD = 0.1 * np.pi / 180.0
#: ... that share: the proportional term of a step asks for at most half the torque (the rate
#: term and the flexible modes add to it; a wheel speed loop winds up when its DAC saturates).
AUTHORITY_SHARE = 0.5


def first_coupled_mode_rad_s(model: Any) -> float:
    """Lowest elastic mode of ``model`` that couples with the attitude [rad/s] (the modal
    table's "couples with" rule; inf when no mode does)."""
    from flexctl.spacecraft import modal_table

    table = modal_table(model)
    w = [2.0 * np.pi * m.frequency_hz for m in table.modes
         if m.frequency_hz > 0 and m.rotation_axes]
    return float(min(w)) if w else float("inf")


def actuator_torque_nm(desc: Any, actuator: str) -> NDArray[np.float64]:
    """The largest torque the actuator of description ``desc`` can hold about each body axis for
    a whole cycle [N m] (thrusters: the PWM's torque at full width per axis, or the thrusters'
    reach, :func:`thruster_axis_torque`; wheels: the body torque whose per-wheel share reaches
    the first wheel limit)."""
    if actuator == "thrusters":
        pwm = desc.thruster_pwm
        if desc.thruster_selection.rule == "axis_pairs" and pwm.torque_at_max_counts is not None:
            return np.asarray(pwm.torque_at_max_counts, dtype=float)
        return thruster_axis_torque(desc)
    wh = desc.wheels
    h = np.column_stack([w.axis for w in wh])
    limit = np.array([w.max_torque if w.max_torque is not None else (
        w.counts_limit * w.torque_per_count if w.has_speed_loop else np.inf) for w in wh])
    hp = np.linalg.pinv(h)
    per_wheel = np.abs(hp)  # wheel torque per unit body torque about each axis
    with np.errstate(divide="ignore"):
        return np.asarray(np.min(limit[:, None] / per_wheel, axis=0))


def pd_bandwidth(setup: Any, actuator: str) -> float:
    """The PD baseline's natural frequency for ``setup``'s spacecraft [rad/s].

    ``[control] pd_bandwidth_rad_s`` when the description gives it; else the automatic rule
    ``wn = min(w_1 / MODE_RATIO, min_axes sqrt(AUTHORITY_SHARE T_max,a / (I_aa STEP_RAD)))``:
    a decade and a half below the first attitude-coupled elastic mode w_1 of the full model (the
    PD with the one-cycle delay leaves the flexible modes their own damping there), and low
    enough that a 0.1 deg step asks for at most half the actuator's torque about any axis
    (``kp theta = I wn^2 theta <= T_max / 2``).
    """
    hints = setup.description.control
    if hints.pd_bandwidth_rad_s is not None:
        return float(hints.pd_bandwidth_rad_s)
    model = setup.plant0.model
    w1 = first_coupled_mode_rad_s(model)
    inertia = np.diag(model.inertia)
    tmax = actuator_torque_nm(setup.description, actuator)
    w_auth = float(np.min(np.sqrt(AUTHORITY_SHARE * tmax / (inertia * STEP_RAD))))
    wn = min(w1 / MODE_RATIO, w_auth)
    if not np.isfinite(wn) or wn <= 0.0:
        raise ParameterError("control.pd_bandwidth_rad_s", wn, "the automatic PD tuning found "
                             "no usable bandwidth; give [control] pd_bandwidth_rad_s")
    return float(wn)


def thruster_axis_torque(desc: Any) -> NDArray[np.float64]:
    """Largest pure torque about each body axis (the smaller of + and -) with every thruster on
    at most the whole cycle [N m]: ``max tau`` s.t. ``T w = tau e_a`` (and ``F w = 0`` with
    ``zero_net_force``), ``0 <= w <= 1`` (:func:`scipy.optimize.linprog`)."""
    from scipy.optimize import linprog

    from flexctl.spacecraft.equipment import thruster_matrices

    force, torque = thruster_matrices(desc.thrusters)
    n = torque.shape[1]
    zero_force = desc.thruster_selection.zero_net_force
    out = np.zeros(3)
    for a in range(3):
        best = np.inf
        for sign in (1.0, -1.0):
            # variables [w (n); tau]; maximise tau
            e = np.zeros((3, 1))
            e[a, 0] = -sign
            a_eq = np.hstack([torque, e])
            b_eq = np.zeros(3)
            if zero_force:
                a_eq = np.vstack([a_eq, np.hstack([force, np.zeros((3, 1))])])
                b_eq = np.zeros(6)
            c = np.zeros(n + 1)
            c[-1] = -1.0
            res = linprog(c, A_eq=a_eq, b_eq=b_eq, bounds=[(0.0, 1.0)] * n + [(0.0, None)],
                          method="highs")
            best = min(best, float(res.x[-1]) if res.status == 0 else 0.0)
        out[a] = best
    return out
