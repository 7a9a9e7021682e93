"""Runtime controllers of the designed modes (the ``Controller`` protocol of flexctl.loop).

:class:`StateSpaceController` runs a :class:`flexctl.control.loop.DiscreteController` once per
control cycle, state in / state out (the state is an ``(N, n)`` array, one row per run of a
batch). Its input is ``[theta - theta_cmd; rate]`` from the cycle's :class:`Measurements`; its
output, the torque command, goes to the thrusters' PWM or the wheels' speed loop.

PWM awareness: the command leaves the controller one period after the samples it is computed
from (the delay state is in the matrices, so the design saw it); the PWM's minimum pulse and
even-count rounding act on that command in the engine, with the signed residue carried over, so
the mean torque follows the command (the designs check a describing-function gain range for it).

Single precision (the source's next step 1): with ``dtype=np.float32`` the matrices, the state
and the measurements are rounded to float32 and every product is computed in float32; the
command is returned as float64.

The mode factories ``factory(setup, dtype) -> Controller`` used by ``flexctl ets6 simulate
--mode lqg|freqshape|wheel`` design the controller at the requirements' design paddle angle
(180 deg) from the setup's spacecraft description.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from flexctl.control import freqshape, lac_hac, lqg
from flexctl.control.loop import DiscreteController, reference_filter
from flexctl.control.record import DesignRecord
from flexctl.control.requirements import Requirements
from flexctl.errors import ParameterError
from flexctl.loop.protocol import CommandOne, Commands, Measurements, MeasurementsOne
from flexctl.sim.rowwise import matmul_rows
from flexctl.spacecraft import HybridModel, SpacecraftDescription

__all__ = ["StateSpaceController", "runtime_matrices", "DESIGNS", "design_mode", "lqg_mode",
           "freqshape_mode", "wheel_mode", "MODE_FACTORIES"]

_tuple_new = tuple.__new__  # a NamedTuple without the call of its Python __new__

DESIGNS: dict[str, Callable[..., tuple[DiscreteController, DesignRecord]]] = {
    "lqg": lqg.design,
    "freqshape": freqshape.design,
    "wheel": lac_hac.design,
}


def design_mode(mode: str, model_or_desc: HybridModel | SpacecraftDescription,
                requirements: Requirements | None = None, **kw: Any
                ) -> tuple[DiscreteController, DesignRecord]:
    """Run the design of ``mode`` (``"lqg"``, ``"freqshape"`` or ``"wheel"``)."""
    fn = DESIGNS.get(mode)
    if fn is None:
        raise ParameterError("--mode", mode, "must be one of " + ", ".join(DESIGNS))
    return fn(model_or_desc, requirements, **kw)


def runtime_matrices(c: DiscreteController, dtype: Any = np.float64
                     ) -> tuple[NDArray[Any], ...]:
    """The matrices :class:`StateSpaceController` multiplies by, transposed and contiguous in
    ``dtype``: ``(A^T, B^T, C^T, D^T)`` and, with the prefilter, its ``(A_f^T, B_f^T, C_f^T)``."""
    dt = np.dtype(dtype)
    mats = [np.ascontiguousarray(m.T, dtype=dt) for m in (c.A, c.B, c.C, c.D)]
    if c.reference_tau_s > 0:
        fa, fb, fc = reference_filter(c.reference_tau_s, c.dt)
        mats += [np.ascontiguousarray(x.T, dtype=dt) for x in (fa, fb, fc)]
    return tuple(mats)


def _one_run_matrices(mats: tuple[NDArray[Any], ...], nc: int) -> tuple[Any, ...]:
    """:meth:`StateSpaceController.step_one`'s constants: ``(nc, [C^T 0 A^T], [D^T 0 B^T],
    offset of A^T, prefilter)``, the prefilter ``(A_f^T, B_f[0], B_f[1])`` or None.

    ``x @ [C^T 0 A^T]`` is ``x @ C^T`` and ``x @ A^T`` side by side, bit for bit: OpenBLAS's
    ``gemv`` computes the output columns in groups of 4 and rounds a column as its group and its
    tail do (measured: a group boundary moved, columns round differently), so ``A^T`` starts on
    a group boundary (column 4) and keeps its own tail; the zero column is never read
    (``tests/control/test_controllers_one.py`` compares every column with the separate products).
    The prefilter's output matrix is ``[1 0]`` (:func:`reference_filter`), so its product is the
    filter's first state (as ``gemv`` rounds ``x0 * 1 + x1 * 0``: ``-0`` becomes ``+0``).
    """
    at, bt, ct, dtm = mats[:4]
    m_x = np.zeros((at.shape[0], 4 + at.shape[1]), dtype=at.dtype)
    m_y = np.zeros((bt.shape[0], 4 + bt.shape[1]), dtype=bt.dtype)
    m_x[:, :3], m_x[:, 4:], m_y[:, :3], m_y[:, 4:] = ct, at, dtm, bt
    filt = None
    if len(mats) > 4:
        fat, fbt, fct = mats[4:]
        assert fct.tolist() == [[1.0], [0.0]], "reference_filter's C is [1 0]"
        filt = (fat, float(fbt[0, 0]), float(fbt[0, 1]))
    return (nc, m_x, m_y, 4, filt)


@dataclass(frozen=True, eq=False)
class StateSpaceController:
    """A discrete state-space controller as an ETS-VI runtime controller.

    Parameters
    ----------
    controller : DiscreteController
    dtype : numpy dtype
        ``np.float64`` (default) or ``np.float32`` arithmetic.
    """

    controller: DiscreteController
    dtype: Any = np.float64
    #: every run's arithmetic is its own (row-wise products; the prefilter's stacked products are
    #: per run), so a batch row is bit-identical to the run alone and the loop needs no blocks
    row_independent: ClassVar[bool] = True
    _mats: tuple[NDArray[Any], ...] = field(init=False, repr=False)
    #: (float64 arithmetic, the command field) for :meth:`step_one`
    _one: tuple[bool, str] = field(init=False, repr=False)
    #: :meth:`step_one`'s matrices (:func:`_one_run_matrices`)
    _fast: tuple[Any, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        dt = np.dtype(self.dtype)
        if dt not in (np.dtype(np.float32), np.dtype(np.float64)):
            raise ParameterError("controller.dtype", str(self.dtype), "must be float32 or float64")
        c = self.controller
        object.__setattr__(self, "_mats", runtime_matrices(c, dt))
        object.__setattr__(self, "_one", (
            dt == np.dtype(np.float64),
            "thruster_torque_nm" if c.actuator == "thrusters" else "wheel_torque_nm"))
        object.__setattr__(self, "_fast", _one_run_matrices(self._mats, c.n_states))

    @property
    def actuator(self) -> str:
        """``"thrusters"`` or ``"wheels"``."""
        return self.controller.actuator

    def initial_state(self, n_runs: int) -> NDArray[Any]:
        """Zero state, shape (N, n) (+ 6 prefilter states per run when the prefilter is on).

        The prefilter starts at rest at zero command (the scenario's initial attitude).
        """
        n = self.controller.n_states + (6 if self.controller.reference_tau_s > 0 else 0)
        return np.zeros((int(n_runs), n), dtype=np.dtype(self.dtype))

    def step_one(self, state: NDArray[Any], m: MeasurementsOne
                 ) -> tuple[CommandOne, NDArray[Any]]:
        """:meth:`step` of one run, the measurements as Python floats (the same products on the
        same one-row operands, bit for bit; float32 arithmetic goes through :meth:`step`).

        The four products are two (``x [C^T 0 A^T]`` and ``y [D^T 0 B^T]``, see
        :func:`_one_run_matrices`); the prefilter's products by its ``C_f = [1 0]`` and its
        elementwise terms are Python floats, its ``(3, 2) @ (2, 2)`` product stays one ``gemm``.
        The products are ``ndarray.dot``: the same BLAS call as ``@`` on these 1- and 2-D
        operands (``gemv``, ``gemm``; the tests compare the bits), at half ``matmul``'s
        overhead (0.5 us instead of 1.2 us per call measured).
        """
        f64, field = self._one
        if not f64:
            cr = None if m.command_rate is None else np.array((m.command_rate,))
            cmds, new_state = self.step(state, Measurements.unchecked(
                m.t_s, np.array((m.attitude,)), np.array((m.rate,)), np.array((m.command,)),
                np.array((m.wheel_speed,)), cr, {}))
            tq = getattr(cmds, field)
            return CommandOne(field, tq.tolist()[0]), new_state
        nc, m_x, m_y, off, filt = self._fast
        cmd_in = m.command
        cr1 = m.command_rate
        if filt is not None:
            fat, fb0, fb1 = filt
            xr = state[0, nc:].reshape(3, 2)
            (p00, p01), (p10, p11), (p20, p21) = xr.dot(fat).tolist()
            (x00, x01), (x10, x11), (x20, x21) = xr.tolist()
            # xr @ [1 0]^T as gemv rounds it: x0 + x1 * 0 on an accumulator starting at +0
            cmd_in = [0.0 + x00 + x01 * 0.0, 0.0 + x10 + x11 * 0.0, 0.0 + x20 + x21 * 0.0]
            b0, b1, b2 = m.command
            if cr1 is not None:  # the prefilter smooths the steps, not the turning reference
                t = m.t_s
                q0, q1, q2 = cr1[0] * t, cr1[1] * t, cr1[2] * t
                b0, b1, b2 = b0 - q0, b1 - q1, b2 - q2
                cmd_in = [cmd_in[0] + q0, cmd_in[1] + q1, cmd_in[2] + q2]
            xr_new = [p00 + b0 * fb0, p01 + b0 * fb1, p10 + b1 * fb0, p11 + b1 * fb1,
                      p20 + b2 * fb0, p21 + b2 * fb1]
            x = state[:, :nc]
        else:
            x = state
        a, r = m.attitude, m.rate
        if cr1 is not None:  # the rate relative to the turning reference
            r = [r[0] - cr1[0], r[1] - cr1[1], r[2] - cr1[2]]
        # (the one-row product's row [0] plus the 1-D product: the same sums, without the
        # broadcasting (1, n) + (n,) add, 0.8 us)
        s = x.dot(m_x)[0] + np.array((a[0] - cmd_in[0], a[1] - cmd_in[1], a[2] - cmd_in[2],
                                      r[0], r[1], r[2])).dot(m_y)
        if filt is None:
            return _tuple_new(CommandOne, (field, s[:3].tolist())), s[None, off:]
        row = s.tolist()
        return _tuple_new(CommandOne, (field, row[:3])), np.array([row[off:] + xr_new])

    def step(self, state: NDArray[Any], meas: Measurements) -> tuple[Commands, NDArray[Any]]:
        """One cycle: ``c = C x + D y``, ``x+ = A x + B y`` (in ``dtype``)."""
        dt = np.dtype(self.dtype)
        if dt == np.float64 and state.shape[0] == 1 and meas.attitude_rad.shape == (1, 3):
            cr = meas.command_rate_rad_s
            one, new_state = self.step_one(state, MeasurementsOne(
                meas.t_s, meas.attitude_rad[0].tolist(), meas.rate_rad_s[0].tolist(),
                meas.command_rad[0].tolist(), None if cr is None else cr[0].tolist(), []))
            return Commands(**{one.field: np.array((one.values,))}), new_state
        return self.step_with(self._mats, state, meas)

    def step_with(self, mats: tuple[NDArray[Any], ...], state: NDArray[Any],
                  meas: Measurements) -> tuple[Commands, NDArray[Any]]:
        """:meth:`step` with other matrices of the same shapes (:func:`runtime_matrices` of a
        controller of the same order and prefilter, e.g. a gain-scheduled one at this cycle's
        paddle angle, :mod:`flexctl.control.schedule`)."""
        dt = np.dtype(self.dtype)
        at, bt, ct, dtm = mats[:4]
        nc = self.controller.n_states
        x = state.astype(dt, copy=False)
        cmd_in = meas.command_rad.astype(dt)
        cr = meas.command_rate_rad_s
        rate = meas.rate_rad_s.astype(dt)
        ramp = None
        if cr is not None:  # a turning reference: rates relative to it, its ramp not filtered
            cr = np.broadcast_to(np.asarray(cr, dtype=float), meas.rate_rad_s.shape)
            rate = (meas.rate_rad_s - cr).astype(dt)
            ramp = (cr * float(meas.t_s)).astype(dt)
        xr_new = None
        if len(mats) > 4:
            fat, fbt, fct = mats[4:]
            xr = x[:, nc:].reshape(-1, 3, 2)
            ref = (xr @ fct)[..., 0]
            base = cmd_in if ramp is None else cmd_in - ramp
            xr_new = (xr @ fat + base[..., None] * fbt[0]).reshape(-1, 6)
            cmd_in = ref if ramp is None else ref + ramp
            x = x[:, :nc]
        err = meas.attitude_rad.astype(dt) - cmd_in
        y = np.concatenate([err, rate], axis=1)
        cmd = matmul_rows(x, ct) + matmul_rows(y, dtm)
        new = matmul_rows(x, at) + matmul_rows(y, bt)
        if xr_new is not None:
            new = np.concatenate([new, xr_new], axis=1)
        torque = cmd.astype(np.float64)
        if self.controller.actuator == "thrusters":
            return Commands(thruster_torque_nm=torque), new
        return Commands(wheel_torque_nm=torque), new


def _factory(mode: str) -> Callable[..., StateSpaceController]:
    def make(setup: Any, dtype: Any = np.float64) -> StateSpaceController:
        ctl, _ = design_mode(mode, setup.description, None, analyse=False)
        return StateSpaceController(ctl, dtype)

    make.__name__ = f"{mode}_mode"
    make.__doc__ = f"Controller factory of the ``{mode}`` mode (designed at 180 deg)."
    return make


lqg_mode = _factory("lqg")
freqshape_mode = _factory("freqshape")
wheel_mode = _factory("wheel")

MODE_FACTORIES: dict[str, Callable[..., StateSpaceController]] = {
    "lqg": lqg_mode,
    "freqshape": freqshape_mode,
    "wheel": wheel_mode,
}
