"""The ETS-VI closed-loop simulator (the source's section 7 flow), on :func:`flexctl.sim.simulate`.

Per control cycle, at ``t_k = k * 0.25 s`` (every rate an integer number of clock ticks):

1. sample the sensors from the plant state: IRU roll/yaw (ideal by default), Earth sensor and
   RIGA pitch (noise drawn up front from the run's seed, LSB quantisation, orbit-rate bias), the
   PACC accelerometers from the model accelerations ``z''`` (the input's left limit at ``t_k``),
   the tachometers from the wheels' exact rotation over the cycle just ended;
2. pitch filter (108)-(111);
3. control law (:class:`flexctl.ets6.controller.Controller`);
4. actuator commands: thruster torque -> PWM counts (the five rules, signed residue per axis);
   wheel torque -> momentum integrator, 4 Hz speed loop, 8-bit quantisation -> motor torque;
5. integrate the dynamics over the cycle: the thruster pulses ``[0, counts)`` ms and the wheels'
   reaction torque, piecewise constant between the wheels' exact friction / stiction / speed-limit
   events (found by :func:`flexctl.actuators.wheels.wheel_segment`; their times enter the input
   profile as fractional ticks, not rounded), plus disturbance torques, all as one
   :class:`flexctl.sim.InputProfile`;
6. log (:class:`flexctl.ets6.telemetry.Telemetry`).

The wheel speeds are states of the loop, advanced exactly by the wheel kernel; their reaction on
the body enters the plant as the body-torque input, so body + paddle + wheel angular momentum is
conserved to rounding by the exact integrator (see the tests).

A batch of N runs (``seeds``) shares one propagation per cycle (leading axis N); each run draws
its thruster dispersion and sensor noise from its own seed, so run ``i`` of a batch equals a
single run with ``seeds[i]`` -- bit for bit: every product over a row is computed for that row
alone (:func:`flexctl.sim.rowwise.matmul_rows`, no batched BLAS ``gemm`` whose rounding changes
with N), the propagators sum each row's pulses in its one-run order, and a controller not
declared ``row_independent`` is called on fixed blocks of ``_CTL_BLOCK`` rows (see
:class:`flexctl.ets6.controller.Controller`).

Pitch-filter start: the filter's bias integrator starts at minus the known orbit-rate bias
(``x_0 = -orbit_rate``), i.e. in its steady state, and its angle estimate at the first Earth-sensor
reading (the filter's bias time constant, K1/K2 = 263 s, would otherwise show the bias for the
first ~1000 s).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexctl.actuators.thrusters import (
    PwmParams,
    ThrusterParams,
    _pwm_step_unchecked,
    draw_thrust_forces,
)
from flexctl.actuators.wheels import (
    WheelParams,
    angle_increment,
    body_torque_segments,
    tacho_step,
    wheel_control_step,
    wheel_segment,
)
from flexctl.errors import ParameterError
from flexctl.ets6.controller import Commands, Controller, Measurements
from flexctl.ets6.plant import N_INPUTS, THRUST_COLS, TORQUE_COLS, Ets6Plant, build_plant
from flexctl.ets6.scenario import Scenario
from flexctl.ets6.telemetry import Telemetry
from flexctl.sensors.pitch import (
    PitchSensorParams,
    _measure_iru_unchecked,
    _measure_pitch_scalar,
    _measure_pitch_scaled,
    draw_pitch_noise,
    scaled_pitch_noise,
)
from flexctl.sensors.pitch_filter import (
    PitchFilterParams,
    _pitch_filter_step_scalar,
    pitch_filter_init,
    pitch_filter_step,
)
from flexctl.sim import Adaptive, Exact, InputProfile, RKGill, TickClock, simulate
from flexctl.sim.integrators import Integrator
from flexctl.sim.rowwise import matmul_rows
from flexctl.spacecraft import SpacecraftDescription, assemble, ets6_description, load_description

__all__ = ["Ets6Setup", "make_setup", "make_integrator", "run_closed_loop", "INTEGRATORS"]

FloatArray = NDArray[np.float64]
INTEGRATORS = ("exact", "rk-gill", "adaptive")
_CTL_BLOCK = 16  # rows per controller call for controllers not declared row-independent
_CHUNK = 64  # telemetry rows buffered by the loop between writes into the Telemetry arrays


def _readonly(arr: NDArray[Any]) -> NDArray[Any]:
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Ets6Setup:
    """Everything a run needs besides the controller, validated before any simulation.

    Attributes
    ----------
    scenario : Scenario
    description : SpacecraftDescription
    thrusters : ThrusterParams
    pwm : PwmParams
    wheels : WheelParams
    sensors : PitchSensorParams
    pitch_filter : PitchFilterParams
    plant0 : Ets6Plant
        The plant at the scenario's initial paddle angle.
    """

    scenario: Scenario
    description: SpacecraftDescription
    thrusters: ThrusterParams
    pwm: PwmParams
    wheels: WheelParams
    sensors: PitchSensorParams
    pitch_filter: PitchFilterParams
    plant0: Ets6Plant

    @property
    def clock(self) -> TickClock:
        """The scenario's tick clock."""
        return TickClock(self.scenario.tick_s)

    def plant_at(self, t_s: float) -> Ets6Plant:
        """The plant at time ``t_s`` (paddle angle gamma(t))."""
        gamma = self.scenario.paddle_angle_rad(t_s)
        return build_plant(assemble(self.description, gamma), self.thrusters, self.plant0.lag_s,
                           self.plant0.fall_s)


