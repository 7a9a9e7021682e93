"""Estimators: from the declared sensors' readings to the attitude and rate the controller gets.

An estimator is a frozen configuration (a strategy object) with one method,
``bind(layout) -> bound``, called once by :class:`flexctl.sensors.SensingStage` with the
:class:`~flexctl.sensors.layout.SensorLayout`; the bound object finds its inputs among the
channels, designs what it must (the Kalman gains) and then runs with its state passed in and out::

    bound.columns, bound.scales          # telemetry columns of its log, SI -> unit factors
    bound.scalar                         # has a single-run Python-float path (step_scalar)
    bound.needs_lists                    # step_scalar reads the true state as float lists
    state = bound.initial_state()
    state, attitude (N, 3), rate (N, 3), log = bound.step(
        state, k, t_s, vals (rows, N), attitude (N, 3), rate (N, 3), torque (N, 3) | None)
    state, attitude (3 floats), rate (3 floats), log = bound.step_scalar(
        state, k, t_s, vals (list of floats), a, r (float lists, reference frame) | None,
        attitude (3 floats), rate (3 floats), torque (3 floats) | None)

``attitude``/``rate`` in are the plant's true states; ``vals`` the channel readings of the cycle
(relative to the reference frame), channel ``i`` at row ``layout.position[i]``: an array of
shape (rows, N) (one contiguous row per channel; it may have more rows: the stage writes the
estimator's log after the channels), or a list of floats on the float path (one run); ``torque``
the commanded body torque of the previous cycle [N m] (None: zero). The returned attitude [rad]
and rate [rad/s] are in the plant's frame and read-only by convention; ``log`` holds the values
of ``columns`` [SI]: a tuple of (N,) arrays or one (N, len(columns)) array (``step``), a list of
floats (``step_scalar``). ``step_scalar`` is the one-run twin of ``step`` on Python floats
(lists in, lists out: the same numbers, bit for bit).

* :class:`IdealEstimator`: the true attitude and rate.
* :class:`PitchFilterEstimator`: ETS-VI's pitch filter (108)-(111) on an Earth sensor and a
  gyro, roll and yaw from a rate-integrating unit.
* :class:`KalmanEstimator`: a steady-state (periodic when sensors are slower) Kalman filter of
  the rigid attitude from every declared attitude sensor and gyro (:mod:`.kalman`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from flexctl import _validate as v
from flexctl.errors import ParameterError
from flexctl.sensors.kalman import KalmanDesign, lcm_of, periodic_kalman_gains, rigid_model
from flexctl.sensors.layout import SensorLayout
from flexctl.sensors.params import GyroParams
from flexctl.sensors.pitch_filter import (
    PitchFilterParams,
    _pitch_filter_step_scalar,
    pitch_filter_init,
    pitch_filter_step,
)
from flexctl.sim.rowwise import matmul_rows

__all__ = ["Estimator", "BoundEstimator", "IdealEstimator", "PitchFilterEstimator",
           "KalmanEstimator"]

FloatArray = NDArray[np.float64]
_DEG = 180.0 / np.pi
_AX = ("roll", "pitch", "yaw")


class BoundEstimator(Protocol):
    """An estimator bound to a sensor layout (module docstring)."""

    columns: tuple[str, ...]
    scales: tuple[float, ...]
    scalar: bool
    needs_lists: bool

    def initial_state(self) -> Any: ...

    def step(self, state: Any, k: int, t_s: float, vals: FloatArray, attitude: FloatArray,
             rate: FloatArray, torque: FloatArray | None) -> tuple[Any, FloatArray, FloatArray,
                                                                   Any]: ...

    def step_scalar(self, state: Any, k: int, t_s: float, vals: list[float],
                    a: list[float] | None, r: list[float] | None, attitude: list[float],
                    rate: list[float], torque: list[float] | None
                    ) -> tuple[Any, list[float], list[float], list[float]]: ...


class Estimator(Protocol):
    """An estimator configuration."""

    def bind(self, layout: SensorLayout) -> BoundEstimator: ...


# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class IdealEstimator:
    """The controller gets the plant's true attitude and rate (copies). A spacecraft without a
    sensors section uses it."""

    def bind(self, layout: SensorLayout) -> BoundEstimator:
        return _BoundIdeal()


class _BoundIdeal:
    columns: tuple[str, ...] = ()
    scales: tuple[float, ...] = ()
    scalar = True
    needs_lists = False

    def initial_state(self) -> Any:
        return None

    def step(self, state: Any, k: int, t_s: float, vals: FloatArray, attitude: FloatArray,
             rate: FloatArray, torque: FloatArray | None
             ) -> tuple[Any, FloatArray, FloatArray, tuple[FloatArray, ...]]:
        return None, attitude.copy(), rate.copy(), ()

    def step_scalar(self, state: Any, k: int, t_s: float, vals: list[float],
                    a: list[float] | None, r: list[float] | None, attitude: list[float],
                    rate: list[float], torque: list[float] | None
                    ) -> tuple[Any, list[float], list[float], list[float]]:
        return None, list(attitude), list(rate), []


# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PitchFilterEstimator:
    """ETS-VI's pitch attitude determination (108)-(111).

    Pitch from the filter on the Earth-sensor angle and the gyro rate (both about pitch); roll
    and yaw angle and rate from a rate-integrating unit (a gyro with ``attitude=True`` about roll
    and yaw), or the true values when ``roll_yaw_sensor`` is None. Initialised as the ETS-VI
    loop: the bias integrator at minus the rate sensor's declared bias (its steady state), the
    angle estimate at the first angle reading, the rate estimate at 0. With the orbit reference
    the filter runs relative to the orbit frame and its estimates are turned back into the plant
    frame (``+ orbit_rate * t`` on the angle, ``+ orbit_rate`` on the rate).

    Parameters
    ----------
    params : PitchFilterParams
        ``K1`` [1/s], ``K2`` [1/s^2], ``dt`` [s] (must equal the control period).
    angle_sensor : str
        Name of the sensor with a pitch angle output (ETS-VI: the Earth sensor).
    rate_sensor : str
        Name of the gyro with a pitch rate output (ETS-VI: the RIGA).
    roll_yaw_sensor : str or None
        Name of the rate-integrating gyro with roll and yaw angle and rate outputs (the IRU).
    path : str
        Key prefix of error messages.
    """

    params: PitchFilterParams = field(default_factory=PitchFilterParams)
    angle_sensor: str = field(default="pitch_sensor", kw_only=True)
    rate_sensor: str = field(default="riga", kw_only=True)
    roll_yaw_sensor: str | None = field(default="iru", kw_only=True)
    path: str = field(default="estimator", repr=False, compare=False, kw_only=True)

    def __post_init__(self) -> None:
        if not isinstance(self.params, PitchFilterParams):
            raise ParameterError(f"{self.path}.params", type(self.params).__name__,
                                 "must be a PitchFilterParams")

    def bind(self, layout: SensorLayout) -> BoundEstimator:
        return _BoundPitchFilter(self, layout)


class _BoundPitchFilter:
    columns: tuple[str, ...] = ("pitch_est_deg", "pitch_rate_est_deg_s")
    scales: tuple[float, ...] = (_DEG, _DEG)
    scalar = True

    def __init__(self, cfg: PitchFilterEstimator, layout: SensorLayout) -> None:
        p = cfg.path
        self.params = cfg.params
        if abs(cfg.params.dt - layout.control_period_s) > 1e-12 * layout.control_period_s:
            raise ParameterError(f"{p}.dt", cfg.params.dt,
                                 f"must equal the control period {layout.control_period_s:g} s")
        self.ia = layout.channel(cfg.angle_sensor, "angle", "pitch", f"{p}.angle_sensor")
        ir = layout.channel_index(cfg.rate_sensor, "rate", "pitch", f"{p}.rate_sensor")
        self.ir = layout.position[ir]
        # the bias integrator starts at minus the gyro's declared bias (ETS-VI: the orbit rate)
        self.x0 = -layout.channels[ir].bias
        self.n = layout.n_runs
        self.orbit_ref = layout.orbit_reference
        self.w_o = layout.orbit_rate_rad_s
        self.iru: tuple[int, int, int, int] | None = None
        if cfg.roll_yaw_sensor is not None:
            f = f"{p}.roll_yaw_sensor"
            s = layout.sensor(cfg.roll_yaw_sensor, f)
            if not (isinstance(s, GyroParams) and s.attitude):
                raise ParameterError(f, cfg.roll_yaw_sensor,
                                     "must be a gyro with attitude = true (an IRU)")
            self.iru = (layout.channel(s.name, "angle", "roll", f),
                        layout.channel(s.name, "angle", "yaw", f),
                        layout.channel(s.name, "rate", "roll", f),
                        layout.channel(s.name, "rate", "yaw", f))
        self.needs_lists = self.iru is None
        # roll and yaw in one assignment when the IRU's channels are in roll, yaw order
        self.ang_sl = _pair_slice(self.iru[0], self.iru[1]) if self.iru else None
        self.rate_sl = _pair_slice(self.iru[2], self.iru[3]) if self.iru else None

    def initial_state(self) -> Any:
        return None

    def step(self, state: Any, k: int, t_s: float, vals: FloatArray, attitude: FloatArray,
             rate: FloatArray, torque: FloatArray | None
             ) -> tuple[Any, FloatArray, FloatArray, tuple[FloatArray, ...]]:
        angle = vals[self.ia]
        gyro = vals[self.ir]
        if state is None:
            state = pitch_filter_init(angle, 0.0, self.x0)
        state = pitch_filter_step(state, angle, gyro, self.params)
        w_o = self.w_o
        est = state.angle + w_o * t_s if self.orbit_ref else state.angle
        rate_est = state.rate + w_o if self.orbit_ref else state.rate
        n = self.n
        att_m = np.empty((n, 3))
        rate_m = np.empty((n, 3))
        iru = self.iru
        if iru is None:
            att_m[:, 0::2] = attitude[:, 0::2]
            rate_m[:, 0::2] = rate[:, 0::2]
        elif self.ang_sl is not None and self.rate_sl is not None:
            att_m[:, 0::2] = vals[self.ang_sl].T
            rate_m[:, 0::2] = vals[self.rate_sl].T
        else:
            att_m[:, 0], att_m[:, 2] = vals[iru[0]], vals[iru[1]]
            rate_m[:, 0], rate_m[:, 2] = vals[iru[2]], vals[iru[3]]
        att_m[:, 1] = est
        rate_m[:, 1] = rate_est
        return state, att_m, rate_m, (est, rate_est)

    def step_scalar(self, state: Any, k: int, t_s: float, vals: list[float],
                    a: list[float] | None, r: list[float] | None, attitude: list[float],
                    rate: list[float], torque: list[float] | None
                    ) -> tuple[Any, list[float], list[float], list[float]]:
        angle = vals[self.ia]
        f = state if state is not None else (self.x0, 0.0, 0.0, angle)
        f = _pitch_filter_step_scalar(f, angle, vals[self.ir], self.params)
        if self.orbit_ref:
            w_o = self.w_o
            est, rate_est = f[3] + w_o * t_s, f[2] + w_o
        else:
            est, rate_est = f[3], f[2]
        iru = self.iru
        if iru is None:
            assert a is not None and r is not None
            return f, [a[0], est, a[2]], [r[0], rate_est, r[2]], [est, rate_est]
        return (f, [vals[iru[0]], est, vals[iru[1]]], [vals[iru[2]], rate_est, vals[iru[3]]],
                [est, rate_est])


def _pair_slice(i: int, j: int) -> slice | None:
    return slice(i, j + 1, j - i) if j > i else None


# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class KalmanEstimator:
    """Steady-state Kalman filter of the rigid attitude and rate (and optionally the gyro
    biases) from the declared attitude sensors and gyros (:mod:`flexctl.sensors.kalman`).

    Parameters
    ----------
    inertia : array_like, shape (3, 3)
        Rigid inertia ``J`` of the whole spacecraft [kg m^2] (symmetric positive definite): the
        model's input is ``J^-1 T`` with ``T`` the previous cycle's commanded body torque.
    accel_noise : float
        1-sigma of the white angular-acceleration process noise, piecewise constant over a
        control period [rad/s^2], > 0 (default 1e-6: unmodelled torques of ~0.01 N m on a
        10^4 kg m^2 spacecraft; the pitch filter's bandwidth on ETS-VI's sensors).
    estimate_bias : bool
        Add one bias state per gyro rate channel (random walk ``bias_walk``).
    bias_walk : float
        1-sigma bias random walk per control period [rad/s], > 0 when ``estimate_bias``
        (default 1e-8).
    initial_bias : str
        ``"declared"``: the bias states start at the gyros' declared biases; ``"zero"``: at 0.
    sensors : sequence of str, optional
        Names of the sensors to use (default every gyro, star tracker and Earth sensor;
        accelerometers measure the flexible motion, which the rigid model does not have).
    r_floor : float
        Floor of the measurement-noise 1-sigma [rad or rad/s], > 0 (default 1e-9), so that ideal
        channels keep the Riccati equation regular.
    path : str
        Key prefix of error messages.
    """

    inertia: Any
    accel_noise: float = field(default=1e-6, kw_only=True)
    estimate_bias: bool = field(default=False, kw_only=True)
    bias_walk: float = field(default=1e-8, kw_only=True)
    initial_bias: str = field(default="declared", kw_only=True)
    sensors: Sequence[str] | None = field(default=None, kw_only=True)
    r_floor: float = field(default=1e-9, kw_only=True)
    path: str = field(default="estimator", repr=False, compare=False, kw_only=True)

    def __post_init__(self) -> None:
        p = self.path
        j = v.symmetric_positive_definite(f"{p}.inertia", self.inertia)
        if j.shape != (3, 3):
            raise ParameterError(f"{p}.inertia", j.shape, "must be 3 x 3")
        j = 0.5 * (j + j.T)
        j.setflags(write=False)
        object.__setattr__(self, "inertia", j)
        object.__setattr__(self, "accel_noise", v.positive(f"{p}.accel_noise",
                                                           self.accel_noise))
        if not isinstance(self.estimate_bias, (bool, np.bool_)):
            raise ParameterError(f"{p}.estimate_bias", self.estimate_bias,
                                 "must be true or false")
        bw = v.nonnegative(f"{p}.bias_walk", self.bias_walk)
        if self.estimate_bias and bw == 0.0:
            raise ParameterError(f"{p}.bias_walk", self.bias_walk,
                                 "must be > 0 when the biases are estimated")
        object.__setattr__(self, "bias_walk", bw)
        v.one_of(f"{p}.initial_bias", self.initial_bias, ("declared", "zero"))
        if self.sensors is not None:
            if isinstance(self.sensors, str) or not all(isinstance(s, str) for s in self.sensors):
                raise ParameterError(f"{p}.sensors", self.sensors, "must be a list of names")
            object.__setattr__(self, "sensors", tuple(self.sensors))
        object.__setattr__(self, "r_floor", v.positive(f"{p}.r_floor", self.r_floor))

    def bind(self, layout: SensorLayout) -> BoundEstimator:
        return _BoundKalman(self, layout)

    def design(self, layout: SensorLayout) -> KalmanDesign:
        """The filter's gains and covariances for these sensors (what :meth:`bind` uses)."""
        return _BoundKalman(self, layout).design


