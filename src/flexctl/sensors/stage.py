"""The sensing stage of the generic closed loop: every declared sensor, then the estimator.

Called once per control cycle ``k`` (time ``t_s``) with the plant's true attitude and rate and
the accelerometers' true accelerations::

    stage = SensingStage(sensors, estimator, noise, n_runs=N, control_period_s=0.25,
                         orbit_reference=False, orbit_rate_rad_s=7.2921e-5)
    sensed = stage.sense(k, t_s, attitude (N, 3), rate (N, 3), accel (N, n_acc) | None,
                         torque_nm (N, 3) | None)
    sensed.attitude, sensed.rate      # (N, 3) [rad], [rad/s]: to the controller
    sensed.readings["riga"]           # (N, 1): the raw reading of every declared sensor
    sensed.log                        # the telemetry row(s), SI; columns stage.columns

Frames. With ``orbit_reference`` the reference (orbit) frame turns about the body pitch axis
at ``orbit_rate_rad_s`` in the plant's frame: every sensor sees the attitude and rate relative to
it (pitch ``- orbit_rate * t_s``, pitch rate ``- orbit_rate``), and the estimators return their
estimates in the plant's frame. A gyro reads the relative rate plus its declared bias; ETS-VI
declares the orbit rate as the RIGA's bias (its "orbit rate added to the RIGA output"), which is
then the rate of the orbit frame the gyro sees in both modes.

Noise: ``noise`` is the stack of the runs' up-front draws (:func:`flexctl.sensors.params.
draw_sensor_noise`), shape (N, n_cycles + 1, C); it is scaled once to the noise terms
``sigma * g`` [SI].

Paths. The sensors of a single run (N = 1) whose channels all have body axes (``+roll``,
``+pitch``, ``+yaw``) run in Python floats, and so does the estimator when it has a float path
(ideal, pitch filter); everything else runs on (N, .) arrays: elementwise operations and
:func:`flexctl.sim.rowwise.matmul_rows`, so each row of a batch equals the same run alone, bit for
bit, and the float path equals the array path (the same IEEE operations in the same order).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from flexctl import _validate as v
from flexctl.errors import ParameterError
from flexctl.sensors.estimators import BoundEstimator, Estimator, IdealEstimator
from flexctl.sensors.layout import SensorLayout
from flexctl.sensors.params import Channel, SensorParams, sensor_channels
from flexctl.sim.rowwise import matmul_rows

__all__ = ["SensingStage", "SensorReadings", "Sensed"]

FloatArray = NDArray[np.float64]
_SOURCES = ("attitude", "rate", "accel")


class SensorReadings(tuple):
    """The raw readings of every declared sensor in one cycle (read-only by convention).

    ``readings[name]`` is the sensor's main output, shape (N, k): a gyro's rates [rad/s], an
    Earth sensor's or star tracker's angles [rad], an accelerometer's acceleration (N, 1)
    [m/s^2]; :meth:`angle` gives a rate-integrating gyro's angles [rad]; :meth:`fresh` is False
    while a slower sensor's last reading is held; :attr:`accelerations` stacks every
    accelerometer, (N, n_acc), in declaration order. Built by the stage (a tuple of the cycle,
    its time, the channel values, the stage and the accelerations: cheap to make every cycle).
    """

    __slots__ = ()

    @property
    def k(self) -> int:
        """Control cycle."""
        return int(tuple.__getitem__(self, 0))

    @property
    def t_s(self) -> float:
        """Time [s]."""
        return float(tuple.__getitem__(self, 1))

    def _take(self, cols: Any) -> FloatArray:
        vals = tuple.__getitem__(self, 2)
        if isinstance(vals, list):
            if isinstance(cols, slice):
                return np.array((vals[cols],))
            return np.array(([vals[i] for i in cols],))
        return np.asarray(vals[cols].T)

    def _stage(self) -> SensingStage:
        st: SensingStage = tuple.__getitem__(self, 3)
        return st

    def __getitem__(self, name: str) -> FloatArray:  # type: ignore[override]
        main = self._stage()._main
        if not isinstance(name, str) or name not in main:
            raise ParameterError("readings", name, "must name a declared sensor ("
                                 + (", ".join(main) or "none declared") + ")")
        return self._take(main[name])

    def angle(self, name: str) -> FloatArray:
        """The angle outputs (N, k) [rad] of rate-integrating gyro ``name``."""
        cols = self._stage()._angle.get(name)
        if cols is None:
            raise ParameterError("readings", name, "must name a gyro with attitude = true")
        return self._take(cols)

    def fresh(self, name: str) -> bool:
        """True when sensor ``name`` was updated this cycle (False: its last reading held)."""
        st = self._stage()
        if name not in st._main:
            raise ParameterError("readings", name, "must name a declared sensor")
        p = st._period[name]
        k = self.k
        return p == 1 or k % p == 0 or k == st._k_first

    @property
    def names(self) -> tuple[str, ...]:
        """The sensors' names in declaration order."""
        return tuple(self._stage()._main)

    def rows(self, idx: Any) -> SensorReadings:
        """The readings of the runs ``idx`` (a block of the batch; the loop calls controllers
        that are not row-independent on fixed blocks of rows)."""
        k, t_s, vals, st, acc = tuple(self)
        arr = np.array(vals, dtype=float)[:, None] if isinstance(vals, list) else vals
        new_acc = None if acc is None else np.take(np.asarray(acc), idx, axis=0)
        out: SensorReadings = _tuple_new(SensorReadings, (k, t_s, np.take(arr, idx, axis=1),
                                                          st, new_acc))
        return out

    @property
    def accelerations(self) -> FloatArray:
        """Every accelerometer's reading, (N, n_acc) [m/s^2]."""
        acc = tuple.__getitem__(self, 4)
        if acc is not None:
            return np.asarray(acc)
        st = self._stage()
        if not st.n_acc:
            return np.zeros((st.n, 0))
        return self._take(st._acc_cols)