def make_setup(scenario: Scenario, description: SpacecraftDescription | None = None) -> Ets6Setup:
    """Load the model and build every parameter record (errors name the key)."""
    if description is None:
        description = (
            load_description(scenario.model_file) if scenario.model_file else ets6_description()
        )
    d = description
    for name in ("thrusters", "wheels", "sensors", "pitch_filter"):
        if getattr(d, name) is None:
            raise ParameterError(name, None, "section is missing from the spacecraft model",
                                 show_value=False)
    assert d.thrusters is not None and d.wheels is not None
    assert d.sensors is not None and d.pitch_filter is not None
    t = d.thrusters
    if t.count != 6:
        raise ParameterError("thrusters.positions", t.count, "the ETS-VI loop needs 6 thrusters")
    disp = t.force_dispersion if scenario.thruster_force_dispersion is None else (
        scenario.thruster_force_dispersion)
    thr = ThrusterParams(positions=t.positions, directions=t.directions,
                         nominal_force=t.nominal_force, force_dispersion=disp,
                         rise_time_s=t.rise_delay_s, fall_time_s=t.fall_delay_s)
    lag = thr.rise_time_s if scenario.thruster_lag_s is None else scenario.thruster_lag_s
    fall = thr.fall_time_s if scenario.thruster_lag_s is None else scenario.thruster_lag_s
    period = scenario.control_period_s
    cycle_counts = round(period / (t.pwm.count_ms * 1e-3))
    pwm = PwmParams(count_s=t.pwm.count_ms * 1e-3, min_counts=t.pwm.min_counts,
                    max_counts=t.pwm.max_counts, even_counts_only=t.pwm.even_counts_only,
                    torque_at_max_counts=t.pwm.torque_at_max_counts, cycle_counts=cycle_counts)
    w = d.wheels
    wheels = WheelParams(distribution=w.distribution, inertia=w.inertia,
                         speed_loop_gain=w.speed_loop_gain,
                         quantizer_counts_per_nm=w.quantizer_counts_per_nm,
                         counts_limit=w.counts_limit, torque_per_count=w.torque_per_count,
                         static_friction=w.static_friction, sliding_friction=w.sliding_friction,
                         tacho_pulses_per_rev=w.tacho_pulses_per_rev,
                         max_speed_rpm=w.max_speed_rpm, control_period_s=period)
    s = d.sensors
    sens = PitchSensorParams(earth_sensor_lsb_deg=s.earth_sensor_lsb_deg,
                             riga_lsb_deg_s=s.riga_lsb_deg_s,
                             earth_sensor_noise_3sigma_deg=s.earth_sensor_noise_3sigma_deg
                             if scenario.sensor_noise else 0.0,
                             riga_noise_3sigma_deg_s=s.riga_noise_3sigma_deg_s
                             if scenario.sensor_noise else 0.0,
                             orbit_rate_rad_s=s.orbit_rate_rad_s)
    pf = PitchFilterParams(K1=d.pitch_filter.K1, K2=d.pitch_filter.K2, dt=period)
    wmax = wheels.max_speed_rpm
    if any(abs(x) > wmax for x in scenario.initial_wheel_speed_rpm):
        raise ParameterError("initial.wheel_speed_rpm", list(scenario.initial_wheel_speed_rpm),
                             f"must be within +-{wmax:g} rpm")
    gamma0 = scenario.paddle_angle_rad(0.0)
    plant0 = build_plant(assemble(d, gamma0), thr, lag, None if fall == lag else fall)
    return Ets6Setup(scenario, d, thr, pwm, wheels, sens, pf, plant0)


