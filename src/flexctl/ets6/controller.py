"""Controller interface of the ETS-VI closed loop, and a PD baseline.

A controller is called once per control cycle (0.25 s) with the cycle's :class:`Measurements`
and its own state, and returns :class:`Commands` and its new state (state in, state out: nothing
is kept on the controller object, so one controller serves a batch of runs and can be replayed).

``Commands.thruster_torque_nm`` goes to the thruster PWM (torque -> counts, five rules);
``Commands.wheel_torque_nm`` goes to the wheels' momentum integrator and speed loop. Either may be
None (that actuator idles).

Controllers may run their arithmetic in single precision (the on-board computer's, the source's
next step 1): :class:`PDController` takes ``dtype=np.float32``; its measurements are rounded to
float32 on entry and the command is computed in float32 and returned as float64.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np
from numpy.typing import NDArray

from flexctl import _validate as v
from flexctl.errors import ParameterError

__all__ = ["Measurements", "Commands", "Controller", "PDController"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Measurements:
    """What the on-board software sees in one control cycle (batch of N runs).

    Attributes
    ----------
    t_s : float
        Time [s].
    attitude_rad : ndarray, shape (N, 3)
        Roll and yaw from the IRU, pitch from the pitch filter's estimate [rad].
    rate_rad_s : ndarray, shape (N, 3)
        Roll and yaw rates from the IRU, pitch rate estimate [rad/s].
    command_rad : ndarray, shape (N, 3)
        Attitude command [rad].
    pitch_sensor_rad, riga_rate_rad_s : ndarray, shape (N,)
        Raw Earth-sensor angle [rad] and RIGA rate [rad/s] (biased).
    pacc_m_s2 : ndarray, shape (N, 6)
        Paddle accelerometers [m/s^2].
    wheel_speed_rad_s : ndarray, shape (N, 4)
        Tachometer wheel speeds [rad/s].
    command_rate_rad_s : ndarray, shape (N, 3), or None
        Rate of the attitude command [rad/s] (the orbit rate on pitch when the pitch reference
        rotates); None: piecewise-constant commands (zero rate).
    """

    t_s: float
    attitude_rad: FloatArray
    rate_rad_s: FloatArray
    command_rad: FloatArray
    pitch_sensor_rad: FloatArray
    riga_rate_rad_s: FloatArray
    pacc_m_s2: FloatArray
    wheel_speed_rad_s: FloatArray
    command_rate_rad_s: FloatArray | None = None

    @classmethod
    def unchecked(cls, t_s: float, attitude_rad: FloatArray, rate_rad_s: FloatArray,
                  command_rad: FloatArray, pitch_sensor_rad: FloatArray,
                  riga_rate_rad_s: FloatArray, pacc_m_s2: FloatArray,
                  wheel_speed_rad_s: FloatArray,
                  command_rate_rad_s: FloatArray | None = None) -> Measurements:
        """The same record, built without the frozen dataclass's per-field ``__setattr__``
        (the closed loop builds one per cycle; the fields are as in the constructor)."""
        obj = object.__new__(cls)
        obj.__dict__.update(t_s=t_s, attitude_rad=attitude_rad, rate_rad_s=rate_rad_s,
                            command_rad=command_rad, pitch_sensor_rad=pitch_sensor_rad,
                            riga_rate_rad_s=riga_rate_rad_s, pacc_m_s2=pacc_m_s2,
                            wheel_speed_rad_s=wheel_speed_rad_s,
                            command_rate_rad_s=command_rate_rad_s)
        return obj


@dataclass(frozen=True, eq=False)
class Commands:
    """Controller output for one cycle.

    Attributes
    ----------
    thruster_torque_nm : ndarray, shape (N, 3), or None
        Body torque to realise with the thrusters [N m].
    wheel_torque_nm : ndarray, shape (N, 3), or None
        Body torque to realise with the wheels [N m].
    """

    thruster_torque_nm: FloatArray | None = None
    wheel_torque_nm: FloatArray | None = None


class Controller(Protocol):
    """The interface every ETS-VI controller implements.

    Its arithmetic must treat the runs of a batch (rows) independently. Batch-size invariance:
    the closed loop calls a controller on fixed blocks of rows (16, the last block padded with
    copies of the last run; one state per block from ``initial_state(16)``), so that a run's
    commands are bit-identical whatever the batch holds, even when the controller uses batched
    matrix products (BLAS ``gemm`` rounds differently with the number of rows). A controller
    whose rows' results never depend on the number of rows (elementwise arithmetic, or products
    through :func:`flexctl.sim.rowwise.matmul_rows`) may declare the optional class attribute
    ``row_independent = True``: it is then called once on the whole batch (cheaper).
    """

    def initial_state(self, n_runs: int) -> Any:
        """Controller state before the first cycle."""
        ...

    def step(self, state: Any, meas: Measurements) -> tuple[Commands, Any]:
        """One control cycle: (commands, new state)."""
        ...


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

    row_independent: ClassVar[bool] = True  # elementwise arithmetic (see Controller)
    kp: tuple[float, float, float]
    kd: tuple[float, float, float]
    actuator: str = "thrusters"
    dtype: Any = np.float64
    _kp: NDArray[Any] = field(init=False, repr=False, compare=False)
    _kd: NDArray[Any] = field(init=False, repr=False, compare=False)
    _kp_list: list[float] = field(init=False, repr=False, compare=False)
    _kd_list: list[float] = field(init=False, repr=False, compare=False)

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

    def step(self, state: None, meas: Measurements) -> tuple[Commands, None]:
        """One cycle of the PD law (in ``dtype`` arithmetic)."""
        dt = self._kp.dtype
        kp, kd = self._kp, self._kd
        if dt == np.float64 and meas.attitude_rad.shape == (1, 3):
            # one run: the same operations in Python floats (bit for bit), fewer NumPy calls
            att, cmd = meas.attitude_rad[0].tolist(), meas.command_rad[0].tolist()
            rt = meas.rate_rad_s[0].tolist()
            if meas.command_rate_rad_s is not None:
                rt = [r - c for r, c in zip(rt, meas.command_rate_rad_s[0].tolist(), strict=True)]
            kpl, kdl = self._kp_list, self._kd_list
            t1 = np.array(((-(kpl[0] * (att[0] - cmd[0])) - kdl[0] * rt[0],
                            -(kpl[1] * (att[1] - cmd[1])) - kdl[1] * rt[1],
                            -(kpl[2] * (att[2] - cmd[2])) - kdl[2] * rt[2]),))
            if self.actuator == "thrusters":
                return Commands(thruster_torque_nm=t1), None
            return Commands(wheel_torque_nm=t1), None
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
