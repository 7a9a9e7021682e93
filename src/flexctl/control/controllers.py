"""Runtime controllers of the ETS-VI modes (``Controller`` protocol of flexctl.ets6).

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
from flexctl.ets6.controller import Commands, Measurements
from flexctl.sim.rowwise import matmul_rows
from flexctl.spacecraft import HybridModel, SpacecraftDescription

__all__ = ["StateSpaceController", "DESIGNS", "design_mode", "lqg_mode", "freqshape_mode",
           "wheel_mode", "MODE_FACTORIES"]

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

    def __post_init__(self) -> None:
        dt = np.dtype(self.dtype)
        if dt not in (np.dtype(np.float32), np.dtype(np.float64)):
            raise ParameterError("controller.dtype", str(self.dtype), "must be float32 or float64")
        c = self.controller
        mats = [np.ascontiguousarray(m.T, dtype=dt) for m in (c.A, c.B, c.C, c.D)]
        if c.reference_tau_s > 0:
            fa, fb, fc = reference_filter(c.reference_tau_s, c.dt)
            mats += [np.ascontiguousarray(x.T, dtype=dt) for x in (fa, fb, fc)]
        object.__setattr__(self, "_mats", tuple(mats))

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

    def step(self, state: NDArray[Any], meas: Measurements) -> tuple[Commands, NDArray[Any]]:
        """One cycle: ``c = C x + D y``, ``x+ = A x + B y`` (in ``dtype``)."""
        dt = np.dtype(self.dtype)
        at, bt, ct, dtm = self._mats[:4]
        nc = self.controller.n_states
        x = state.astype(dt, copy=False)
        cmd_in = meas.command_rad.astype(dt)
        xr_new = None
        if len(self._mats) > 4:
            fat, fbt, fct = self._mats[4:]
            xr = x[:, nc:].reshape(-1, 3, 2)
            ref = (xr @ fct)[..., 0]
            xr_new = (xr @ fat + cmd_in[..., None] * fbt[0]).reshape(-1, 6)
            cmd_in = ref
            x = x[:, :nc]
        err = meas.attitude_rad.astype(dt) - cmd_in
        y = np.concatenate([err, meas.rate_rad_s.astype(dt)], axis=1)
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
