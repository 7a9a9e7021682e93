"""The controller protocol of the generic closed loop: what a controller sees and returns.

A controller is called once per control cycle with the cycle's :class:`Measurements` and its own
state, and returns :class:`Commands` and its new state (state in, state out: nothing is kept on
the controller object, so one controller serves a batch of runs and can be replayed)::

    class MyController:
        row_independent = True            # optional, see below

        def initial_state(self, n_runs: int) -> Any: ...
        def step(self, state, meas: Measurements) -> tuple[Commands, Any]: ...

Inputs (:class:`Measurements`, batch of N runs, SI units): the estimator's attitude and rate
(the description's ``[estimator]``: the true values for ``ideal``), the attitude command and its
rate, the measured wheel speeds, and every declared sensor's raw reading by name
(``meas.readings["star_tracker"]``, shape (N, k)). Outputs (:class:`Commands`, each optional):

* ``thruster_torque_nm`` (N, 3): body torque realised by the thrusters through the
  description's selection rule (``axis_pairs`` or the minimum-fuel ``min_fuel``) and PWM;
* ``wheel_torque_nm`` (N, 3): body torque realised by the wheels (distribution by the
  pseudo-inverse of the spin axes, speed loop when the wheels have one);
* ``thruster_on_time_s`` (N, n_thrusters): on-time of each thruster this cycle [s] (the PWM
  rules per thruster still apply: minimum and maximum width, even counts, carried residue);
* ``wheel_command_nm`` (N, n_wheels): torque command of each wheel [N m] (its motor torque for
  ideal wheels; the speed loop's input otherwise), sign: the torque the wheel exerts on the body
  along its spin axis.

Give at most one of the two thruster commands and of the two wheel commands. Every command is
checked at this boundary (shape, finite values, non-negative on-times): a bad one stops the run
with one line naming the controller and the field.

Batch-size invariance: the loop calls a controller on fixed blocks of 16 rows (the last block
padded with copies of the last run; one state per block), so a run's commands are bit-identical
whatever the batch holds even with batched matrix products. A controller whose rows never depend
on the number of rows (elementwise arithmetic, or products through
:func:`flexctl.sim.rowwise.matmul_rows`) may declare ``row_independent = True`` and is then
called once on the whole batch.

A single run is faster still when the controller also has ``step_one(state, m:
MeasurementsOne) -> (CommandOne, state)``: the same law on one run's values as Python floats
(lists), without arrays (:class:`flexctl.control.pd.PDController` and
:class:`flexctl.control.controllers.StateSpaceController` have it). It must give the same
numbers as ``step`` on that run, bit for bit; the loop calls it instead of ``step`` when the
batch holds one run, and checks its result like ``step``'s (the number of values and that they
are finite).

A controller whose one-run law sets several fields (a wrapper such as
:class:`flexctl.control.momentum.MomentumManager`, thrusters and wheels) may have
``step_one_commands(state, m: MeasurementsOne) -> (CommandsOne, state)`` instead: every field
as a list of floats or None, under the same rule (bit for bit ``step``'s numbers; checked like
``step``'s). The loop prefers it to ``step_one`` when the controller has both (a property
returning None: not available for this controller).

A user's own controller lives in a Python file and is loaded with
``--controller path/to/file.py:ClassName`` (:func:`load_controller_class`): the file is imported
as a module (never evaluated as text); the class is built with ``ClassName.from_setup(setup)``
when it has that classmethod (``setup``: :class:`flexctl.loop.LoopSetup`), else ``ClassName()``.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from flexctl.errors import ParameterError

__all__ = [
    "Measurements",
    "MeasurementsOne",
    "Commands",
    "CommandOne",
    "CommandsOne",
    "Controller",
    "COMMAND_FIELDS",
    "check_command",
    "load_controller_class",
]

FloatArray = NDArray[np.float64]
_EMPTY: Mapping[str, FloatArray] = {}


@dataclass(frozen=True, eq=False)
class Measurements:
    """What the on-board software sees in one control cycle (batch of N runs).

    Attributes
    ----------
    t_s : float
        Time [s].
    attitude_rad : ndarray, shape (N, 3)
        Attitude estimate (roll, pitch, yaw) [rad].
    rate_rad_s : ndarray, shape (N, 3)
        Body-rate estimate [rad/s].
    command_rad : ndarray, shape (N, 3)
        Attitude command [rad].
    wheel_speed_rad_s : ndarray, shape (N, n_wheels)
        Measured wheel speeds [rad/s] (tachometers, or the exact speed without one).
    command_rate_rad_s : ndarray, shape (N, 3), or None
        Rate of the attitude command [rad/s] (None: piecewise-constant commands).
    readings : flexctl.sensors.SensorReadings (or a mapping of str to ndarray)
        Raw reading of every declared sensor by name, ``readings["gyro"]`` (N, k): gyros
        [rad/s] (``readings.angle("iru")``: a rate-integrating unit's angles [rad]), star
        trackers and Earth sensors [rad], accelerometers [m/s^2];
        ``readings.fresh("star_tracker")`` is False while a slower sensor's reading is held;
        ``readings.accelerations`` (N, n_acc).
    """

    t_s: float
    attitude_rad: FloatArray
    rate_rad_s: FloatArray
    command_rad: FloatArray
    wheel_speed_rad_s: FloatArray
    command_rate_rad_s: FloatArray | None = None
    readings: Any = field(default_factory=dict)

    @classmethod
    def unchecked(cls, t_s: float, attitude_rad: FloatArray, rate_rad_s: FloatArray,
                  command_rad: FloatArray, wheel_speed_rad_s: FloatArray,
                  command_rate_rad_s: FloatArray | None, readings: Any) -> Measurements:
        """The same record, built without the frozen dataclass's per-field ``__setattr__``
        (the closed loop builds one per cycle; the fields are as in the constructor)."""
        obj = object.__new__(cls)
        obj.__dict__.update(t_s=t_s, attitude_rad=attitude_rad, rate_rad_s=rate_rad_s,
                            command_rad=command_rad, wheel_speed_rad_s=wheel_speed_rad_s,
                            command_rate_rad_s=command_rate_rad_s, readings=readings)
        return obj

    def rows(self, idx: NDArray[np.intp]) -> Measurements:
        """The measurements of the runs ``idx`` (a block of the batch)."""
        def take(a: FloatArray | None) -> Any:
            return None if a is None else np.take(a, idx, axis=0)
        r = self.readings
        readings = r.rows(idx) if hasattr(r, "rows") else {k: take(a) for k, a in r.items()}
        return Measurements.unchecked(
            self.t_s, take(self.attitude_rad), take(self.rate_rad_s), take(self.command_rad),
            take(self.wheel_speed_rad_s), take(self.command_rate_rad_s), readings)


class MeasurementsOne(NamedTuple):
    """One run's :class:`Measurements` as Python floats (for ``Controller.step_one``).

    Attributes
    ----------
    t_s : float
        Time [s].
    attitude : list of 3 floats
        Attitude estimate [rad].
    rate : list of 3 floats
        Body-rate estimate [rad/s].
    command : list of 3 floats
        Attitude command [rad].
    command_rate : list of 3 floats or None
        Rate of the attitude command [rad/s] (None: piecewise-constant commands).
    wheel_speed : list of floats
        Measured wheel speeds [rad/s], one per wheel.
    """

    t_s: float
    attitude: list[float]
    rate: list[float]
    command: list[float]
    command_rate: list[float] | None
    wheel_speed: list[float]


class CommandOne(NamedTuple):
    """One run's command from ``Controller.step_one``: the :class:`Commands` field it sets
    (one of :data:`COMMAND_FIELDS`) and its values (a list of floats: 3, or one per thruster /
    wheel)."""

    field: str
    values: list[float]


class CommandsOne(NamedTuple):
    """One run's commands from ``Controller.step_one_commands``: the :class:`Commands` fields
    as lists of floats (3, or one per thruster / wheel), None where not given."""

    thruster_torque_nm: list[float] | None = None
    wheel_torque_nm: list[float] | None = None
    thruster_on_time_s: list[float] | None = None
    wheel_command_nm: list[float] | None = None


#: Command fields and their second dimension: "3" or the thruster / wheel count.
COMMAND_FIELDS = ("thruster_torque_nm", "wheel_torque_nm", "thruster_on_time_s",
                  "wheel_command_nm")


@dataclass(frozen=True, eq=False)
class Commands:
    """Controller output for one cycle (see the module docstring); every field optional.

    Attributes
    ----------
    thruster_torque_nm : ndarray (N, 3) or None
        Body torque to realise with the thrusters [N m].
    wheel_torque_nm : ndarray (N, 3) or None
        Body torque to realise with the wheels [N m].
    thruster_on_time_s : ndarray (N, n_thrusters) or None
        On-time of each thruster this cycle [s], >= 0.
    wheel_command_nm : ndarray (N, n_wheels) or None
        Torque command of each wheel [N m] (on the body, along its spin axis).
    """

    thruster_torque_nm: FloatArray | None = None
    wheel_torque_nm: FloatArray | None = None
    thruster_on_time_s: FloatArray | None = None
    wheel_command_nm: FloatArray | None = None


class Controller(Protocol):
    """The interface every controller implements (see the module docstring)."""

    def initial_state(self, n_runs: int) -> Any:
        """Controller state before the first cycle."""
        ...

    def step(self, state: Any, meas: Measurements) -> tuple[Commands, Any]:
        """One control cycle: (commands, new state)."""
        ...


def check_command(name: str, value: Any, n: int, width: int, where: str = "controller"
                  ) -> FloatArray:
    """A controller's command as a finite float64 array broadcasting to (n, width), checked at
    the loop's boundary (the kernels behind it run unchecked). ``where`` names the controller
    in the message."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"{where}.{name}", type(value).__name__,
                             "must be an array of numbers") from None
    if arr.shape != (n, width):
        try:
            np.broadcast_shapes(arr.shape, (n, width))
        except ValueError:
            raise ParameterError(f"{where}.{name}", arr.shape,
                                 f"must broadcast to shape ({n}, {width})") from None
    total = sum(arr.ravel().tolist()) if arr.size <= 3 else np.add.reduce(arr, axis=None)
    if not math.isfinite(total):  # one reduction: NaN/inf shows
        raise ParameterError(f"{where}.{name}", "values", "must be finite")
    return arr