_tuple_new = tuple.__new__


class Sensed(NamedTuple):
    """Outputs of :meth:`SensingStage.sense` for one cycle.

    Attributes
    ----------
    attitude, rate : ndarray, shape (N, 3)
        Estimated attitude [rad] and rate [rad/s], plant frame: what the controller gets.
    readings : SensorReadings
    log : ndarray, shape (N, len(columns)), or list of floats (single-run float path)
        The telemetry values of ``stage.columns`` in SI; multiply by ``stage.scales`` for the
        columns' units. Assignable to a (N, n_columns) buffer row either way.
    """

    attitude: FloatArray
    rate: FloatArray
    readings: SensorReadings
    log: Any


@dataclass(frozen=True, eq=False)
class _Run:
    """Consecutive channels computed together (same source and the same operations)."""

    c0: int
    c1: int
    source: int  # index into _SOURCES
    take: Any  # column index, slice or index array into the source's columns; None: proj
    proj: FloatArray | None  # (3, w) axes, for non-body axes
    bias: Any  # float or (w, 1) array, or None
    noise: slice | None  # rows of the scaled noise
    lsb: Any  # float or (w, 1) array, or None
    period: int

    @property
    def width(self) -> int:
        return self.c1 - self.c0

    @property
    def row(self) -> Any:
        """The rows of vals: an int for one channel (1-D (N,) operands), else a slice."""
        return self.c0 if self.c1 - self.c0 == 1 else slice(self.c0, self.c1)

    @property
    def noise_rows(self) -> Any:
        assert self.noise is not None
        return self.noise.start if self.c1 - self.c0 == 1 else self.noise