def make_integrator(name: str, scenario: Scenario) -> Integrator:
    """``"exact"``, ``"rk-gill"`` (step = the scenario's dynamics step) or ``"adaptive"``."""
    if name == "exact":
        return Exact()
    if name == "rk-gill":
        return RKGill(step=scenario.dynamics_step_s)
    if name == "adaptive":
        return Adaptive(rtol=1e-8, atol=1e-12, method="DOP853")
    raise ParameterError("--integrator", name, "must be one of " + ", ".join(INTEGRATORS))


class _Loop:
    """Per-cycle logic of the closed loop. Its fields are the loop's state between cycles."""

    def __init__(self, setup: Ets6Setup, controller: Controller, seeds: Sequence[int],
                 tel: Telemetry) -> None:
        sc = setup.scenario
        self.setup = setup
        self.controller = controller
        self.tel = tel
        self.ep = setup.plant0
        n = len(seeds)
        self.n = n
        self.clock = setup.clock
        self.period_ticks = self.clock.period_ticks("scenario.control_period_s",
                                                    sc.control_period_s)
        self.period_s = sc.control_period_s
        self.count_ticks = self.clock.period_ticks("thrusters.pwm.count_ms", setup.pwm.count_s)
        # per-run random draws (each run from its own seed)
        forces, noise = [], []
        for seed in seeds:
            ss = np.random.SeedSequence(int(seed))
            g_thr, g_pitch = (np.random.default_rng(c) for c in ss.spawn(2))
            forces.append(draw_thrust_forces(setup.thrusters, g_thr))
            noise.append(draw_pitch_noise(g_pitch, sc.n_cycles + 1))
        self.forces = np.stack(forces)  # (N, 6)
        self.noise = np.stack(noise, axis=1)  # (K+1, N, 2)
        # the sensors' noise terms [rad], [rad/s] for every cycle, once per run
        self.noise_angle, self.noise_rate = scaled_pitch_noise(self.noise, setup.sensors)
        # a single run with an ideal IRU senses in Python floats (see _sense_one)
        self.scalar = n == 1 and setup.sensors.iru_ideal
        self.noise_angle1: list[float] = self.noise_angle[:, 0].tolist()
        self.noise_rate1: list[float] = self.noise_rate[:, 0].tolist()
        self.filt1: tuple[float, float, float, float] | None = None
        self.residue = np.zeros((n, 3))
        self.fired_total = np.zeros((n, 6), dtype=np.int64)
        self.wheel_speed = np.tile(np.asarray(sc.initial_wheel_speed_rpm) * math.pi / 30.0,
                                   (n, 1))
        self.momentum_cmd = self.wheel_speed * setup.wheels.inertia
        self.tacho_phase = np.zeros((n, 4))
        self.angle_inc = np.zeros((n, 4))
        self.pending_seg: Any = None
        self.command: FloatArray | None = None
        self.wheel_h = setup.wheels.inertia * setup.wheels.distribution.T  # (4, 3) [N m s / rad/s]
        self.fine_step: int | None = None
        self.u_end: FloatArray = np.zeros((n, N_INPUTS))
        self.filt: Any = None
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
        self.dist = [d.window() for d in sc.disturbances]
        self.cmd_table = sc.commands.table(self.clock.seconds(
            np.arange(sc.n_cycles + 1, dtype=np.int64) * self.period_ticks))
        if sc.pitch_orbit_reference:
            t = np.arange(sc.n_cycles + 1) * self.period_s
            self.cmd_table[:, 1] += setup.sensors.orbit_rate_rad_s * t
        self.cmd_rate: FloatArray | None = None
        if sc.pitch_orbit_reference:
            self.cmd_rate = np.tile([0.0, setup.sensors.orbit_rate_rad_s, 0.0], (n, 1))
        self.cmd_new = np.concatenate(
            [[True], np.any(np.diff(self.cmd_table, axis=0) != 0.0, axis=1)])
        # per-scenario constants of the hot loop (shared, read-only)
        self.wheels_zero = not (self.wheel_speed.any() or self.momentum_cmd.any())
        self.zeros4 = _readonly(np.zeros((n, 4)))
        self.pulses0 = _readonly(np.zeros((n, 4), dtype=np.int64))
        self.zeros3 = _readonly(np.zeros((n, 3)))
        self.counts0 = _readonly(np.zeros((n, 6), dtype=np.int64))
        self.u0 = _readonly(np.zeros((n, N_INPUTS)))
        self.start6 = _readonly(np.zeros((n, 6)))
        empty = _readonly(np.zeros((n, 0)))  # no pulse: the profile of a cycle without firing
        self.prof_zero = InputProfile.unchecked(self.period_ticks, self.u0,
                                                _readonly(np.zeros(0, dtype=np.int64)), empty,
                                                empty, empty)
        self.counts_per_nm = setup.pwm.counts_per_nm
        self.min_counts = float(max(setup.pwm.min_counts, 1))  # as _pwm_step_unchecked
        self.counts_per_nm1: list[float] = np.broadcast_to(self.counts_per_nm, (3,)).tolist()
        self.orbit_ref = sc.pitch_orbit_reference
        self.fixed_plant = sc.paddle_rate_deg_per_day == 0.0
        # telemetry rows, buffered and written _CHUNK at a time by Telemetry.record (one call
        # for many rows: the per-row cost of its array assembly is paid once per chunk)
        ns = setup.plant0.plant.n_states
        self.buf_k0 = 0
        self.buf_n = 0
        self.buf_x = np.zeros((_CHUNK, n, ns))
        self.buf_torque = np.zeros((_CHUNK, n, 3))
        self.buf_counts = np.zeros((_CHUNK, n, 6), dtype=np.int64)
        self.buf_wheel = np.zeros((_CHUNK, n, 4))
        self.buf_pulses = np.zeros((_CHUNK, n, 4), dtype=np.int64)
        self.buf_pitch = np.zeros((_CHUNK, 4, n))  # estimate, rate estimate, sensor, RIGA
        self.buf_pacc = np.zeros((_CHUNK, n, 6))
        self.buf_mom = np.zeros((_CHUNK, n, 3))

    def _log(self, k: int, x: FloatArray, torque: FloatArray, counts: NDArray[np.int64],
             pulses: NDArray[np.int64], pitch: tuple[FloatArray, ...], pacc: FloatArray) -> None:
        """Buffer telemetry row ``k`` (written to the Telemetry by :meth:`flush`)."""
        j = self.buf_n
        if j == 0:
            self.buf_k0 = k
        self.buf_x[j] = x
        self.buf_torque[j] = torque
        if counts is not self.counts0:  # the buffers are zeroed after each flush
            self.buf_counts[j] = counts
        if not self.wheels_zero:
            self.buf_wheel[j] = self.wheel_speed
        if pulses is not self.pulses0:
            self.buf_pulses[j] = pulses
        if self.scalar:  # four floats
            self.buf_pitch[j, :, 0] = pitch
        else:
            bp = self.buf_pitch[j]
            bp[0], bp[1], bp[2], bp[3] = pitch
        self.buf_pacc[j] = pacc
        if not self.fixed_plant:  # the momentum rows change with the paddle angle
            ep = self.ep
            nd = ep.n_dof
            self.buf_mom[j] = (matmul_rows(x[:, nd: 2 * nd], ep.momentum_rows.T)
                               + matmul_rows(self.wheel_speed, self.wheel_h))
        self.buf_n = j + 1
        if self.buf_n == _CHUNK:
            self.flush()

    def flush(self) -> None:
        """Write the buffered rows into the telemetry (one :meth:`Telemetry.record` call)."""
        m = self.buf_n
        if m == 0:
            return
        k0, n, tel = self.buf_k0, self.n, self.tel
        nd = self.ep.n_dof
        x = self.buf_x[:m].reshape(m * n, -1)
        wheel = self.buf_wheel[:m].reshape(m * n, 4)
        if self.fixed_plant:
            mom = matmul_rows(x[:, nd: 2 * nd], self.ep.momentum_rows.T)
            if wheel.any():  # (adding the zero wheel momentum changes nothing but a -0.0)
                mom = mom + matmul_rows(wheel, self.wheel_h)
        else:
            mom = self.buf_mom[:m].reshape(m * n, 3)
        pitch = self.buf_pitch[:m].transpose(1, 0, 2).reshape(4, m * n)
        cmd = np.broadcast_to(self.cmd_table[k0: k0 + m, None, :], (m, n, 3)).reshape(m * n, 3)
        rows = np.reshape(tel.data[k0: k0 + m], (1, m * n, tel.data.shape[2]), copy=False)
        Telemetry(rows, tel.columns, n_dof=tel.n_dof).record(
            0, x=x, command=cmd, torque_cmd=self.buf_torque[:m].reshape(m * n, 3),
            counts=self.buf_counts[:m].reshape(m * n, 6), wheel_speed=wheel,
            pulses=self.buf_pulses[:m].reshape(m * n, 4), pitch_est=pitch[0],
            pitch_rate_est=pitch[1], pitch_sensor=pitch[2], riga=pitch[3],
            pacc=self.buf_pacc[:m].reshape(m * n, 6), momentum=mom,
        )
        self.buf_counts[:m] = 0
        self.buf_wheel[:m] = 0.0
        self.buf_pulses[:m] = 0
        self.buf_n = 0

    def plant_update(self, t_ticks: int) -> Any:
        if self.setup.scenario.paddle_rate_deg_per_day == 0.0:
            return None
        self.ep = self.setup.plant_at(float(t_ticks) * self.clock.tick_s)
        return self.ep.plant

    def __call__(self, t_ticks: int, x: FloatArray) -> InputProfile:
        return self.cycle(t_ticks, x, apply=True)

    def cycle(self, t_ticks: int, x: FloatArray, apply: bool) -> InputProfile:
        k = t_ticks // self.period_ticks
        setup, ep, n = self.setup, self.ep, self.n
        t_s = float(t_ticks) * self.clock.tick_s
        rotated = True  # whether the wheels may have turned over the cycle just ended
        if self.pending_seg is not None:  # finish the wheels' previous cycle
            self.wheel_speed = self.pending_seg.speed[..., -1].copy()
            self.angle_inc = angle_increment(self.pending_seg)
            self.pending_seg = None
            self.wheels_zero = not (self.wheel_speed.any() or self.momentum_cmd.any())
        elif self.wheels_zero:  # idle wheels at rest: no rotation (wheel_speed is zero)
            self.angle_inc = self.zeros4
            rotated = False
        else:
            self.angle_inc = self.wheel_speed * self.period_s if k else self.zeros4
        nd = ep.n_dof
        att, rate = x[:, 3:6], x[:, nd + 3: nd + 6]
        pacc = matmul_rows(x, ep.pacc_from_x)
        if self.u_end is not self.u0:  # the input at the end of the last cycle was not zero
            pacc = pacc + matmul_rows(self.u_end, ep.pacc_from_u)
        if self.scalar:
            att_m, rate_m, pitch_log, pm_angle, pm_rate = self._sense_one(x, nd, k, t_s)
        else:
            att_m, rate_m, pitch_log, pm_angle, pm_rate = self._sense(att, rate, k, t_s)
        wheels_idle = self.wheels_zero
        if wheels_idle and not (rotated and self.angle_inc.any()):  # no pulses (same result)
            pulses = self.pulses0
            measured_speed = self.zeros4
        else:
            tacho = tacho_step(self.tacho_phase, self.angle_inc, setup.wheels)
            self.tacho_phase = tacho.phase
            pulses, measured_speed = tacho.pulses, tacho.measured_speed
        if self.command is None or self.cmd_new[k]:
            self.command = np.repeat(self.cmd_table[k: k + 1], n, axis=0)
            self.command.setflags(write=False)  # shared by the cycles with the same command
        command = self.command
        meas = Measurements.unchecked(t_s, att_m, rate_m, command, pm_angle, pm_rate, pacc,
                                      measured_speed, self.cmd_rate)
        if self.ctl_rowwise:
            cmds, self.cstate = self.controller.step(self.cstate, meas)
        else:
            cmds = self._control_blocks(meas)
        torque_log = self.zeros3
        counts = self.counts0
        if cmds.thruster_torque_nm is not None:
            tq = _controller_output("thruster_torque_nm", cmds.thruster_torque_nm, n)
            torque_log = tq
            quiet = None
            if n == 1 and tq.shape == (1, 3):  # one run: the no-firing test in Python floats
                w = [r + t * c for r, t, c in zip(self.residue[0].tolist(), tq[0].tolist(),
                                                  self.counts_per_nm1, strict=True)]
                if max(abs(w[0]), abs(w[1]), abs(w[2])) < self.min_counts:
                    quiet = w  # rule 3 on every axis: the signed w is the residue
            if quiet is not None:
                if apply:
                    self.residue = np.array((quiet,))
            else:
                pw = _pwm_step_unchecked(self.residue, tq * self.counts_per_nm, setup.pwm,
                                         self.fired_total)
                counts = pw.counts
                if apply:
                    self.residue, self.fired_total = pw.residue, pw.fired_total
        wheel_cmd = cmds.wheel_torque_nm
        seg = None
        if wheel_cmd is not None or not wheels_idle:
            wtq = self.zeros3 if wheel_cmd is None else _controller_output(
                "wheel_torque_nm", wheel_cmd, n)
            torque_log = torque_log + wtq
            wc = wheel_control_step(self.momentum_cmd, wtq, measured_speed, setup.wheels)
            if apply:
                self.momentum_cmd = wc.momentum_cmd
                self.wheels_zero = False  # recomputed when the wheels' cycle is finished
            seg = wheel_segment(self.wheel_speed, wc.motor_torque, self.period_s, setup.wheels)
        self._log(k, x, torque_log, counts, pulses, pitch_log, pacc)
        if self.fine_step is not None:
            self.tel.record_fine(t_ticks // self.fine_step, t_s, x)
        L = self.period_ticks
        fired = bool(np.count_nonzero(counts))
        stop_thr = counts * float(self.count_ticks) if fired else self.start6  # pulse ends
        if seg is None and not self.dist and not fired:  # no input at all over the period
            prof = self.prof_zero
            if apply:
                self.u_end = self.u0
        elif seg is None and not self.dist:  # thrusters only: the pulses [0, counts) ms
            prof = InputProfile.unchecked(L, self.u0, THRUST_COLS, self.forces, self.start6,
                                          stop_thr)
            if apply:
                # on at the end of the cycle iff fired the whole period
                full = np.greater_equal(stop_thr, L) if fired else None
                if full is not None and np.count_nonzero(full):
                    u_end = np.zeros((n, N_INPUTS))
                    u_end[:, THRUST_COLS] = self.forces * full
                    self.u_end = u_end
                else:
                    self.u_end = self.u0
        else:
            prof = self._profile(t_s, seg, stop_thr)
            if apply:
                self.u_end = prof.value_at(L - 1e-3)
        if apply:
            self.pending_seg = seg
            if self.tel.inputs is not None:
                self.tel.inputs.append(prof)
        return prof

    def _sense(self, att: FloatArray, rate: FloatArray, k: int, t_s: float) -> tuple[Any, ...]:
        """IRU, Earth sensor, RIGA and pitch filter of cycle ``k`` (batch arrays): attitude and
        rate measurements (N, 3), the pitch row of the log, the sensor and RIGA readings."""
        setup, n = self.setup, self.n
        sens = setup.sensors
        iru = _measure_iru_unchecked(att[:, 0::2], rate[:, 0::2], sens, None)  # roll and yaw
        orbit_ref = self.orbit_ref
        w_o = sens.orbit_rate_rad_s
        # the sensors see pitch relative to the orbit frame; the RIGA reads the inertial rate,
        # i.e. the relative rate plus the orbit rate (the bias the kernel adds)
        pitch_rel = att[:, 1] - w_o * t_s if orbit_ref else att[:, 1]
        rate_rel = rate[:, 1] - w_o if orbit_ref else rate[:, 1]
        pm = _measure_pitch_scaled(pitch_rel, rate_rel, self.noise_angle[k], self.noise_rate[k],
                                   sens)
        if self.filt is None:
            self.filt = pitch_filter_init(pm.angle, 0.0, -sens.orbit_rate_rad_s)
        self.filt = pitch_filter_step(self.filt, pm.angle, pm.rate, setup.pitch_filter)
        pitch_est = self.filt.angle + w_o * t_s if orbit_ref else self.filt.angle
        pitch_rate_est = self.filt.rate + w_o if orbit_ref else self.filt.rate
        att_m = np.empty((n, 3))
        att_m[:, 0::2] = iru.angle
        att_m[:, 1] = pitch_est
        rate_m = np.empty((n, 3))
        rate_m[:, 0::2] = iru.rate
        rate_m[:, 1] = pitch_rate_est
        return (att_m, rate_m, (pitch_est, pitch_rate_est, pm.angle, pm.rate), pm.angle,
                pm.rate)

    def _sense_one(self, x: FloatArray, nd: int, k: int, t_s: float) -> tuple[Any, ...]:
        """:meth:`_sense` of a single run with an ideal IRU, in Python floats (the same
        operations: bit for bit, tested against the batch path)."""
        sens = self.setup.sensors
        roll, pitch, yaw = x[0, 3:6].tolist()
        roll_r, pitch_r, yaw_r = x[0, nd + 3: nd + 6].tolist()
        w_o = sens.orbit_rate_rad_s
        orbit_ref = self.orbit_ref
        if orbit_ref:
            pitch, pitch_r = pitch - w_o * t_s, pitch_r - w_o
        angle, rate = _measure_pitch_scalar(pitch, pitch_r, self.noise_angle1[k],
                                            self.noise_rate1[k], sens)
        f = self.filt1
        if f is None:
            f = (-w_o, 0.0, 0.0, angle)
        f = _pitch_filter_step_scalar(f, angle, rate, self.setup.pitch_filter)
        self.filt1 = f
        est = f[3] + w_o * t_s if orbit_ref else f[3]
        rate_est = f[2] + w_o if orbit_ref else f[2]
        return (np.array(((roll, est, yaw),)), np.array(((roll_r, rate_est, yaw_r),)),
                (est, rate_est, angle, rate), np.array((angle,)), np.array((rate,)))

    def _control_blocks(self, meas: Measurements) -> Commands:
        """The controller on blocks of ``_CTL_BLOCK`` rows (see ``__init__``)."""
        n, blk, idx = self.n, _CTL_BLOCK, self.ctl_pad
        names = ("attitude_rad", "rate_rad_s", "command_rad", "pitch_sensor_rad",
                 "riga_rate_rad_s", "pacc_m_s2", "wheel_speed_rad_s", "command_rate_rad_s")
        padded: dict[str, Any] = {
            f: None if getattr(meas, f) is None else np.take(getattr(meas, f), idx, axis=0)
            for f in names}
        outs: dict[str, list[Any]] = {"thruster_torque_nm": [], "wheel_torque_nm": []}
        for b, state in enumerate(self.cstate):
            sl = slice(b * blk, (b + 1) * blk)
            part: dict[str, Any] = {f: None if a is None else a[sl] for f, a in padded.items()}
            mb = Measurements(meas.t_s, **part)
            cb, self.cstate[b] = self.controller.step(state, mb)
            for f, lst in outs.items():
                lst.append(getattr(cb, f))
        merged: dict[str, FloatArray | None] = {}
        for f, lst in outs.items():
            given = [v is not None for v in lst]
            if not any(given):
                merged[f] = None
                continue
            if not all(given):
                raise ParameterError(f"controller.{f}", "None for some runs",
                                     "must be given for every run or for none")
            full = [np.broadcast_to(_controller_output(f, v, blk), (blk, 3)) for v in lst]
            merged[f] = np.concatenate(full)[:n]
        return Commands(**merged)

    def _profile(self, t_s: float, seg: Any, stop_thr: FloatArray) -> InputProfile:
        """The cycle's input with wheel torque segments and disturbances (general case)."""
        n, L, setup = self.n, self.period_ticks, self.setup
        cols = [THRUST_COLS]
        amp = [self.forces]
        start = [self.start6]
        stop = [stop_thr]
        if seg is not None:
            bounds, torque = body_torque_segments(seg, setup.wheels)  # (N, S+1) s, (N, S, 3)
            bt = np.minimum(bounds / self.period_s * L, L)
            n_sub = torque.shape[1]
            cols.append(np.tile(TORQUE_COLS, n_sub))
            amp.append(torque.reshape(n, 3 * n_sub))
            start.append(np.repeat(bt[:, :-1], 3, axis=1))
            stop.append(np.repeat(bt[:, 1:], 3, axis=1))
        t_end = t_s + self.period_s
        for a, b, tq3 in self.dist:
            if a < t_end and b > t_s:
                sa = max(a - t_s, 0.0) / self.period_s * L
                sb = min(b - t_s, self.period_s) / self.period_s * L
                cols.append(TORQUE_COLS)
                amp.append(np.tile(tq3, (n, 1)))
                start.append(np.full((n, 3), sa))
                stop.append(np.full((n, 3), sb))
        if len(cols) == 1:
            return InputProfile.unchecked(L, self.u0, THRUST_COLS, self.forces, self.start6,
                                          stop_thr)
        return InputProfile.unchecked(L, np.zeros((n, N_INPUTS)), np.concatenate(cols),
                                      np.concatenate(amp, axis=1), np.concatenate(start, axis=1),
                                      np.concatenate(stop, axis=1))


def _controller_output(name: str, value: Any, n: int) -> FloatArray:
    """A controller's command as a finite float64 array broadcasting to (N, 3), checked at this
    boundary (the kernels behind it run unchecked)."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (n, 3):
        try:
            np.broadcast_shapes(arr.shape, (n, 3))
        except ValueError:
            raise ParameterError(f"controller.{name}", arr.shape,
                                 f"must broadcast to shape ({n}, 3)") from None
    total = sum(arr.ravel().tolist()) if arr.size <= 3 else np.add.reduce(arr, axis=None)
    if not math.isfinite(total):  # one reduction: NaN/inf shows
        raise ParameterError(f"controller.{name}", "values", "must be finite")
    return arr


def run_closed_loop(
    setup: Ets6Setup,
    controller: Controller,
    integrator: Integrator,
    seeds: Sequence[int] | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
    capture_inputs: bool = False,
    dynamics_log: bool = False,
    telemetry_dtype: Any = np.float64,
) -> Telemetry:
    """Run the scenario in closed loop and return its telemetry.

    Parameters
    ----------
    setup : Ets6Setup
        From :func:`make_setup`.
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
        Storage of the control-rate telemetry: float64 (default; 4.6 MB per 2500 s run) or
        float32 (half, for large batches). The simulation itself is always double precision.
    """
    sc = setup.scenario
    seeds = [sc.seed] if seeds is None else [int(s) for s in seeds]
    if not seeds:
        raise ParameterError("seeds", seeds, "must not be empty")
    tel = Telemetry.allocate(sc.n_cycles + 1, len(seeds), setup.plant0.n_dof,
                             sc.control_period_s, list(setup.plant0.model.dof_names),
                             dtype=telemetry_dtype)
    if capture_inputs:
        tel.inputs = []
    loop = _Loop(setup, controller, seeds, tel)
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
    res = simulate(
        setup.plant0.plant, integrator, x0,
        duration_ticks=sc.n_cycles * loop.period_ticks, period_ticks=loop.period_ticks,
        clock=clock, controller=loop,
        plant_update=None if loop.fixed_plant else loop.plant_update, record=False,
        progress=progress, sample_ticks=sample, observer=observer,
    )
    loop.cycle(res.state.t_ticks, res.state.x, apply=False)  # final sample and log
    loop.flush()
    return tel