def load_controller_class(spec: str) -> type:
    """The class ``ClassName`` of ``path/to/file.py:ClassName``, importing the file as a module
    (the user's own code on their explicit request; nothing is evaluated as text)."""
    if not isinstance(spec, str) or ":" not in spec:
        raise ParameterError("--controller", spec, "must be path/to/file.py:ClassName")
    path_s, _, cls_name = spec.rpartition(":")
    path = Path(path_s)
    if path.suffix != ".py" or not path.is_file():
        raise ParameterError("--controller", spec, "must name an existing .py file")
    if not cls_name.isidentifier():
        raise ParameterError("--controller", cls_name, "must be a class name")
    mod_name = f"flexctl_user_controller_{abs(hash(str(path.resolve())))}"
    mspec = importlib.util.spec_from_file_location(mod_name, path)
    if mspec is None or mspec.loader is None:  # pragma: no cover - checked by is_file
        raise ParameterError("--controller", spec, "cannot be imported")
    module = importlib.util.module_from_spec(mspec)
    sys.modules[mod_name] = module
    try:
        mspec.loader.exec_module(module)
    except Exception as exc:  # the user's module failed to import: one line, with the cause
        sys.modules.pop(mod_name, None)
        raise ParameterError("--controller", str(path),
                             f"importing it raised {type(exc).__name__}: {exc}") from None
    cls = getattr(module, cls_name, None)
    if not isinstance(cls, type):
        raise ParameterError("--controller", cls_name, f"is not a class in {path}")
    for meth in ("initial_state", "step"):
        if not callable(getattr(cls, meth, None)):
            raise ParameterError("--controller", cls_name, f"must define {meth}() (see "
                                 "flexctl.loop.protocol)")
    return cls