class SensingStage:
    """Sensors and estimator of one batch of runs (module docstring).

    Parameters
    ----------
    sensors : sequence of GyroParams, StarTrackerParams, EarthSensorParams, AccelerometerParams
        In declaration order (the order of the channels, noise columns and telemetry).
    estimator : Estimator, optional
        Default :class:`IdealEstimator`.
    noise : array_like, shape (N, n_cycles + 1, C), or None
        The runs' standard-normal draws (:func:`draw_sensor_noise` per run, stacked); None or
        C = 0 when no channel is noisy.
    n_runs : int
        N.
    control_period_s : float
        [s] (the Kalman design's step; the pitch filter's dt must equal it).
    orbit_reference : bool
        The reference frame turns about pitch at ``orbit_rate_rad_s`` (module docstring).
    orbit_rate_rad_s : float
        [rad/s]

    Attributes
    ----------
    channels : tuple of Channel
        Declaration order.
    columns : tuple of str
        Telemetry columns of :attr:`Sensed.log`: the logged channels in declaration order,
        then the estimator's columns (e.g. ``pitch_est_deg``).
    scales : ndarray, shape (len(columns),)
        SI -> column unit (``180 / pi`` for deg and deg/s, 1 for m/s^2).
    layout : SensorLayout
    estimator : bound estimator
    float_path : bool
        The sensors of this stage run in Python floats (one run, body axes only).
    """

    def __init__(self, sensors: Sequence[SensorParams], estimator: Estimator | None = None,
                 noise: Any = None, *, n_runs: int, control_period_s: float,
                 orbit_reference: bool = False, orbit_rate_rad_s: float = 0.0) -> None:
        if isinstance(n_runs, bool) or not isinstance(n_runs, (int, np.integer)) or n_runs < 1:
            raise ParameterError("n_runs", n_runs, "must be an integer >= 1")
        n = int(n_runs)
        period = v.positive("control_period_s", control_period_s)
        if not isinstance(orbit_reference, (bool, np.bool_)):
            raise ParameterError("orbit_reference", orbit_reference, "must be true or false")
        self.sensors = tuple(sensors)
        chans = sensor_channels(self.sensors)
        self.channels = chans
        self.n = n
        self.orbit_ref = bool(orbit_reference)
        self.w_o = v.finite("orbit_rate_rad_s", orbit_rate_rad_s)
        pos = SensorLayout.order(chans)
        self.position = pos
        self.layout = SensorLayout(self.sensors, chans, n, period, self.orbit_ref, self.w_o, pos)
        est = IdealEstimator() if estimator is None else estimator
        if not callable(getattr(est, "bind", None)):
            raise ParameterError("estimator", type(est).__name__, "must have a bind(layout) "
                                 "method (IdealEstimator, PitchFilterEstimator, KalmanEstimator)")
        self.estimator: BoundEstimator = est.bind(self.layout)
        self.n_est = len(self.estimator.columns)
        nc = len(chans)
        self.n_ch = nc
        self.width = nc + self.n_est
        self.n_unlogged = sum(1 for c in chans if not c.log)
        self.columns = tuple(c.column for c in chans if c.log) + tuple(self.estimator.columns)
        if len(set(self.columns)) != len(self.columns):
            dup = [c for c in self.columns if self.columns.count(c) > 1][0]
            raise ParameterError("sensors", dup, "is a telemetry column of a sensor and of the "
                                 "estimator")
        self.scales = np.array([c.scale for c in chans if c.log] + list(self.estimator.scales))
        self.n_acc = sum(1 for c in chans if c.source == "accel")
        # channels in the order of their columns
        self._ordered = sorted(range(nc), key=lambda i: pos[i])
        self._noise = self._scaled_noise(noise)
        self._runs = self._make_runs()
        self._index_readings()
        self.float_path = n == 1 and all(c.source == "accel" or c.basis_index is not None
                                         for c in chans)
        self._est_scalar = bool(self.estimator.scalar)
        self._specs = self._scalar_specs() if self.float_path else []
        self._needs_state = any(c.source != "accel" for c in chans) or bool(
            getattr(self.estimator, "needs_lists", False))
        self._state: Any = self.estimator.initial_state()
        self._prev: Any = None
        self._k_first = -1

    # ---------------------------------------------------------------------------- set-up
    def _scaled_noise(self, noise: Any) -> Any:
        noisy = [i for i, c in enumerate(self.channels) if c.noisy]  # declaration order
        nc = len(noisy)
        self._noise_col = {i: j for j, i in enumerate(noisy)}
        if nc == 0:
            if noise is not None:
                g = np.asarray(noise)
                if g.size and (g.ndim != 3 or g.shape[2] != 0):
                    raise ParameterError("noise", g.shape, "must be None or have 0 channels: "
                                         "no declared channel is noisy")
            return None
        if noise is None:
            raise ParameterError("noise", None, f"must be given: {nc} noisy channel(s) "
                                 "(draw_sensor_noise)", show_value=False)
        g = np.asarray(noise, dtype=float)
        if g.ndim != 3 or g.shape[0] != self.n or g.shape[2] != nc or g.shape[1] < 1:
            raise ParameterError("noise", g.shape, f"must have shape ({self.n}, n_cycles + 1, "
                                 f"{nc})")
        if not np.isfinite(np.add.reduce(g, axis=None)):
            raise ParameterError("noise", "values", "must be finite")
        # the noise terms sigma * g of cycle k form one contiguous (C, N) block, its rows in
        # the order of the channels' rows in vals (noisy runs take row slices of it)
        order = sorted(noisy, key=lambda i: self.position[i])
        sig = np.array([self.channels[i].sigma for i in order])
        cols = [self._noise_col[i] for i in order]
        self._noise_col = {i: j for j, i in enumerate(order)}
        scaled = np.multiply(np.ascontiguousarray(g.transpose(1, 2, 0)[:, cols, :]),
                             sig[:, None])
        if self.n == 1:
            self._noise_lists = [scaled[:, j, 0].tolist() for j in range(nc)]
        return scaled

    def _make_runs(self) -> list[_Run]:
        chans = self.channels
        order = self._ordered
        runs: list[_Run] = []
        i = 0
        while i < len(order):
            key = _run_key(chans[order[i]])
            j = i + 1
            while j < len(order) and _run_key(chans[order[j]]) == key:
                j += 1
            group = [chans[c] for c in order[i:j]]
            src = _SOURCES.index(group[0].source)
            take: Any = None
            proj = None
            if src == 2:
                take = _as_index([c.accel_index for c in group])
            elif key[1]:
                take = _as_index([c.basis_index for c in group])  # type: ignore[misc]
            else:
                proj = np.ascontiguousarray(np.array([c.axis for c in group], dtype=float).T)
            if len(group) == 1 and take is not None:
                take = take.start  # a 1-D (N,) column
            bias = _vec([c.bias for c in group]) if key[3] else None
            noise = None
            if key[2]:
                n0 = self._noise_col[order[i]]
                noise = slice(n0, n0 + len(group))
            lsb = _vec([c.lsb for c in group]) if key[4] else None
            runs.append(_Run(i, j, src, take, proj, bias, noise, lsb, group[0].period))
            i = j
        return runs

    def _index_readings(self) -> None:
        main: dict[str, Any] = {}
        angle: dict[str, Any] = {}
        period: dict[str, int] = {}
        pos = self.position
        for s in self.sensors:
            idx = [i for i, c in enumerate(self.channels) if c.name == s.name]
            gyro_angle = [i for i in idx if self.channels[i].quantity == "angle"
                          and s.kind == "gyro"]
            main[s.name] = _as_index([pos[i] for i in idx if i not in gyro_angle])
            if gyro_angle:
                angle[s.name] = _as_index([pos[i] for i in gyro_angle])
            period[s.name] = s.period_cycles
        self._main = main
        self._angle = angle
        self._period = period
        acc = [i for i, c in enumerate(self.channels) if c.source == "accel"]
        self._acc_cols = _as_index([pos[i] for i in acc])
        # every accelerometer ideal: the loop's array is their reading
        self._acc_ideal = bool(acc) and all(
            not (self.channels[i].noisy or self.channels[i].bias or self.channels[i].lsb)
            and self.channels[i].period == 1 for i in acc)

    def _scalar_specs(self) -> list[tuple[Any, ...]]:
        """Per channel ``(source, index, bias, noise list, lsb, period)`` (0.0 / None: absent);
        runs of ideal channels as ``(source, slice, None, None, None, 0)`` copies (period 0)."""
        specs: list[tuple[Any, ...]] = []
        for run in self._runs:
            group = [self.channels[c] for c in self._ordered[run.c0:run.c1]]
            ideal = run.bias is None and run.noise is None and run.lsb is None and run.period == 1
            if ideal and isinstance(run.take, slice):
                specs.append((run.source, run.take, None, None, None, 0))
                continue
            if ideal and isinstance(run.take, int):
                specs.append((run.source, slice(run.take, run.take + 1), None, None, None, 0))
                continue
            for off, c in enumerate(group):
                idx = c.accel_index if run.source == 2 else c.basis_index
                nz = None
                if run.noise is not None:
                    nz = self._noise_lists[run.noise.start + off]
                specs.append((run.source, idx, c.bias if run.bias is not None else 0.0, nz,
                              c.lsb if run.lsb is not None else 0.0, c.period))
        return specs

    # ---------------------------------------------------------------------------- per cycle
    def sense(self, k: int, t_s: float, attitude: FloatArray, rate: FloatArray,
              accel: FloatArray | None = None, torque_nm: FloatArray | None = None) -> Sensed:
        """Sense cycle ``k`` at ``t_s`` [s] (module docstring).

        Parameters
        ----------
        k : int
            Control cycle, 0 ... n_cycles (the row of the noise draw).
        t_s : float
            ``k * control_period_s`` [s].
        attitude, rate : ndarray, shape (N, 3)
            The plant's true attitude [rad] and rate [rad/s] (finite float64; not checked
            here).
        accel : ndarray, shape (N, n_acc), optional
            True accelerations ``a = H z''`` of the accelerometers, in their declaration order
            [m/s^2]; required when accelerometers are declared.
        torque_nm : ndarray, shape (N, 3), optional
            Commanded body torque of the previous cycle [N m] (the Kalman filter's input);
            None: zero.
        """
        if self._k_first < 0:
            self._first_call(k, accel)
        if self._noise is not None and not 0 <= k < self._noise.shape[0]:
            raise ParameterError("k", k, f"must be a cycle 0 ... {self._noise.shape[0] - 1} "
                                 "of the noise draw")
        if not self.float_path:
            return self._sense_batch(k, t_s, attitude, rate, accel, torque_nm)
        att_m, rate_m, readings, log = self._sense_one(
            k, t_s, attitude.tolist()[0], rate.tolist()[0],
            accel.tolist()[0] if self.n_acc and accel is not None else None, accel,
            None if torque_nm is None else torque_nm.tolist()[0])
        att_arr, rate_arr = np.array((att_m,)), np.array((rate_m,))
        att_arr.setflags(write=False)  # the estimates are read-only (they may be state)
        rate_arr.setflags(write=False)
        return _tuple_new(Sensed, (att_arr, rate_arr, readings, log))

    def sense_one(self, k: int, t_s: float, attitude: list[float], rate: list[float],
                  accel: list[float] | None = None, accel_array: FloatArray | None = None,
                  torque_nm: list[float] | None = None
                  ) -> tuple[list[float], list[float], SensorReadings, list[float]]:
        """:meth:`sense` of a stage on the float path (:attr:`float_path`: one run) with its
        inputs and outputs as Python floats: the same numbers, without the arrays.

        Parameters
        ----------
        k, t_s : int, float
            As :meth:`sense`.
        attitude, rate : list of 3 floats
            True attitude [rad] and rate [rad/s] (plant frame).
        accel : list of floats, optional
            True accelerations of the accelerometers [m/s^2] (declaration order).
        accel_array : ndarray, shape (1, n_acc), optional
            The same as an array (what ``readings.accelerations`` returns for ideal
            accelerometers; built from ``accel`` when not given).
        torque_nm : list of 3 floats, optional
            Commanded body torque of the previous cycle [N m].

        Returns
        -------
        attitude, rate : list of 3 floats
            The estimates [rad], [rad/s] (plant frame).
        readings : SensorReadings
        log : list of floats
            The telemetry values of :attr:`columns` [SI].
        """
        if self._k_first < 0:
            self._first_call(k, None if accel is None else np.array((accel,)))
        if self._noise is not None and not 0 <= k < self._noise.shape[0]:
            raise ParameterError("k", k, f"must be a cycle 0 ... {self._noise.shape[0] - 1} "
                                 "of the noise draw")
        if not self.float_path:
            raise ParameterError("sense_one", self.n, "needs a stage on the float path (one run, "
                                 "body axes)")
        if accel is not None and accel_array is None and self._acc_ideal:
            accel_array = np.array((accel,))
        return self._sense_one(k, t_s, attitude, rate, accel, accel_array, torque_nm)

    def _sense_one(self, k: int, t_s: float, attitude: list[float], rate: list[float],
                   accel: list[float] | None, accel_array: Any, torque_nm: list[float] | None
                   ) -> tuple[list[float], list[float], SensorReadings, list[float]]:
        # the float path (inlined: a single run's cycle costs a few microseconds)
        a = r = None
        if self._needs_state:
            if self.orbit_ref:  # relative to the turning reference frame
                w_o = self.w_o
                a = [attitude[0], attitude[1] - w_o * t_s, attitude[2]]
                r = [rate[0], rate[1] - w_o, rate[2]]
            else:
                a, r = attitude, rate
        srcs = (a, r, accel if self.n_acc else None)
        vals: list[float] = []
        append = vals.append
        prev = self._prev
        copysign = math.copysign
        for src, i, b, nz, lsb, p in self._specs:
            if p != 1:
                if not p:  # ideal run: a copy
                    vals += srcs[src][i]  # type: ignore[index]
                    continue
                if k % p and prev is not None:
                    append(prev[len(vals)])  # held (stale)
                    continue
            x = srcs[src][i]  # type: ignore[index]
            if b:
                x = x + b
            if nz is not None:
                x = x + nz[k]
            if lsb:  # _quantize_scalar(x, lsb), inline
                q = x / lsb
                rq = round(q)
                x = rq * lsb if rq else copysign(0.0, q) * lsb
            append(x)
        self._prev = vals
        acc_ro = accel_array if self._acc_ideal else None
        readings: SensorReadings = _tuple_new(SensorReadings, (k, t_s, vals, self, acc_ro))
        if self._est_scalar:
            self._state, att_m, rate_m, est_log = self.estimator.step_scalar(
                self._state, k, t_s, vals, a, r, attitude, rate, torque_nm)
            return att_m, rate_m, readings, vals[self.n_unlogged:] + est_log
        out = np.empty((self.width, 1))
        out[:self.n_ch, 0] = vals
        att_arr = np.array((attitude,))
        rate_arr = np.array((rate,))
        sensed = self._estimate(k, t_s, out, att_arr, rate_arr,
                                None if torque_nm is None else np.array((torque_nm,)), acc_ro)
        return (sensed.attitude.tolist()[0], sensed.rate.tolist()[0], sensed.readings,
                sensed.log.tolist()[0])

    def sense_one_unchecked(self, k: int, t_s: float, attitude: list[float], rate: list[float],
                            accel: list[float] | None, accel_array: Any,
                            torque_nm: list[float] | None
                            ) -> tuple[list[float], list[float], SensorReadings, list[float]]:
        """:meth:`sense_one` without its checks (of the first call's shapes, of ``k`` in the
        noise draw, of the float path): for a loop that made its first call through
        :meth:`sense_one`, keeps ``k`` within the draw and passes ``accel_array`` with
        ``accel``."""
        return self._sense_one(k, t_s, attitude, rate, accel, accel_array, torque_nm)

    def _first_call(self, k: int, accel: FloatArray | None) -> None:
        self._k_first = k
        if self.n_acc and (accel is None or np.shape(accel) != (self.n, self.n_acc)):
            raise ParameterError("accel", None if accel is None else np.shape(accel),
                                 f"must have shape ({self.n}, {self.n_acc})")

    def _sense_batch(self, k: int, t_s: float, attitude: FloatArray, rate: FloatArray,
                     accel: FloatArray | None, torque: FloatArray | None) -> Sensed:
        att_ref, rate_ref = attitude, rate
        if self.orbit_ref:
            w_o = self.w_o
            att_ref = attitude.copy()
            att_ref[:, 1] = attitude[:, 1] - w_o * t_s
            rate_ref = rate.copy()
            rate_ref[:, 1] = rate[:, 1] - w_o
        srcs = (att_ref, rate_ref, accel)
        out = np.empty((self.width, self.n))  # one row per channel (then the estimator's)
        prev = self._prev
        noise_k = self._noise[k] if self._noise is not None else None
        add, div, mul, rint = np.add, np.divide, np.multiply, np.rint
        for run in self._runs:
            o = out[run.row]
            if run.period != 1 and k % run.period and prev is not None:
                o[...] = prev[run.row]  # held (stale)
                continue
            src = srcs[run.source]
            assert src is not None
            if run.proj is None:
                x = src[:, run.take]
            else:
                x = matmul_rows(src, run.proj)
                if run.width == 1:
                    x = x[:, 0]
            if run.width != 1:
                x = x.T
            if run.bias is None and run.noise is None and run.lsb is None:
                o[...] = x
                continue
            if run.bias is not None:
                x = add(x, run.bias, out=o)
            if run.noise is not None:
                assert noise_k is not None
                x = add(x, noise_k[run.noise_rows], out=o)
            if run.lsb is not None:
                mul(rint(div(x, run.lsb, out=o), out=o), run.lsb, out=o)
            elif x is not o:
                o[...] = x
        self._prev = out
        return self._estimate(k, t_s, out, attitude, rate, torque,
                              accel if self._acc_ideal else None)

    def _estimate(self, k: int, t_s: float, out: FloatArray, attitude: FloatArray,
                  rate: FloatArray, torque: FloatArray | None, acc: Any) -> Sensed:
        self._state, att_m, rate_m, est_log = self.estimator.step(
            self._state, k, t_s, out, attitude, rate, torque)
        nc = self.n_ch
        if isinstance(est_log, np.ndarray):
            out[nc:] = est_log.T
        else:
            for j, val in enumerate(est_log):
                out[nc + j] = val
        return _tuple_new(Sensed, (att_m, rate_m, _tuple_new(
            SensorReadings, (k, t_s, out, self, acc)), out[self.n_unlogged:].T))

def _run_key(c: Channel) -> tuple[Any, ...]:
    """Consecutive channels with the same key are computed by the same operations in one run
    (and logged alike, so that a run is one block of columns)."""
    return (c.source, c.source == "accel" or c.basis_index is not None, c.noisy, c.bias != 0.0,
            c.lsb > 0.0, c.period, c.log)


def _as_index(idx: Sequence[int]) -> Any:
    """A slice for an arithmetic progression (views, no copies), else an index array."""
    idx = list(idx)
    if not idx:
        return slice(0, 0)
    if len(idx) == 1:
        return slice(idx[0], idx[0] + 1)
    step = idx[1] - idx[0]
    if step > 0 and all(b - a == step for a, b in zip(idx, idx[1:], strict=False)):
        return slice(idx[0], idx[-1] + 1, step)
    return np.array(idx, dtype=np.intp)


def _vec(values: Sequence[float]) -> Any:
    """A float when all equal (the same IEEE operation as the per-element array), else a
    (w, 1) column (one value per row of a run)."""
    if all(x == values[0] for x in values):
        return float(values[0])
    return np.array(values, dtype=float)[:, None]
