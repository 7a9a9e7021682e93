"""The one simulation entry point: :func:`simulate`.

A run is a sequence of periods (control cycles) of ``period_ticks``. At the start of each period
the input over that period comes either from a ``controller`` callback (closed loop) or from a
pre-recorded ``schedule`` of :class:`InputProfile` (open loop / replay); the integrator's
propagator then advances the whole batch (leading axis N of independent runs) over the period.
The solver state (:class:`SimState`: tick, states, propagator with its caches) is passed in and
returned, so a run can be continued or split without hidden state.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from flexctl.errors import ParameterError
from flexctl.sim.clock import TickClock
from flexctl.sim.integrators import Integrator, Propagator
from flexctl.sim.plant import Plant
from flexctl.sim.profile import InputProfile

__all__ = ["SimState", "SimResult", "simulate"]

FloatArray = NDArray[np.float64]
Controller = Callable[[int, FloatArray], InputProfile]
PlantUpdate = Callable[[int], "Plant | None"]


@dataclass
class SimState:
    """Solver state between calls of :func:`simulate`.

    Attributes
    ----------
    t_ticks : int
        Current time [ticks].
    x : ndarray, shape (N, n)
        Current states of the batch.
    propagator : Propagator
        The integrator's propagator for the current plant (holds its caches).
    """

    t_ticks: int
    x: FloatArray
    propagator: Propagator


@dataclass(frozen=True)
class SimResult:
    """Result of :func:`simulate`.

    Attributes
    ----------
    t_ticks : ndarray of int, shape (K + 1,)
        Period boundaries [ticks].
    t_s : ndarray, shape (K + 1,)
        The same in seconds [s].
    x : ndarray, shape (K + 1, N, n) or None
        States at the period boundaries (None if ``record=False``).
    state : SimState
        Final solver state (pass it back in to continue).
    """

    t_ticks: NDArray[np.int64]
    t_s: FloatArray
    x: FloatArray | None
    state: SimState


def simulate(
    plant: Plant,
    integrator: Integrator,
    x0: FloatArray | None = None,
    *,
    duration_ticks: int,
    period_ticks: int,
    clock: TickClock | None = None,
    controller: Controller | None = None,
    schedule: Sequence[InputProfile] | None = None,
    plant_update: PlantUpdate | None = None,
    state: SimState | None = None,
    record: bool = True,
    progress: Callable[[int, int], None] | None = None,
    sample_ticks: int | None = None,
    observer: Callable[[int, FloatArray], None] | None = None,
) -> SimResult:
    """Simulate a plant over ``duration_ticks`` in periods of ``period_ticks``.

    Parameters
    ----------
    plant : LinearPlant, SwitchedLinearPlant or NonlinearPlant
        The plant (its state and input sizes fix ``n`` and ``m``).
    integrator : RKGill, Exact or Adaptive
        Integration strategy.
    x0 : ndarray, shape (n,) or (N, n), optional
        Initial states (N independent runs); required unless ``state`` is given.
    duration_ticks : int
        Length of the run [ticks]; a whole number of periods.
    period_ticks : int
        Control period [ticks].
    clock : TickClock, optional
        Tick length (default 1 us).
    controller : callable, optional
        ``controller(t_ticks, x) -> InputProfile`` called at each period start with the current
        states (N, n); returns the input over the coming period.
    schedule : sequence of InputProfile, optional
        Pre-recorded inputs, one per period (replay). Exactly one of ``controller`` and
        ``schedule`` must be given.
    plant_update : callable, optional
        ``plant_update(t_ticks) -> plant or None`` called at each period start; a returned plant
        (e.g. with a new paddle angle) replaces the current one from that period on.
    state : SimState, optional
        Continue from this solver state (``x0`` must then be None).
    record : bool
        Keep the states at every period boundary (default True).
    progress : callable, optional
        ``progress(k_done, k_total)`` after each period.
    sample_ticks : int, optional
        With ``observer``: also sample inside each period every ``sample_ticks`` (a divisor of
        ``period_ticks``, e.g. the 2 ms dynamics step). The period is then propagated piece by
        piece (:meth:`InputProfile.window`), which is the same map for the exact method and for
        RK-Gill when the pieces are whole steps.
    observer : callable, optional
        ``observer(t_ticks, x)`` at every sample instant inside the periods (not at the period
        boundaries, which ``record`` keeps), states (N, n).

    Returns
    -------
    SimResult
    """
    clock = clock or TickClock()
    if (controller is None) == (schedule is None):
        raise ParameterError("controller/schedule", None, "give exactly one of the two")
    if period_ticks < 1:
        raise ParameterError("period_ticks", period_ticks, "must be >= 1")
    if duration_ticks < 0 or duration_ticks % period_ticks:
        raise ParameterError(
            "duration_ticks", duration_ticks, f"must be a non-negative multiple of {period_ticks}"
        )
    n_periods = duration_ticks // period_ticks
    if (observer is None) != (sample_ticks is None):
        raise ParameterError("sample_ticks/observer", sample_ticks, "give both or neither")
    if sample_ticks is not None and (sample_ticks < 1 or period_ticks % sample_ticks):
        raise ParameterError("sample_ticks", sample_ticks, f"must divide {period_ticks}")
    if schedule is not None and len(schedule) < n_periods:
        raise ParameterError("schedule", len(schedule), f"needs at least {n_periods} profiles")
    # every matrix here is small: BLAS threads only cost (a multi-threaded OpenBLAS made one
    # 49 x 49 expm ~100x slower on a loaded 2-core machine), so one thread inside the run
    with threadpool_limits(limits=1, user_api="blas"):
        if state is None:
            if x0 is None:
                raise ParameterError("x0", None, "is required when no state is given")
            x = np.array(x0, dtype=float, ndmin=2)
            if x.ndim != 2 or x.shape[1] != plant.n_states:
                raise ParameterError("x0", x.shape, f"must have shape (N, {plant.n_states})")
            if not math.isfinite(float(x.sum())):  # one reduction: NaN/inf anywhere shows
                raise ParameterError("x0", "values", "must be finite")
            state = SimState(0, x, integrator.prepare(plant, clock))
        elif x0 is not None:
            raise ParameterError("x0", "given", "must be None when continuing from a state")
        t = state.t_ticks
        x = state.x
        prop = state.propagator
        t_out = t + np.arange(n_periods + 1, dtype=np.int64) * period_ticks
        xs = np.empty((n_periods + 1,) + x.shape) if record else None
        if xs is not None:
            xs[0] = x
        for k in range(n_periods):
            if plant_update is not None:
                new = plant_update(t)
                if new is not None and new is not prop.plant:
                    prop = integrator.prepare(new, clock)
            if controller is not None:
                prof = controller(t, x)
            else:
                prof = schedule[k]  # type: ignore[index]
            if prof.length != period_ticks or prof.n_runs != x.shape[0]:
                raise ParameterError(
                    "profile", (prof.length, prof.n_runs),
                    f"must cover {period_ticks} ticks for {x.shape[0]} runs",
                )
            if sample_ticks is None:
                x = prop.propagate(x, prof, t)
            else:
                assert observer is not None
                for a in range(0, period_ticks, sample_ticks):
                    if a:
                        observer(t + a, x)
                    x = prop.propagate(x, prof.window(a, a + sample_ticks), t + a)
            t += period_ticks
            if not math.isfinite(np.add.reduce(x, axis=None)):  # NaN/inf anywhere shows
                raise ParameterError("simulation", float(t * clock.tick_s),
                                     "state became non-finite")
            if xs is not None:
                xs[k + 1] = x
            if progress is not None:
                progress(k + 1, n_periods)
    return SimResult(t_out, clock.seconds(t_out), xs, SimState(t, x, prop))