class _BoundKalman:
    scalar = True  # step_scalar: float-list inputs, one-row products
    needs_lists = False

    def __init__(self, cfg: KalmanEstimator, layout: SensorLayout) -> None:
        p = cfg.path
        if cfg.sensors is not None:
            for name in cfg.sensors:
                s = layout.sensor(name, f"{p}.sensors")
                if s.kind == "accelerometer":
                    raise ParameterError(f"{p}.sensors", name, "must not be an accelerometer "
                                         "(the rigid model has no flexible motion)")
        # measurement rows in the order of their columns in vals (a slice when contiguous)
        idx = sorted(layout.channel_indices(cfg.sensors, ("rate", "angle")),
                     key=lambda i: layout.position[i])
        chans = [layout.channels[i] for i in idx]
        cols = [layout.position[i] for i in idx]
        rate_rows = [r for r, c in enumerate(chans) if c.quantity == "rate"]
        nb = len(rate_rows) if cfg.estimate_bias else 0
        dt = layout.control_period_s
        a, b, q = rigid_model(dt, nb, cfg.accel_noise, cfg.bias_walk)
        n, m = a.shape[0], len(chans)
        c = np.zeros((m, n))
        offs = np.zeros(m)
        bias0 = np.zeros(nb)
        names = [f"{x}_angle" for x in _AX] + [f"{x}_rate" for x in _AX]
        bias_cols: list[str] = []
        for row, ch in enumerate(chans):
            axis = np.asarray(ch.axis)
            if ch.quantity == "angle":
                c[row, 0:3] = axis
                offs[row] = ch.bias
            elif nb:
                jb = rate_rows.index(row)
                c[row, 3:6] = axis
                c[row, 6 + jb] = 1.0
                bias0[jb] = ch.bias if cfg.initial_bias == "declared" else 0.0
                tag = ch.name if _single(chans, ch.name) else f"{ch.name}_{ch.axis_name}"
                names.append(f"{tag}_bias")
                bias_cols.append(f"{tag}_bias_est_deg_s")
            else:
                c[row, 3:6] = axis
                offs[row] = ch.bias
        r = np.diag([max(ch.sigma**2 + ch.lsb**2 / 12.0, cfg.r_floor**2) for ch in chans]) \
            if m else np.zeros((0, 0))
        period = lcm_of([ch.period for ch in chans])
        fresh = np.array([[k % ch.period == 0 for ch in chans] for k in range(period)],
                         dtype=bool).reshape(period, m)
        self.design = periodic_kalman_gains(a, q, c, r, fresh, tuple(names), B=b, field=p)
        self.meas: Any = _as_slice(cols)
        if self.meas is None:
            self.meas = np.array(cols, dtype=np.intp)
        self.meas_list = [int(i) for i in cols]
        self.offs = offs
        self.c_t = np.ascontiguousarray(c.T)
        bj = b @ np.linalg.inv(cfg.inertia)  # input matrix of the torque: B J^-1
        # one product per cycle: x_k|k = [x_k-1|k-1, T_k-1, y_k, 1] @ G_j^T with
        # G_j = [(I - K_j C) A, (I - K_j C) B J^-1, K_j, -K_j offset] (the last column only
        # when some channel has an offset)
        self.g_t: list[FloatArray] = []
        self.has_offset = bool(np.any(offs))
        eye = np.eye(n)
        for kj in self.design.gains:
            ikc = eye - kj @ c
            blocks = [ikc @ a, ikc @ bj, kj]
            if self.has_offset:
                blocks.append(-(kj @ offs)[:, None])
            self.g_t.append(np.ascontiguousarray(np.hstack(blocks).T))
        self.period = period
        self.bias0 = bias0
        # first cycle: least-squares attitude and rate from the channels fresh at phase 0
        c0 = c[fresh[0]]
        self.init_rows = np.flatnonzero(fresh[0])
        self.init_pinv_t = np.ascontiguousarray(np.linalg.pinv(c0[:, 0:6]).T) if c0.size else \
            np.zeros((0, 6))
        self.init_bias_c = c0[:, 6:]
        self.k_t = [np.ascontiguousarray(g.T) for g in self.design.gains]
        self.n, self.nx, self.nb = layout.n_runs, n, nb
        self.zeros3 = np.zeros((self.n, 3))
        self.zeros3.setflags(write=False)
        self.ones1 = np.ones((self.n, 1))
        self.ones1.setflags(write=False)
        self.zero3_list = [0.0, 0.0, 0.0]
        self.tail = [1.0] if self.has_offset else []
        self.orbit_ref = layout.orbit_reference
        self.w_o = layout.orbit_rate_rad_s
        self.columns = tuple([f"{x}_est_deg" for x in _AX] + [f"{x}_rate_est_deg_s" for x in _AX]
                             + bias_cols)
        self.scales = (_DEG,) * len(self.columns)

    def initial_state(self) -> Any:
        return None

    def _first(self, y: FloatArray) -> FloatArray:
        """The first cycle: a-priori state by least squares on the fresh channels (biases at
        their prior), then the update of phase 0."""
        rows = self.init_rows
        x = np.zeros((self.n, self.nx))
        if rows.size:
            eff = y[:, rows] - self.offs[rows]
            if self.nb:
                eff = eff - self.init_bias_c @ self.bias0
            x[:, 0:6] = matmul_rows(eff, self.init_pinv_t)
        x[:, 6:] = self.bias0
        innov = (y - self.offs) - matmul_rows(x, self.c_t)
        return np.asarray(x + matmul_rows(innov, self.k_t[0]))

    def step(self, state: Any, k: int, t_s: float, vals: FloatArray, attitude: FloatArray,
             rate: FloatArray, torque: FloatArray | None
             ) -> tuple[Any, FloatArray, FloatArray, FloatArray]:
        y = vals[self.meas].T
        if state is None:
            post = self._first(y)
        else:
            tq = self.zeros3 if torque is None else torque
            z = np.concatenate((state, tq, y, self.ones1) if self.has_offset else
                               (state, tq, y), axis=1)
            post = matmul_rows(z, self.g_t[k % self.period])
        post.setflags(write=False)  # the state; the outputs below may be views of it
        est = post
        if self.orbit_ref:
            est = post.copy()
            est[:, 1] += self.w_o * t_s
            est[:, 4] += self.w_o
            est.setflags(write=False)
        return post, est[:, 0:3], est[:, 3:6], est

    def step_scalar(self, state: Any, k: int, t_s: float, vals: list[float],
                    a: list[float] | None, r: list[float] | None, attitude: list[float],
                    rate: list[float], torque: list[float] | None
                    ) -> tuple[Any, list[float], list[float], list[float]]:
        """:meth:`step` of one run with the inputs as float lists and the state a list: the
        same rows and the same one-row product, bit for bit."""
        meas = self.meas
        y = vals[meas] if isinstance(meas, slice) else [vals[i] for i in self.meas_list]
        if state is None:
            post = self._first(np.array((y,)))[0]
        else:
            tq = self.zero3_list if torque is None else torque
            # a 1-D row: the one-row product (the same gemv, the same bits as the batch's row),
            # without the nested list's conversion; ndarray.dot: the same BLAS call as matmul,
            # with less overhead (flexctl.control.controllers.StateSpaceController.step_one)
            post = np.array(state + tq + y + self.tail).dot(self.g_t[k % self.period])
        new_state = post.tolist()
        if not self.orbit_ref:
            return new_state, new_state[0:3], new_state[3:6], new_state
        est = list(new_state)
        est[1] += self.w_o * t_s
        est[4] += self.w_o
        return new_state, est[0:3], est[3:6], est

def _single(chans: Sequence[Any], name: str) -> bool:
    """True when gyro ``name`` has one rate channel among ``chans``."""
    return sum(1 for c in chans if c.name == name and c.quantity == "rate") == 1


def _as_slice(idx: Sequence[int]) -> slice | None:
    """``idx`` as a slice when it is a contiguous ascending run."""
    if not idx:
        return slice(0, 0)
    if list(idx) == list(range(idx[0], idx[-1] + 1)):
        return slice(idx[0], idx[-1] + 1)
    return None
