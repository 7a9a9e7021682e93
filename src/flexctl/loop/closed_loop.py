"""The generic closed-loop simulator (the ETS-VI source's section 7 flow, for any description),
on :func:`flexctl.sim.simulate`.

Per control cycle, at ``t_k = k * 0.25 s`` (every rate an integer number of clock ticks):

1. sample the sensors from the plant state (:mod:`flexctl.loop.sensing`; ETS-VI: IRU roll/yaw,
   Earth sensor and RIGA pitch with noise drawn up front from the run's seed, LSB quantisation,
   orbit-rate bias), the accelerometers from the model accelerations ``z''`` (the input's left
   limit at ``t_k``), the tachometers from the wheels' exact rotation over the cycle just ended;
2. the estimator (ETS-VI: the pitch filter (108)-(111));
3. control law (:class:`flexctl.loop.protocol.Controller`);
4. actuator commands: thruster torque -> PWM counts by the description's selection rule
   (ETS-VI: one pair per axis, the five rules with a signed residue per axis); wheel torque ->
   momentum integrator, speed loop, quantisation -> motor torque;
5. integrate the dynamics over the cycle: the thruster pulses ``[0, counts)`` ms and the wheels'
   reaction torque, piecewise constant between the wheels' exact friction / stiction / speed-limit
   events (found by :func:`flexctl.actuators.wheels.wheel_segment`; their times enter the input
   profile as fractional ticks, not rounded), plus disturbance torques, all as one
   :class:`flexctl.sim.InputProfile`;
6. log (:class:`flexctl.loop.telemetry.Telemetry`, columns named after the description's
   parts).

The wheel speeds are states of the loop, advanced exactly by the wheel kernel; their reaction on
the body enters the plant as the body-torque input, so body + paddle + wheel angular momentum is
conserved to rounding by the exact integrator (see the tests).

A batch of N runs (``seeds``) shares one propagation per cycle (leading axis N); each run draws
its thruster dispersion and sensor noise from its own seed, so run ``i`` of a batch equals a
single run with ``seeds[i]`` -- bit for bit: every product over a row is computed for that row
alone (:func:`flexctl.sim.rowwise.matmul_rows`, no batched BLAS ``gemm`` whose rounding changes
with N), the propagators sum each row's pulses in its one-run order, and a controller not
declared ``row_independent`` is called on fixed blocks of ``_CTL_BLOCK`` rows (see
:mod:`flexctl.loop.protocol`).

Fast paths are keyed on the description's shapes and rules, never on its identity. A single run
(N = 1) carries its per-cycle values as Python floats: every stage of the cycle has a one-run
form chosen when the loop is set up (sensing ``SensingStage.sense_one``, the controller's
``step_one`` when it has one, the thrusters' rules, the wheels' float twins of their kernels for
a cycle without a wheel event, the input profile, the telemetry row), each the same IEEE
operations in the same order as the array form, so the two give the same bits (the golden and
batch = alone tests). Idle wheels at rest and cycles without any input skip the wheel kernels
and the profile assembly. A single run on a fixed plant with the exact superposing propagator
takes the fused path (:func:`_run_one`): its own cycle loop instead of ``simulate``'s, the stages'
common cases inline (:meth:`_Loop.cycle_one`) and a cycle whose only input is the thrusters'
pulses or the wheels' one torque piece propagated from them as floats, without an InputProfile
(the same operations: tested against the general path). For ETS-VI every run is bit-identical to
the ETS-VI-specific loop of flexctl 0.1 (tested against its telemetry digests).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from flexctl.actuators.selection import AxisPairSelection, per_thruster_pwm
from flexctl.actuators.thrusters import (
    _pwm_step_unchecked,
    draw_thrust_forces,
    unit_torque_matrix,
)
from flexctl.actuators.wheels import (
    WheelSegment,
    _control_one,
    _segment_events_one,
    _segment_one,
    _tacho_one,
    angle_increment,
    body_torque_segments,
    measure_speed,
    wheel_control_step,
    wheel_segment,
)
from flexctl.errors import ModelRangeError, ParameterError
from flexctl.loop.protocol import (
    COMMAND_FIELDS,
    Commands,
    CommandsOne,
    Controller,
    Measurements,
    MeasurementsOne,
    check_command,
)
from flexctl.loop.setup import LoopSetup
from flexctl.loop.telemetry import Telemetry, TelemetryLayout
from flexctl.sim import Exact, InputProfile, SimState, simulate
from flexctl.sim.integrators import ExactPropagator, Integrator
from flexctl.sim.rowwise import matmul_rows
from flexctl.sim.varying import VaryingExactPropagator

__all__ = ["run_closed_loop", "telemetry_layout", "MAX_ATTITUDE_DEG", "MAX_RATE_DEG_S"]

FloatArray = NDArray[np.float64]
_CTL_BLOCK = 16  # rows per controller call for controllers not declared row-independent
_CHUNK = 64  # telemetry rows buffered by the loop between writes into the Telemetry arrays
#: The range of the small-angle linear model: |attitude| relative to the reference frame [deg]
#: (its first neglected term, 1 - cos, is 1.5 % at 10 deg) ...
MAX_ATTITUDE_DEG = 10.0
#: ... and |body rate| relative to it [deg/s] (the neglected gyroscopic torque omega x I omega
#: of ETS-VI at 1 deg/s is ~5 N m, four times the thrusters' authority).
MAX_RATE_DEG_S = 1.0


def _readonly(arr: NDArray[Any]) -> NDArray[Any]:
    arr.setflags(write=False)
    return arr


def _sensing_order(stage: Any) -> NDArray[np.intp]:
    """Telemetry order of the stage's log columns: the estimator's first, then the sensors'
    (the order of flexctl 0.1's ETS-VI columns: pitch_est, pitch_rate_est, pitch_sensor, ...)."""
    n = len(stage.columns)
    n_est = stage.n_est
    return np.r_[n - n_est: n, 0: n - n_est].astype(np.intp)


def telemetry_layout(setup: LoopSetup, stage: Any) -> TelemetryLayout:
    """The telemetry columns of a run of ``setup`` with the sensing stage ``stage``."""
    w = setup.wheels
    order = _sensing_order(stage)
    return TelemetryLayout(
        dof_names=tuple(setup.plant0.model.dof_names), thrusters=setup.thruster_names,
        wheels=setup.wheel_names, tachometers=w is not None and w.has_tachometer,
        sensing=tuple(stage.columns[i] for i in order),
        sensing_scale=tuple(float(stage.scales[i]) for i in order))


class _Loop:
    """Per-cycle logic of the closed loop. Its fields are the loop's state between cycles.

    :meth:`cycle` runs the stages in order; each stage has a batch form (arrays with the run
    axis first) and a one-run form (Python floats: lists, None for "zero / nothing"), bound in
    ``__init__``. Between the stages a value is a row in the form of the path.
    """

    def __init__(self, setup: LoopSetup, controller: Controller, seeds: Sequence[int],
                 sensing: Any, tel: Telemetry) -> None:
        sc = setup.scenario
        self.setup = setup
        self.controller = controller
        self.tel = tel
        self.ep = setup.plant0
        n = len(seeds)
        self.n = n
        nt, nw = setup.n_thrusters, setup.n_wheels
        self.nt, self.nw = nt, nw
        self.thrust_cols = _readonly(np.arange(nt))
        self.torque_cols = _readonly(np.arange(nt, nt + 3))
        self.n_inputs = nt + 3
        self.clock = setup.clock
        self.tick_s = self.clock.tick_s
        self.period_ticks = self.clock.period_ticks("scenario.control_period_s",
                                                    sc.control_period_s)
        self.period_s = sc.control_period_s
        self.count_ticks = self.clock.period_ticks("thruster_pwm.count_ms", setup.count_s)
        self.sensing = sensing
        # per-run random draws (each run from its own seed)
        forces = []
        for seed in seeds:
            g_thr = np.random.default_rng(np.random.SeedSequence(int(seed)).spawn(2)[0])
            forces.append(draw_thrust_forces(setup.thrusters, g_thr) if setup.thrusters
                          is not None else np.zeros(0))
        self.forces = np.stack(forces)  # (N, n_thr)
        self.residue = np.zeros((n, 3))  # axis_pairs: signed residue per axis [counts]
        self.fired_total = np.zeros((n, 6), dtype=np.int64)
        self.selection = setup.selection
        # min_fuel and direct on-times: non-negative residue per thruster [counts]
        self.residue_thr = np.zeros((n, nt))
        self.residue_thr1: list[float] = [0.0] * nt
        self.unit_torque = None if setup.thrusters is None else (
            unit_torque_matrix(setup.thrusters) * setup.thrusters.nominal_forces)
        self.wheel_speed = np.tile(np.asarray(setup.initial_wheel_speed_rpm, dtype=float)
                                   * math.pi / 30.0, (n, 1))
        wp = setup.wheels
        self.momentum_cmd = self.wheel_speed * (wp.inertia if wp is not None else 0.0)
        self.tacho_phase = np.zeros((n, nw))
        self.angle_inc = np.zeros((n, nw))
        self.pending_seg: Any = None
        self.command: FloatArray | None = None
        self.command1: list[float] = []
        # (W, 3) [N m s / rad/s]
        self.wheel_h = wp.momentum_matrix if wp is not None else np.zeros((0, 3))
        self.fine_step: int | None = None
        self.u_end: FloatArray | None = None  # the input at the end of the last cycle (None: 0)
        # a controller not declared row-independent is called on fixed blocks of _CTL_BLOCK rows
        # (the last padded with copies of the last run), one state per block: every call has
        # the same shapes whatever N is, so a run's commands do not depend on the batch
        self.ctl_rowwise = bool(getattr(controller, "row_independent", False))
        if self.ctl_rowwise:
            self.cstate = controller.initial_state(n)
        else:
            n_blocks = -(-n // _CTL_BLOCK)
            self.cstate = [controller.initial_state(_CTL_BLOCK) for _ in range(n_blocks)]
            self.ctl_pad = np.minimum(np.arange(n_blocks * _CTL_BLOCK), n - 1)
        self.ctl_name = getattr(controller, "name", None) or type(controller).__name__
        self.widths = {"thruster_torque_nm": 3, "wheel_torque_nm": 3,
                       "thruster_on_time_s": nt, "wheel_command_nm": nw}
        self.dist = [d.window() for d in sc.disturbances]
        self.cmd_table = sc.commands.table(self.clock.seconds(
            np.arange(sc.n_cycles + 1, dtype=np.int64) * self.period_ticks))
        w_o = setup.description.orbit.rate_rad_s
        if sc.pitch_orbit_reference:
            t = np.arange(sc.n_cycles + 1) * self.period_s
            self.cmd_table[:, 1] += w_o * t
        self.cmd_rate: FloatArray | None = None
        self.cmd_rate1: list[float] | None = None
        if sc.pitch_orbit_reference:
            self.cmd_rate = np.tile([0.0, w_o, 0.0], (n, 1))
            self.cmd_rate1 = [0.0, w_o, 0.0]
        self.cmd_new = np.concatenate(
            [[True], np.any(np.diff(self.cmd_table, axis=0) != 0.0, axis=1)]).tolist()
        # per-scenario constants of the hot loop (shared, read-only)
        self.wheels_zero = not (self.wheel_speed.any() or self.momentum_cmd.any())
        self.zeros_w = _readonly(np.zeros((n, nw)))
        self.pulses0 = _readonly(np.zeros((n, nw), dtype=np.int64))
        self.zeros3 = _readonly(np.zeros((n, 3)))
        self.u0 = _readonly(np.zeros((n, self.n_inputs)))
        self.start_t = _readonly(np.zeros((n, nt)))
        empty = _readonly(np.zeros((n, 0)))  # no pulse: the profile of a cycle without firing
        self.prof_zero = InputProfile.unchecked(self.period_ticks, self.u0,
                                                _readonly(np.zeros(0, dtype=np.int64)), empty,
                                                empty, empty)
        pwm = setup.pwm
        self.axis_order = setup.axis_order
        # axis_pairs: the per-axis PWM's counts are in +roll, -roll, ..., -yaw order; the
        # thrusters' order is the description's (identity for ETS-VI: no reordering)
        self.reorder = None if self.axis_order is None or np.array_equal(
            self.axis_order, np.arange(6)) else np.argsort(self.axis_order)
        self.axis_sel: AxisPairSelection | None = None
        if pwm is not None and setup.thruster_rule == "axis_pairs":
            self.counts_per_nm = pwm.counts_per_nm
            self.min_counts = float(max(pwm.min_counts, 1))  # as _pwm_step_unchecked
            self.counts_per_nm1: list[float] = np.broadcast_to(self.counts_per_nm, (3,)).tolist()
            order = [int(i) for i in self.axis_order]
            # the same rules on one run's floats, the counts placed on the description's units
            self.axis_sel = AxisPairSelection(pwm, plus=tuple(order[0::2]),
                                              minus=tuple(order[1::2]), n_thrusters=nt)
        self.fixed_plant = not sc.drives_move
        # the continuous time-varying plant (setup.varying): its per-cycle outputs (PACC maps,
        # momentum rows, spin momentum, the environment's torque bias) from this propagator
        self.vprop: Any = None
        #: the varying plant's outputs over the run's cycles, by output name (see _vout)
        self.vtracks: dict[str, Any] = {}
        if setup.varying is not None:
            self.vprop = Exact().prepare(setup.varying, self.clock)
        self._init_environment(setup)
        self.tachometers = wp is not None and wp.has_tachometer
        self.att_lim = math.radians(MAX_ATTITUDE_DEG)
        self.rate_lim = math.radians(MAX_RATE_DEG_S)
        self.ref_rate = np.array([0.0, w_o, 0.0]) if sc.pitch_orbit_reference else None
        # telemetry rows, buffered and written _CHUNK at a time by Telemetry.record (one call
        # for many rows: the per-row cost of its array assembly is paid once per chunk)
        ns = setup.plant0.plant.n_states
        n_sense = len(sensing.columns)
        order_s = _sensing_order(sensing)
        self.sense_order = None if np.array_equal(order_s, np.arange(n_sense)) else order_s
        self.sense_scale = np.asarray(sensing.scales, dtype=float)[order_s]
        self.n_acc = len(setup.description.accelerometers)
        self.prev_torque: Any = None  # the body torque commanded last cycle (None: none)
        self.buf_k0 = 0
        self.buf_n = 0
        self.buf_x = np.zeros((_CHUNK, n, ns))
        self.buf_torque = np.zeros((_CHUNK, n, 3))
        self.buf_counts = np.zeros((_CHUNK, n, nt), dtype=np.int64)
        self.buf_wheel = np.zeros((_CHUNK, n, nw))
        self.buf_pulses = np.zeros((_CHUNK, n, nw), dtype=np.int64)
        self.buf_sense = np.zeros((_CHUNK, n, n_sense))
        self.buf_mom = np.zeros((_CHUNK, n, 3))
        # the stages of the path: one run in Python floats, or the batch on arrays
        self.one = n == 1
        if self.one:
            self._init_one()
        else:
            self._value = self._value_batch
            self._sense, self._wheels_finish, self._wheels_measure = (
                self._sense_batch, self._wheels_finish_batch, self._wheels_measure_batch)
            self._control, self._thrusters, self._wheels = (
                self._control_batch, self._thrusters_batch, self._wheels_batch)
            self._log, self._input = self._log_batch, self._input_batch

    def _init_environment(self, setup: LoopSetup) -> None:
        """The environment's body torque over each cycle (:meth:`_env_torque`): the solar
        pressure at the cycles' midpoints (one vectorised call), the constant torque of a
        fixed plant or the varying plant's ``torque_bias``, and the wheels' ``-omega_r x h_w``
        in the Earth-pointing frame."""
        env = setup.environment
        self.env_on = env is not None
        self.env_srp: FloatArray | None = None
        self.env_wheel_n = 0.0
        if env is None:
            return
        n_cyc = setup.scenario.n_cycles
        if env.srp:
            self.env_srp = setup.srp_torque((np.arange(n_cyc + 1) + 0.5) * self.period_s)
        if env.orbit_frame and self.nw:
            self.env_wheel_n = env.orbit.rate_rad_s

    def _env_torque(self, k: int, t_s: float) -> FloatArray:
        """The environment's body torque over cycle ``k`` [N m], (N, 3), at its midpoint."""
        t_mid = t_s + 0.5 * self.period_s
        if self.vprop is not None:
            tq = self._vout("torque_bias", 1, k, t_mid)
        else:
            tq = self.setup.torque_bias
        if self.env_srp is not None:
            tq = tq + self.env_srp[k]  # a new array: one run takes it as its row
            out = tq.reshape(1, 3) if self.n == 1 else np.tile(tq, (self.n, 1))
        else:
            out = np.tile(tq, (self.n, 1))
        if self.env_wheel_n and not self.wheels_zero:
            # -omega_r x h_w with omega_r = (0, -n, 0): (n h_3, 0, -n h_1)
            nn = self.env_wheel_n
            if self.one:  # the same float operations on the row
                h1 = (np.array((self.speed1,)) @ self.wheel_h).tolist()[0]
                o = out.tolist()[0]
                return np.array(((o[0] + nn * h1[2], o[1], o[2] - nn * h1[0]),))
            h = matmul_rows(self.wheel_speed, self.wheel_h)
            out[:, 0] += nn * h[:, 2]
            out[:, 2] -= nn * h[:, 0]
        return out

    def _with_env(self, prof: InputProfile, tq: FloatArray, apply: bool) -> InputProfile:
        """The cycle's input ``prof`` with the environment's torque ``tq`` (N, 3) held over
        the whole cycle (in ``u0``; also in the input at the cycle's end)."""
        nt = self.nt  # the torque columns: nt, nt + 1, nt + 2 (the last three)
        u0 = np.array(prof.u0, dtype=float)
        u0[:, nt:] += tq
        if apply:
            if self.u_end is None:
                env_u = np.zeros((self.n, self.n_inputs))
                env_u[:, nt:] = tq
            else:  # u_end + [0, tq] (+ 0.0: the sum's zeros)
                env_u = self.u_end + 0.0
                env_u[:, nt:] += tq
            self.u_end = env_u
        return InputProfile.unchecked(prof.length, u0, prof.cols, prof.amp, prof.start,
                                      prof.stop)

    def _vout(self, name: str, kind: int, k: int, t_s: float) -> FloatArray:
        """The varying plant's output ``name`` at ``t_s``, the instant of cycle ``k`` of kind
        ``kind`` (0: its start ``k T`` in ticks, 1: its midpoint, 2: ``k * period_s``; one kind
        per name), from an :class:`flexctl.sim.varying.OutputTrack` over the run's cycles (a
        chunk of cycles evaluated at once, the same values as ``vprop.output``); another
        instant directly."""
        tracks = self.vtracks
        tr = tracks.get(name)
        if tr is not None and tr.lo <= k < tr.hi:  # at_time's common case inline
            r = k - tr.lo
            if tr.tlist[r] == t_s:
                return tr.rows[r]
        if tr is None:
            kk = np.arange(self.setup.scenario.n_cycles + 1, dtype=np.int64)
            times = ((kk * self.period_ticks).astype(float) * self.tick_s if kind < 2
                     else kk * self.period_s)
            if kind == 1:
                times = times + 0.5 * self.period_s
            tr = self.vprop.track(name, times)
            tracks[name] = tr
        out = tr.at_time(k, t_s)
        return self.vprop.output(name, t_s) if out is None else out

    def _pacc_varying(self, x: FloatArray, t_s: float) -> FloatArray:
        """The accelerometers from the varying plant's maps at ``t_s``."""
        k = int(t_s / self.period_s + 0.5)
        pacc = matmul_rows(x, self._vout("pacc_from_x", 0, k, t_s))
        if self.u_end is not None:
            pacc = pacc + matmul_rows(self.u_end, self._vout("pacc_from_u", 0, k, t_s))
        return np.asarray(pacc)

    def _momentum_varying(self, k: int, x: FloatArray, speed: FloatArray) -> FloatArray:
        """Body, appendage (with the turning appendages' spin) and wheel momentum [N m s]."""
        t = k * self.period_s
        h = matmul_rows(x, self._vout("momentum_from_x", 2, k, t)) + self._vout("h_spin", 2, k, t)
        if self.wheels_zero:  # the wheels at rest: their momentum is zero
            return np.asarray(h)
        return np.asarray(h + matmul_rows(speed, self.wheel_h))

    # ------------------------------------------------------------------------------ the cycle
    def __call__(self, t_ticks: int, x: FloatArray) -> InputProfile:
        return self.cycle(t_ticks, x, apply=True)

    def cycle(self, t_ticks: int, x: FloatArray, apply: bool) -> InputProfile:
        """Sample, control and actuate at ``t_ticks`` with the states ``x`` (N, n): the input
        over the coming cycle (``apply=False``: the final sample, logged, the state kept)."""
        k = t_ticks // self.period_ticks
        t_s = float(t_ticks) * self.tick_s
        rotated = self._wheels_finish(k)
        att_m, rate_m, sense_log, readings = self._sense(k, t_s, x)
        pulses, measured = self._wheels_measure(rotated)
        if self.cmd_new[k] or self.command is None:
            self._new_command(k)
        thr_tq, wheel_tq, on_time, per_wheel = self._commands(
            self._control(t_s, att_m, rate_m, measured, readings))
        counts, torque_log = self._thrusters(thr_tq, on_time, apply)
        seg, torque_log = self._wheels(wheel_tq, per_wheel, measured, torque_log, apply)
        self._log(k, x, torque_log, counts, pulses, sense_log)
        if apply:
            self.prev_torque = torque_log
        if self.fine_step is not None:
            self.tel.record_fine(t_ticks // self.fine_step, t_s, x)
        prof = self._input(t_s, counts, seg, apply)
        if self.env_on:
            prof = self._with_env(prof, self._env_torque(k, t_s), apply)
        if apply:
            self.pending_seg = seg
            if self.tel.inputs is not None:
                self.tel.inputs.append(prof)
        return prof

    def _new_command(self, k: int) -> None:
        """The attitude command from cycle ``k`` on (both forms)."""
        self.command = np.repeat(self.cmd_table[k: k + 1], self.n, axis=0)
        self.command.setflags(write=False)  # shared by the cycles with the same command
        self.command1 = self.command[0].tolist()

    def _control_one_commands(self, t_s: float, att_m: list[float], rate_m: list[float],
                              measured: list[float], readings: Any) -> tuple[Any, ...]:
        """The controller of one run: its ``step_one_commands`` (every field as floats,
        :class:`flexctl.loop.protocol.CommandsOne`) when it is row-independent and has one
        (not None), else :meth:`_control_one`. The fields in the order of ``COMMAND_FIELDS``."""
        step = self.step_all
        if step is None:
            return self._control_one(t_s, att_m, rate_m, measured, readings)
        where = f"controller {self.ctl_name}.step_one_commands"
        m = MeasurementsOne(t_s, att_m, rate_m, self.command1, self.cmd_rate1, measured)
        try:
            res = step(self.cstate, m)
        except ParameterError:
            raise
        except Exception as exc:
            raise ParameterError(where, f"t = {t_s:g} s",
                                 f"raised {type(exc).__name__}: {exc}") from exc
        if not (type(res) is tuple and len(res) == 2 and isinstance(res[0], CommandsOne)):
            raise ParameterError(where, type(res).__name__, "must return (CommandsOne, state)")
        cmds, self.cstate = res
        try:
            return tuple(v if v is None or type(v) is list else [float(e) for e in v]
                         for v in cmds)
        except (TypeError, ValueError):
            raise ParameterError(where, "values", "must be lists of numbers or None") from None

    def cycle_one(self, t_ticks: int, x: FloatArray, row: list[float], apply: bool) -> Any:
        """:meth:`cycle` of a single run (``row``: ``x[0]`` as floats) on the fused path of
        :func:`_run_one`: the one-run stages, with their common cases inline (idle wheels at
        rest, a controller's ``step_one`` command, no thruster firing on the axis-pair rules).
        Returns the cycle's input as the thrusters' pulses ``[(amp, col, start, stop), ...]``
        when they are all of it (for :meth:`ExactPropagator.add_pulses_one`), else as an
        :class:`InputProfile`."""
        k = t_ticks // self.period_ticks
        t_s = float(t_ticks) * self.tick_s
        if self.pending1 is None and self.pending_seg is None and self.wheels_zero:
            self.angle1 = self.zero_w1  # idle wheels at rest: no rotation
            rotated = False
        else:
            rotated = self._wheels_finish_one(k)
        att_m, rate_m, sense_log, readings = self._sense_one(k, t_s, x, row)
        if self.wheels_zero and not (rotated and any(self.angle1)):  # no pulses
            pulses, measured = None, self.zero_w1
        else:
            pulses, measured = self._wheels_measure_one(rotated)
        if self.cmd_new[k] or self.command is None:
            self._new_command(k)
        raw = self._control_one_commands(t_s, att_m, rate_m, measured, readings)
        thr_tq = raw[0]
        if (type(thr_tq) is list and raw[1] is None and raw[2] is None and raw[3] is None
                and len(thr_tq) == 3 and (self.nt or self.selection is not None)
                and math.isfinite(sum(thr_tq))):  # _commands' checks of a torque list alone
            wheel_tq = on_time = per_wheel = None
        else:
            thr_tq, wheel_tq, on_time, per_wheel = self._commands(raw)
        counts, torque_log = self._thrusters_one(thr_tq, on_time, apply)
        seg = None
        if wheel_tq is not None or per_wheel is not None or not self.wheels_zero:
            seg, torque_log = self._wheels_one(wheel_tq, per_wheel, measured, torque_log, apply)
        self._log_one(k, x, torque_log, counts, pulses, sense_log)
        if apply:
            self.prev_torque = torque_log
        if type(seg) is list and counts is None and not (self.dist or self.env_on):
            # the wheels' one torque piece over the whole cycle alone (_input_one)
            lf = float(self.period_ticks)
            if apply:
                self.u_end = np.array(([0.0] * self.nt + [0.0 + seg[0], 0.0 + seg[1],
                                                          0.0 + seg[2]],))
            nt = self.nt
            return [(seg[0], nt, 0.0, lf), (seg[1], nt + 1, 0.0, lf), (seg[2], nt + 2, 0.0, lf)]
        if seg is not None or self.dist or self.env_on:  # the general profile
            prof = self._input_one(t_s, counts, seg, apply)
            if self.env_on:
                prof = self._with_env(prof, self._env_torque(k, t_s), apply)
            if apply:
                self.pending_seg = seg
            return prof
        if counts is None:  # no input at all over the period (_input_one)
            if apply:
                self.u_end = None
            return []
        ct = float(self.count_ticks)
        stops = [c * ct for c in counts]
        if apply:  # on at the end of the cycle iff fired the whole period
            lf = float(self.period_ticks)
            if any(e >= lf for e in stops):
                on = [f * (e >= lf) for f, e in zip(self.forces1, stops, strict=True)]
                self.u_end = np.array((on + self.zero3_1,))
            else:
                self.u_end = None
        return [(f, i, 0.0, e) for i, (f, e) in enumerate(zip(self.forces1, stops, strict=True))
                if e != 0.0]

    def plant_update(self, t_ticks: int) -> Any:
        if self.fixed_plant or self.vprop is not None:
            return None
        self.ep = self.setup.plant_at(float(t_ticks) * self.clock.tick_s)
        return self.ep.plant

    def _commands(self, raw: tuple[Any, ...]) -> tuple[Any, ...]:
        """The controller's command fields checked at the loop's boundary, in the order of the
        rules (both forms of one command; a command for actuators the spacecraft lacks; shapes,
        finite values, non-negative on-times): as rows of the path's form (None: not given)."""
        thr_tq, wheel_tq, on_time, per_wheel = raw
        name = self.ctl_name
        if on_time is not None and thr_tq is not None:
            raise ParameterError(f"controller {name}.thruster_on_time_s", "both",
                                 "give thruster_torque_nm or thruster_on_time_s, not both")
        if per_wheel is not None and wheel_tq is not None:
            raise ParameterError(f"controller {name}.wheel_command_nm", "both",
                                 "give wheel_torque_nm or wheel_command_nm, not both")
        value = self._value
        if on_time is not None:
            if self.nt == 0:
                raise ParameterError(f"controller {name}.thruster_on_time_s", "a command",
                                     "the spacecraft has no thrusters")
            on_time = value("thruster_on_time_s", on_time)
            lowest = float(np.min(on_time))
            if lowest < 0.0:
                raise ParameterError(f"controller {name}.thruster_on_time_s", lowest,
                                     "must be >= 0")
        elif thr_tq is not None:
            if self.selection is None and self.nt == 0:
                raise ParameterError(f"controller {name}.thruster_torque_nm", "a command",
                                     "the spacecraft has no thrusters")
            thr_tq = value("thruster_torque_nm", thr_tq)
        if (wheel_tq is not None or per_wheel is not None) and self.nw == 0:
            raise ParameterError(f"controller {name}.wheel_torque_nm", "a command",
                                 "the spacecraft has no wheels")
        if wheel_tq is not None:
            wheel_tq = value("wheel_torque_nm", wheel_tq)
        if per_wheel is not None:
            per_wheel = value("wheel_command_nm", per_wheel)
        return thr_tq, wheel_tq, on_time, per_wheel

    def _value_batch(self, field: str, v: Any) -> Any:
        w = self.widths[field]
        return np.broadcast_to(check_command(field, v, self.n, w, f"controller {self.ctl_name}"),
                               (self.n, w))

    def _value_one(self, field: str, v: Any) -> list[float]:
        w = self.widths[field]
        if type(v) is list:  # from step_one: floats
            if len(v) != w:
                raise ParameterError(f"controller {self.ctl_name}.{field}", len(v),
                                     f"must have {w} values")
            if not math.isfinite(sum(v)):
                raise ParameterError(f"controller {self.ctl_name}.{field}", "values",
                                     "must be finite")
            return v
        arr = check_command(field, v, 1, w, f"controller {self.ctl_name}")
        return list(np.broadcast_to(arr, (1, w))[0].tolist())

    # ------------------------------------------------------------------------ batch stages
    def _wheels_finish_batch(self, k: int) -> bool:
        """Finish the wheels' previous cycle; whether they may have turned over it."""
        if self.pending_seg is not None:
            self.wheel_speed = self.pending_seg.speed[..., -1].copy()
            self.angle_inc = angle_increment(self.pending_seg)
            self.pending_seg = None
            self.wheels_zero = not (self.wheel_speed.any() or self.momentum_cmd.any())
            return True
        if self.wheels_zero:  # idle wheels at rest: no rotation (wheel_speed is zero)
            self.angle_inc = self.zeros_w
            return False
        self.angle_inc = self.wheel_speed * self.period_s if k else self.zeros_w
        return True

    def _sense_batch(self, k: int, t_s: float, x: FloatArray) -> tuple[Any, ...]:
        ep = self.ep
        nd = ep.n_dof
        pacc = None
        if self.n_acc and self.vprop is not None:
            pacc = self._pacc_varying(x, t_s)
        elif self.n_acc:
            pacc = matmul_rows(x, ep.pacc_from_x)
            if self.u_end is not None:  # the input at the end of the last cycle was not 0
                pacc = pacc + matmul_rows(self.u_end, ep.pacc_from_u)
        prev = self.prev_torque
        sensed = self.sensing.sense(k, t_s, x[:, 3:6], x[:, nd + 3: nd + 6], pacc,
                                    None if prev is None else np.broadcast_to(prev, (self.n, 3)))
        return sensed.attitude, sensed.rate, sensed.log, sensed.readings

    def _wheels_measure_batch(self, rotated: bool) -> tuple[Any, Any]:
        if self.wheels_zero and not (rotated and self.angle_inc.any()):  # no pulses
            return None, self.zeros_w
        assert self.setup.wheels is not None
        tacho = measure_speed(self.tacho_phase, self.angle_inc, self.wheel_speed,
                              self.setup.wheels)
        self.tacho_phase = tacho.phase
        return tacho.pulses, tacho.measured_speed

    def _control_batch(self, t_s: float, att_m: Any, rate_m: Any, measured: Any,
                       readings: Any) -> tuple[Any, ...]:
        assert self.command is not None
        meas = Measurements.unchecked(t_s, att_m, rate_m, self.command, measured,
                                      self.cmd_rate, readings)
        if self.ctl_rowwise:
            cmds, self.cstate = self._step(self.cstate, meas, t_s)
        else:
            cmds = self._control_blocks(meas, t_s)
        return tuple(getattr(cmds, f) for f in COMMAND_FIELDS)

    def _thrusters_batch(self, thr_tq: Any, on_time: Any, apply: bool) -> tuple[Any, Any]:
        """Thruster counts (None: no firing) and the torque to log (None: none commanded)."""
        if on_time is not None:
            counts, torque_log = self._direct_thrusters(on_time, apply)
        elif thr_tq is None:
            return None, None
        elif self.selection is not None:
            step = self.selection.step(self.residue_thr, thr_tq)
            if apply:
                self.residue_thr = step.state
            counts, torque_log = step.counts, thr_tq
        else:
            assert self.setup.pwm is not None
            pw = _pwm_step_unchecked(self.residue, thr_tq * self.counts_per_nm, self.setup.pwm,
                                     self.fired_total)
            counts = pw.counts if self.reorder is None else pw.counts[:, self.reorder]
            if apply:
                self.residue, self.fired_total = pw.residue, pw.fired_total
            torque_log = thr_tq
        return (counts if np.count_nonzero(counts) else None), torque_log

    def _wheels_batch(self, wheel_tq: Any, per_wheel: Any, measured: Any, torque_log: Any,
                      apply: bool) -> tuple[Any, Any]:
        """The wheels' segment over the coming cycle (None: idle) and the torque to log."""
        if wheel_tq is None and per_wheel is None and self.wheels_zero:
            return None, torque_log
        wp = self.setup.wheels
        assert wp is not None
        wtq = self.zeros3 if wheel_tq is None else wheel_tq
        if per_wheel is not None:
            wtq = matmul_rows(per_wheel, wp.distribution.T)
        torque_log = (self.zeros3 if torque_log is None else torque_log) + wtq
        wc = wheel_control_step(self.momentum_cmd, wtq, measured, wp, wheel_torque=per_wheel)
        if apply:
            self.momentum_cmd = wc.momentum_cmd
            self.wheels_zero = False  # recomputed when the wheels' cycle is finished
        return wheel_segment(self.wheel_speed, wc.motor_torque, self.period_s, wp), torque_log

    def _log_batch(self, k: int, x: FloatArray, torque: Any, counts: Any, pulses: Any,
                   sense: Any) -> None:
        """Buffer telemetry row ``k`` (written to the Telemetry by :meth:`flush`)."""
        j = self.buf_n
        if j == 0:
            self.buf_k0 = k
        self.buf_x[j] = x
        self.buf_torque[j] = self.zeros3 if torque is None else torque
        if counts is not None:  # the buffers are zeroed after each flush
            self.buf_counts[j] = counts
        if not self.wheels_zero:
            self.buf_wheel[j] = self.wheel_speed
        if pulses is not None:
            self.buf_pulses[j] = pulses
        if len(sense):
            self.buf_sense[j] = sense
        if self.vprop is not None:
            self.buf_mom[j] = self._momentum_varying(k, x, self.wheel_speed)
        elif not self.fixed_plant:  # the momentum rows change with the drive angles
            ep = self.ep
            nd = ep.n_dof
            self.buf_mom[j] = (matmul_rows(x[:, nd: 2 * nd], ep.momentum_rows.T)
                               + matmul_rows(self.wheel_speed, self.wheel_h))
        self.buf_n = j + 1
        if self.buf_n == _CHUNK:
            self.flush()

    def _input_batch(self, t_s: float, counts: Any, seg: Any, apply: bool) -> InputProfile:
        """The input over the coming cycle (and, with ``apply``, its value at the end)."""
        L = self.period_ticks
        fired = counts is not None
        stop_thr = counts * float(self.count_ticks) if fired else self.start_t  # pulse ends
        if seg is None and not self.dist and not fired:  # no input at all over the period
            if apply:
                self.u_end = None
            return self.prof_zero
        if seg is None and not self.dist:  # thrusters only: the pulses [0, counts) ms
            if apply:
                # on at the end of the cycle iff fired the whole period
                full = np.greater_equal(stop_thr, L)
                if np.count_nonzero(full):
                    u_end = np.zeros((self.n, self.n_inputs))
                    u_end[:, self.thrust_cols] = self.forces * full
                    self.u_end = u_end
                else:
                    self.u_end = None
            return InputProfile.unchecked(L, self.u0, self.thrust_cols, self.forces,
                                          self.start_t, stop_thr)
        pieces = None
        if seg is not None:
            assert self.setup.wheels is not None
            bounds, torque = body_torque_segments(seg, self.setup.wheels)  # (N, S+1), (N, S, 3)
            bt = np.minimum(bounds / self.period_s * L, L)
            n_sub = torque.shape[1]
            pieces = (np.tile(self.torque_cols, n_sub), torque.reshape(self.n, 3 * n_sub),
                      np.repeat(bt[:, :-1], 3, axis=1), np.repeat(bt[:, 1:], 3, axis=1))
        prof = self._profile(t_s, pieces, stop_thr)
        if apply:
            self.u_end = prof.value_at(L - 1e-3)
        return prof

    def _profile(self, t_s: float, pieces: Any, stop_thr: FloatArray) -> InputProfile:
        """The cycle's input: the thruster pulses, the wheels' torque ``pieces`` (cols, amp,
        start, stop) or None, and the disturbances (general case)."""
        n, L = self.n, self.period_ticks
        tc = self.torque_cols
        cols = [self.thrust_cols]
        amp = [self.forces]
        start = [self.start_t]
        stop = [stop_thr]
        if pieces is not None:
            for lst, part in zip((cols, amp, start, stop), pieces, strict=True):
                lst.append(part)
        t_end = t_s + self.period_s
        for a, b, tq3 in self.dist:
            if a < t_end and b > t_s:
                sa = max(a - t_s, 0.0) / self.period_s * L
                sb = min(b - t_s, self.period_s) / self.period_s * L
                cols.append(tc)
                amp.append(np.tile(tq3, (n, 1)))
                start.append(np.full((n, 3), sa))
                stop.append(np.full((n, 3), sb))
        if len(cols) == 1:
            return InputProfile.unchecked(L, self.u0, self.thrust_cols, self.forces,
                                          self.start_t, stop_thr)
        return InputProfile.unchecked(L, np.zeros((n, self.n_inputs)), np.concatenate(cols),
                                      np.concatenate(amp, axis=1), np.concatenate(start, axis=1),
                                      np.concatenate(stop, axis=1))

    # ------------------------------------------------------------------------ one-run stages
    def _init_one(self) -> None:
        """State and stages of a single run: Python floats (lists) between the stages."""
        self._sense, self._wheels_finish, self._wheels_measure = (
            self._sense_one, self._wheels_finish_one, self._wheels_measure_one)
        self._control, self._thrusters, self._wheels = (
            self._control_one, self._thrusters_one, self._wheels_one)
        self._log, self._input = self._log_one, self._input_one
        self._value = self._value_one
        self.residue1 = [0.0, 0.0, 0.0]
        self.speed1: list[float] = self.wheel_speed[0].tolist()
        self.hc1: list[float] = self.momentum_cmd[0].tolist()
        self.phase1: list[float] = [0.0] * self.nw
        self.angle1 = [0.0] * self.nw
        self.zero_w1: list[float] = [0.0] * self.nw
        self.pending1: tuple[list[float], list[float]] | None = None
        self.forces1: list[float] = self.forces[0].tolist()
        # the edges of a cycle with the wheels' one torque piece and no firing (shared arrays:
        # the propagator keeps their lists and acting pulses from one cycle to the next)
        lf = float(self.period_ticks)
        nt = self.nt
        self.cols_w = _readonly(np.arange(nt + 3))
        self.start_w = _readonly(np.zeros((1, nt + 3)))
        self.stop_w = _readonly(np.array(([0.0] * nt + [lf, lf, lf],)))
        self.step_one = (getattr(self.controller, "step_one", None) if self.ctl_rowwise
                         else None)
        self.step_all = (getattr(self.controller, "step_one_commands", None) if self.ctl_rowwise
                         else None)
        wp = self.setup.wheels
        self.k1 = wp._k1 if wp is not None else None
        self.pinv_t = wp.pinv.T if wp is not None else None  # the views of the array kernels
        self.dist_t = wp.distribution.T if wp is not None else None
        self.sense_float = bool(self.sensing.float_path)
        self.sense_fn: Callable[..., Any] = self.sensing.sense_one
        # the selection rule's step without its input checks (the loop's values are checked)
        self.sel_one = getattr(self.selection, "step_one_unchecked", None)
        self.zero3_1 = [0.0, 0.0, 0.0]
        self.pulses_zero1 = [0] * self.nw
        # the telemetry rows of the current chunk (:meth:`_log_one`)
        self.rows_x: list[FloatArray] = []
        self.rows_t: list[list[float]] = []
        self.rows_s: list[list[float]] = []
        self.rows_w: list[list[float]] = []
        self.rows_p: list[list[int]] = []
        self.rows_j: list[int] = []  # the rows of rows_w and rows_p (the others: zeros)

    def _wheels_finish_one(self, k: int) -> bool:
        if self.pending1 is not None:  # the float twins' end speeds and rotation
            self.speed1, self.angle1 = self.pending1
            self.pending1 = None
            self.pending_seg = None
            self.wheels_zero = not (any(self.speed1) or any(self.hc1))
            return True
        if self.pending_seg is not None:  # a cycle with a wheel event: the array kernels'
            self.speed1 = self.pending_seg.speed[0, :, -1].tolist()
            self.angle1 = angle_increment(self.pending_seg)[0].tolist()
            self.pending_seg = None
            self.wheels_zero = not (any(self.speed1) or any(self.hc1))
            return True
        if self.wheels_zero:
            self.angle1 = self.zero_w1
            return False
        p = self.period_s
        self.angle1 = [w * p for w in self.speed1] if k else self.zero_w1
        return True

    def _sense_one(self, k: int, t_s: float, x: FloatArray,
                   row: list[float] | None = None) -> tuple[Any, ...]:
        ep = self.ep
        nd = ep.n_dof
        if row is None:
            row = x.tolist()[0]
        att, rate = row[3:6], row[nd + 3: nd + 6]
        pacc = accel = None
        if self.n_acc and self.vprop is not None:
            pacc = self._pacc_varying(x, t_s)
            accel = pacc.tolist()[0]
        elif self.n_acc:  # (ndarray.dot: matmul's gemv with less overhead, see step_one)
            pacc = x.dot(ep.pacc_from_x)
            if self.u_end is not None:  # the input at the end of the last cycle was not 0
                pacc = pacc + self.u_end.dot(ep.pacc_from_u)
            accel = pacc.tolist()[0]
        prev = self.prev_torque
        if self.sense_float:
            att_m, rate_m, readings, log = self.sense_fn(k, t_s, att, rate, accel, pacc, prev)
            self.sense_fn = self.sensing.sense_one_unchecked  # checked by the first call
            return att_m, rate_m, log, readings
        sensed = self.sensing.sense(k, t_s, x[:, 3:6], x[:, nd + 3: nd + 6], pacc,
                                    None if prev is None else np.array((prev,)))
        return (sensed.attitude.tolist()[0], sensed.rate.tolist()[0], sensed.log[0].tolist(),
                sensed.readings)

    def _wheels_measure_one(self, rotated: bool) -> tuple[Any, list[float]]:
        if self.wheels_zero and not (rotated and any(self.angle1)):  # no pulses
            return None, self.zero_w1
        wp = self.setup.wheels
        assert wp is not None and self.k1 is not None
        if not self.tachometers:  # the exact speed (measure_speed copies it)
            return None, list(self.speed1)
        tacho = _tacho_one(self.phase1, self.angle1, self.k1)
        if tacho is None:  # not finite: the array kernel names it
            measure_speed(np.array((self.phase1,)), np.array((self.angle1,)),
                          np.array((self.speed1,)), wp)
            raise AssertionError("unreachable")  # pragma: no cover
        pulses, self.phase1, measured = tacho
        return pulses, measured

    def _control_one(self, t_s: float, att_m: list[float], rate_m: list[float],
                     measured: list[float], readings: Any) -> tuple[Any, ...]:
        if self.step_one is None:  # the controller's step on one-row arrays
            return self._control_batch(t_s, np.array((att_m,)), np.array((rate_m,)),
                                       np.array((measured,)), readings)
        # (tuple.__new__: the NamedTuple without the call of its Python __new__)
        m = tuple.__new__(MeasurementsOne, (t_s, att_m, rate_m, self.command1, self.cmd_rate1,
                                            measured))
        try:
            res = self.step_one(self.cstate, m)
        except ParameterError:
            raise
        except Exception as exc:
            raise ParameterError(f"controller {self.ctl_name}.step_one", f"t = {t_s:g} s",
                                 f"raised {type(exc).__name__}: {exc}") from exc
        try:
            (field, values), self.cstate = res
            if field == "thruster_torque_nm" and type(values) is list:  # the common case
                return values, None, None, None
            idx = COMMAND_FIELDS.index(field)
            vals = values if type(values) is list else [float(v) for v in values]
        except (TypeError, ValueError):
            raise ParameterError(f"controller {self.ctl_name}.step_one", type(res).__name__,
                                 "must return (CommandOne(field, values), state), field one of "
                                 + ", ".join(COMMAND_FIELDS)) from None
        out: list[Any] = [None, None, None, None]
        out[idx] = vals
        return tuple(out)

    def _thrusters_one(self, thr_tq: Any, on_time: Any, apply: bool) -> tuple[Any, Any]:
        if on_time is not None:
            counts, torque_log = self._direct_thrusters(np.array((on_time,)), apply)
            return (counts[0].tolist() if np.count_nonzero(counts) else None,
                    torque_log[0].tolist())
        if thr_tq is None:
            return None, None
        if self.selection is not None:
            if self.sel_one is not None:  # thr_tq: 3 finite floats (_value_one)
                one = self.sel_one(self.residue_thr1, thr_tq[0], thr_tq[1], thr_tq[2])
            else:
                one = self.selection.step_one(self.residue_thr1, thr_tq)
            if apply:
                self.residue_thr1 = one.state
            return (one.counts if any(one.counts) else None), thr_tq
        # the no-firing test first (rule 3 on every axis: the signed w is the residue)
        r0, r1, r2 = self.residue1
        c0, c1, c2 = self.counts_per_nm1
        w = [r0 + thr_tq[0] * c0, r1 + thr_tq[1] * c1, r2 + thr_tq[2] * c2]
        if max(abs(w[0]), abs(w[1]), abs(w[2])) < self.min_counts:
            if apply:
                self.residue1 = w
            return None, thr_tq
        assert self.axis_sel is not None
        fire = self.axis_sel.step_one(self.residue1, thr_tq)
        if apply:
            self.residue1 = fire.state
        return (fire.counts if any(fire.counts) else None), thr_tq

    def _wheels_one(self, wheel_tq: Any, per_wheel: Any, measured: list[float],
                    torque_log: Any, apply: bool) -> tuple[Any, Any]:
        if wheel_tq is None and per_wheel is None and self.wheels_zero:
            return None, torque_log
        wp, k1 = self.setup.wheels, self.k1
        assert wp is not None and k1 is not None
        wtq = self.zero3_1 if wheel_tq is None else wheel_tq
        if per_wheel is not None:
            wtq = (np.array(per_wheel) @ self.dist_t).tolist()
            th = [-v for v in per_wheel]
        else:  # (1-D rows: matmul's one-row product, the same gemv as the kernels' rows)
            th = [-v for v in (np.array(wtq) @ self.pinv_t).tolist()]
        base = self.zero3_1 if torque_log is None else torque_log
        torque_log = [a + b for a, b in zip(base, wtq, strict=True)]
        if k1.limited:  # the torque limit: the array kernel
            wc = wheel_control_step(np.array((self.hc1,)), np.array((wtq,)),
                                    np.array((measured,)), wp, wheel_torque=None if
                                    per_wheel is None else np.array((per_wheel,)))
            h_new, motor = wc.momentum_cmd[0].tolist(), wc.motor_torque[0].tolist()
        else:
            h_new, motor = _control_one(self.hc1, th, measured, k1)
        if apply:
            self.hc1 = h_new
            self.wheels_zero = False  # recomputed when the wheels' cycle is finished
        one = _segment_one(self.speed1, motor, self.period_s, k1)
        if one is None:  # an event in the cycle (its floats), a wheel near its limit (arrays)
            seg = _segment_events_one(self.speed1, motor, self.period_s, k1)
            if seg is None:
                seg = wheel_segment(np.array((self.speed1,)), np.array((motor,)),
                                    self.period_s, wp)
            return seg, torque_log
        end, accel, angle = one
        if apply:
            self.pending1 = (end, angle)
        # the one constant piece of the body torque (body_torque_segments without events)
        neg = [-j * a for j, a in zip(k1.inertia, accel, strict=True)]
        return (np.array(neg) @ self.dist_t).tolist(), torque_log

    def _log_one(self, k: int, x: FloatArray, torque: Any, counts: Any, pulses: Any,
                 sense: list[float]) -> None:
        """:meth:`_log_batch` of one run: the row's values kept as they are (the states, lists
        of floats) and written into the buffers once per chunk (:meth:`_fill_one`)."""
        j = self.buf_n
        if j == 0:
            self.buf_k0 = k
        self.rows_x.append(x)  # a new array every cycle (the propagator's result)
        self.rows_t.append(self.zero3_1 if torque is None else torque)
        self.rows_s.append(sense)
        if counts is not None:  # the buffers are zeroed after each flush
            self.buf_counts[j, 0] = counts
        if self.nw and not (self.wheels_zero and pulses is None):  # (zeros: the buffers')
            self.rows_w.append(self.zero_w1 if self.wheels_zero else self.speed1)
            self.rows_p.append(self.pulses_zero1 if pulses is None else pulses)
            self.rows_j.append(j)
        if self.vprop is not None:
            self.buf_mom[j] = self._momentum_varying(k, x, np.array((self.speed1,)))
        elif not self.fixed_plant:  # the momentum rows change with the drive angles
            ep = self.ep
            nd = ep.n_dof
            self.buf_mom[j] = (x[:, nd: 2 * nd] @ ep.momentum_rows.T
                               + np.array((self.speed1,)) @ self.wheel_h)
        self.buf_n = j + 1
        if self.buf_n == _CHUNK:
            self.flush()

    def _fill_one(self, m: int) -> None:
        """Write the ``m`` rows kept by :meth:`_log_one` into the buffers."""
        self.buf_x[:m, 0] = np.concatenate(self.rows_x)
        self.buf_torque[:m, 0] = self.rows_t
        if self.buf_sense.shape[2]:
            self.buf_sense[:m, 0] = self.rows_s
        if self.rows_j:  # the rows where the wheels turned or pulsed (the others: zeros)
            self.buf_wheel[self.rows_j, 0] = self.rows_w
            self.buf_pulses[self.rows_j, 0] = self.rows_p
        for rows in (self.rows_x, self.rows_t, self.rows_s, self.rows_w, self.rows_p,
                     self.rows_j):
            rows.clear()

    def _input_one(self, t_s: float, counts: Any, seg: Any, apply: bool) -> InputProfile:
        """:meth:`_input_batch` of one run. A wheel segment without events is its one torque
        piece over the whole cycle (``seg`` the body torque, 3 floats): the profile then holds
        the pulses that act, in the order of the general profile (the zero-length pieces
        the general one also carries change nothing)."""
        if isinstance(seg, WheelSegment):  # a wheel event in the cycle: the general profile
            return self._input_batch(t_s, None if counts is None else np.array(
                (counts,), dtype=np.int64), seg, apply)
        L = self.period_ticks
        lf = float(L)
        ct = float(self.count_ticks)
        stops = None if counts is None else [c * ct for c in counts]
        if seg is None and not self.dist:
            if stops is None:  # no input at all over the period
                if apply:
                    self.u_end = None
                return self.prof_zero
            if apply:  # on at the end of the cycle iff fired the whole period
                if any(s >= lf for s in stops):
                    on = [f * (s >= lf) for f, s in zip(self.forces1, stops, strict=True)]
                    self.u_end = np.array((on + self.zero3_1,))
                else:
                    self.u_end = None
            return InputProfile.unchecked(L, self.u0, self.thrust_cols, self.forces,
                                          self.start_t, np.array((stops,)))
        nt = self.nt
        if stops is None and seg is not None and not self.dist:  # the wheels' piece alone
            prof = InputProfile.unchecked(L, self.u0, self.cols_w, np.array((self.forces1 + seg,)),
                                          self.start_w, self.stop_w)
            if apply:  # prof.value_at(L - 1e-3) as below: only the wheels' piece is on
                self.u_end = np.array(([0.0] * nt + [0.0 + seg[0], 0.0 + seg[1], 0.0 + seg[2]],))
            return prof
        cols = list(range(nt))
        amp = list(self.forces1)
        start = [0.0] * nt
        stop = [0.0] * nt if stops is None else stops
        if seg is not None:
            cols += [nt, nt + 1, nt + 2]
            amp += seg
            start += [0.0, 0.0, 0.0]
            stop += [lf, lf, lf]
        t_end = t_s + self.period_s
        for a, b, tq3 in self.dist:
            if a < t_end and b > t_s:
                sa = max(a - t_s, 0.0) / self.period_s * L
                sb = min(b - t_s, self.period_s) / self.period_s * L
                cols += [nt, nt + 1, nt + 2]
                amp += tq3.tolist()
                start += [sa, sa, sa]
                stop += [sb, sb, sb]
        if len(cols) == nt:  # no piece, no disturbance acting in this cycle
            prof = InputProfile.unchecked(L, self.u0, self.thrust_cols, self.forces,
                                          self.start_t, np.array((stop,)))
        else:
            prof = InputProfile.unchecked(L, np.zeros((1, self.n_inputs)),
                                          np.array(cols, dtype=np.int64), np.array((amp,)),
                                          np.array((start,)), np.array((stop,)))
        if apply:  # prof.value_at(L - 1e-3): the pulses on at the end, summed in their order
            tick = L - 1e-3
            u = [0.0] * self.n_inputs
            for c, a, s, e in zip(cols, amp, start, stop, strict=True):
                if s <= tick < e:
                    u[c] += a
            self.u_end = np.array((u,))
        return prof

    # ----------------------------------------------------------------------- shared helpers
    def flush(self) -> None:
        """Write the buffered rows into the telemetry (one :meth:`Telemetry.record` call)."""
        m = self.buf_n
        if m == 0:
            return
        k0, n, tel = self.buf_k0, self.n, self.tel
        nd = self.ep.n_dof
        nw = self.nw
        if self.one:
            self._fill_one(m)
        self._check_range(m)
        x = self.buf_x[:m].reshape(m * n, -1)
        wheel = self.buf_wheel[:m].reshape(m * n, nw)
        if self.fixed_plant:
            mom = matmul_rows(x[:, nd: 2 * nd], self.ep.momentum_rows.T)
            if wheel.any():  # (adding the zero wheel momentum changes nothing but a -0.0)
                mom = mom + matmul_rows(wheel, self.wheel_h)
        else:
            mom = self.buf_mom[:m].reshape(m * n, 3)
        ls = self.buf_sense.shape[2]
        sense = self.buf_sense[:m].reshape(m * n, ls)
        if self.sense_order is not None:
            sense = sense[:, self.sense_order]
        cmd = np.broadcast_to(self.cmd_table[k0: k0 + m, None, :], (m, n, 3)).reshape(m * n, 3)
        rows = np.reshape(tel.data[k0: k0 + m], (1, m * n, tel.data.shape[2]), copy=False)
        Telemetry(rows, tel.columns, n_dof=tel.n_dof).record(
            0, x=x, command=cmd, torque_cmd=self.buf_torque[:m].reshape(m * n, 3),
            counts=self.buf_counts[:m].reshape(m * n, self.nt), wheel_speed=wheel,
            pulses=self.buf_pulses[:m].reshape(m * n, nw) if self.tachometers else None,
            sensing=sense, sensing_scale=self.sense_scale, momentum=mom,
        )
        self.buf_counts[:m] = 0
        self.buf_wheel[:m] = 0.0
        self.buf_pulses[:m] = 0
        self.buf_n = 0

    def _check_range(self, m: int) -> None:
        """Stop the run when a buffered row left the model's range (checked per chunk of
        rows: the per-cycle cost stays off the hot path)."""
        nd = self.ep.n_dof
        xs = self.buf_x[:m]
        att = xs[:, :, 3:6]
        rate = xs[:, :, nd + 3: nd + 6]
        if self.ref_rate is not None:  # relative to the turning reference frame
            t = (self.buf_k0 + np.arange(m)) * self.period_s
            att = att - (t[:, None] * self.ref_rate)[:, None, :]
            rate = rate - self.ref_rate
        a_max = float(np.max(np.abs(att)))
        r_max = float(np.max(np.abs(rate)))
        if a_max <= self.att_lim and r_max <= self.rate_lim:
            return
        first = []  # (row, run, axis, what, value [deg(/s)], unit, limit) of each crossing
        for what, arr, lim, unit, cap in (("attitude", att, self.att_lim, "deg",
                                           MAX_ATTITUDE_DEG),
                                          ("body rate", rate, self.rate_lim, "deg/s",
                                           MAX_RATE_DEG_S)):
            bad = ~(np.abs(arr) <= lim)  # NaN counts as out of range
            if bad.any():
                j, run, ax = (int(i) for i in np.argwhere(bad)[0])
                first.append((j, run, ax, what, float(np.degrees(arr[j, run, ax])), unit, cap))
        j, run, ax, what, val, unit, cap = min(first)
        t_s = (self.buf_k0 + j) * self.period_s
        name = ("roll", "pitch", "yaw")[ax]
        raise ModelRangeError(
            f"simulation: the {name} {what} left the small-angle model's range at t = {t_s:g} s "
            f"(run {run}: {val:+.4g} {unit}, limit +-{cap:g} {unit}; see "
            "flexctl.loop.closed_loop.MAX_ATTITUDE_DEG / MAX_RATE_DEG_S)")

    def _direct_thrusters(self, on_time: Any, apply: bool) -> tuple[NDArray[np.int64],
                                                                     FloatArray]:
        """A controller's on-times per thruster [s] through the PWM rules: (counts, the
        nominal body torque of those on-times over the cycle [N m])."""
        n, nt = self.n, self.nt
        t_on = np.asarray(on_time, dtype=float)  # checked (N, n_thr) [s], >= 0
        assert self.setup.pwm is not None
        res = self.residue_thr1 if n == 1 else self.residue_thr
        pw = per_thruster_pwm(np.asarray(res, dtype=float).reshape(n, nt)
                              + np.broadcast_to(t_on, (n, nt)) / self.setup.count_s,
                              self.setup.pwm)
        if apply:
            if n == 1:
                self.residue_thr1 = pw.state[0].tolist()
            else:
                self.residue_thr = pw.state
        assert self.unit_torque is not None
        torque = matmul_rows(pw.counts * (self.setup.count_s / self.period_s),
                             self.unit_torque.T)
        return pw.counts, torque

    def _step(self, state: Any, meas: Measurements, t_s: float) -> tuple[Commands, Any]:
        """One call of the controller, its failures and a malformed result as one line naming
        it (a user's controller is the user's code)."""
        try:
            res = self.controller.step(state, meas)
        except ParameterError:
            raise
        except Exception as exc:
            raise ParameterError(f"controller {self.ctl_name}.step", f"t = {t_s:g} s",
                                 f"raised {type(exc).__name__}: {exc}") from exc
        if not (isinstance(res, tuple) and len(res) == 2 and isinstance(res[0], Commands)):
            raise ParameterError(f"controller {self.ctl_name}.step", type(res).__name__,
                                 "must return (Commands, state)")
        return res

    def _control_blocks(self, meas: Measurements, t_s: float) -> Commands:
        """The controller on blocks of ``_CTL_BLOCK`` rows (see ``__init__``)."""
        n, blk = self.n, _CTL_BLOCK
        padded = meas.rows(self.ctl_pad)
        widths = self.widths
        outs: dict[str, list[Any]] = {f: [] for f in widths}
        for b, state in enumerate(self.cstate):
            mb = padded.rows(np.arange(b * blk, (b + 1) * blk))
            cb, self.cstate[b] = self._step(state, mb, t_s)
            for f, lst in outs.items():
                lst.append(getattr(cb, f))
        merged: dict[str, FloatArray | None] = {}
        for f, lst in outs.items():
            given = [v is not None for v in lst]
            if not any(given):
                merged[f] = None
                continue
            if not all(given):
                raise ParameterError(f"controller {self.ctl_name}.{f}", "None for some runs",
                                     "must be given for every run or for none")
            full = [np.broadcast_to(check_command(f, v, blk, widths[f],
                                                  f"controller {self.ctl_name}"),
                                    (blk, widths[f])) for v in lst]
            merged[f] = np.concatenate(full)[:n]
        return Commands(**merged)


def _run_one(loop: _Loop, prop: ExactPropagator | VaryingExactPropagator, x: FloatArray,
             n_cycles: int, progress: Callable[[int, int], None] | None) -> None:
    """The cycles of a single run on the fused path: :meth:`_Loop.cycle_one` and the exact
    propagation (a fixed plant, or the continuous time-varying one) in one loop (what
    :func:`flexctl.sim.simulate` does with :meth:`_Loop.cycle` and the propagator's
    ``propagate``, the same operations): a cycle whose only input is pulses is propagated from
    them directly (the propagator's ``propagate_pulses_one``), without an InputProfile; the row
    of floats the sensors read is the one the finiteness check sums."""
    T = loop.period_ticks
    pulses_one, propagate, cycle = prop.propagate_pulses_one, prop.propagate, loop.cycle_one
    tick_s = loop.tick_s
    row = x.tolist()[0]
    t = 0
    with threadpool_limits(limits=1, user_api="blas"):  # as simulate
        for k in range(n_cycles):
            inp = cycle(t, x, row, True)
            x = pulses_one(x, t, T, inp) if type(inp) is list else propagate(x, inp, t)
            t += T
            row = x.tolist()[0]
            if not math.isfinite(sum(row)):  # NaN/inf anywhere shows
                raise ParameterError("simulation", float(t * tick_s), "state became non-finite")
            if progress is not None:
                progress(k + 1, n_cycles)
        cycle(t, x, row, False)  # final sample and log


def run_closed_loop(
    setup: LoopSetup,
    controller: Controller,
    integrator: Integrator,
    seeds: Sequence[int] | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
    capture_inputs: bool = False,
    dynamics_log: bool = False,
    telemetry_dtype: Any = np.float64,
    fused: bool = True,
) -> Telemetry:
    """Run the scenario in closed loop and return its telemetry.

    Parameters
    ----------
    setup : LoopSetup
        From :func:`flexctl.loop.make_setup`.
    controller : Controller
    integrator : RKGill, Exact or Adaptive
    seeds : sequence of int, optional
        One seed per run of the batch (default: the scenario's seed, one run).
    progress : callable, optional
        ``progress(cycles_done, cycles_total)``.
    capture_inputs : bool
        Keep every cycle's plant input (:class:`InputProfile`) in ``Telemetry.inputs``, to
        replay the same actuator sequence open loop (e.g. with another integrator).
    dynamics_log : bool
        Also log attitude and rates at the dynamics step (``Telemetry.fine``; 2 ms: 1.25 M rows
        for 2500 s, 70 MB per run). The period is then propagated step by step.
    telemetry_dtype : numpy dtype
        Storage of the control-rate telemetry: float64 (default; 4.6 MB per 2500 s ETS-VI run)
        or float32 (half, for large batches). The simulation itself is always double precision.
    fused : bool
        Run a single run with a fixed plant and the exact propagator on the fused path
        (:func:`_run_one`: the same operations in one loop, bit-identical telemetry, about 30 %
        faster) when its structure allows it (default). False: always the general path (the
        stages through :func:`flexctl.sim.simulate`), the reference the tests and benchmarks
        compare the fused path with.
    """
    sc = setup.scenario
    seeds = [sc.seed] if seeds is None else [int(s) for s in seeds]
    if not seeds:
        raise ParameterError("seeds", seeds, "must not be empty")
    gens = [np.random.default_rng(np.random.SeedSequence(int(s)).spawn(2)[1]) for s in seeds]
    sensing = setup.sensing.build(gens, sc.n_cycles, sc.pitch_orbit_reference)
    layout = telemetry_layout(setup, sensing)
    tel = Telemetry.allocate(sc.n_cycles + 1, len(seeds), layout, sc.control_period_s,
                             dtype=telemetry_dtype, count_s=setup.count_s)
    if capture_inputs:
        tel.inputs = []
    loop = _Loop(setup, controller, seeds, sensing, tel)
    nd = setup.plant0.n_dof
    x0 = np.zeros((len(seeds), setup.plant0.plant.n_states))
    x0[:, 3:6] = np.radians(sc.initial_attitude_deg)
    x0[:, nd + 3: nd + 6] = np.radians(sc.initial_rate_deg_s)
    clock = setup.clock
    sample: int | None = None
    observer: Callable[[int, FloatArray], None] | None = None
    if dynamics_log:
        sample = clock.period_ticks("scenario.dynamics_step_s", sc.dynamics_step_s)
        per = loop.period_ticks // sample
        tel.fine = np.zeros((sc.n_cycles * per + 1, len(seeds), 7))
        step = sample

        def observer(t_ticks: int, x: FloatArray) -> None:
            tel.record_fine(t_ticks // step, t_ticks * clock.tick_s, x)

        loop.fine_step = sample
    plant: Any = setup.plant0.plant
    if (fused and loop.one and loop.fixed_plant and setup.varying is None
            and not dynamics_log and not capture_inputs):
        prop = integrator.prepare(plant, clock)
        if isinstance(prop, ExactPropagator) and prop.superpose:
            _run_one(loop, prop, x0, sc.n_cycles, progress)
            loop.flush()
            return tel
    state = None
    if setup.varying is not None:  # the continuous plant: its propagator (Exact: the loop's)
        plant = setup.varying
        prop = integrator.prepare(plant, clock)
        if isinstance(integrator, Exact):
            loop.vprop = prop  # one node table for the propagation and the outputs
        if (fused and loop.one and isinstance(prop, VaryingExactPropagator)
                and not dynamics_log and not capture_inputs):
            _run_one(loop, prop, x0, sc.n_cycles, progress)
            loop.flush()
            return tel
        state = SimState(0, x0, prop)
    res = simulate(
        plant, integrator, None if state is not None else x0,
        duration_ticks=sc.n_cycles * loop.period_ticks, period_ticks=loop.period_ticks,
        clock=clock, controller=loop, state=state,
        plant_update=None if loop.fixed_plant or state is not None else loop.plant_update,
        record=False,
        progress=progress, sample_ticks=sample, observer=observer,
    )
    loop.cycle(res.state.t_ticks, res.state.x, apply=False)  # final sample and log
    loop.flush()
    return tel
