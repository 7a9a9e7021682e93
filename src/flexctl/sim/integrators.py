"""Integrator strategies for :func:`flexctl.sim.simulate`.

Each strategy is a small frozen configuration object with ``prepare(plant, clock)``, which
returns a *propagator*: the object that carries the strategy's caches for one plant (matrix
exponentials, RK step matrices) and advances a batch of states over one :class:`InputProfile`.
The propagator is part of the solver state that ``simulate`` takes in and hands back; nothing
is hidden on the strategy objects themselves.

* :class:`RKGill` -- the source's fixed-step Runge-Kutta-Gill 4th-order method. The method is
  data (:data:`GILL`, its Butcher tableau) run by a generic explicit RK stepper
  (:func:`rk_step`). For a linear plant with an input held over a step, every stage of an
  explicit RK method is linear, so one step is the fixed matrix pair
  ``x+ = Phi_rk x + Gamma_rk u``; :func:`rk_linear_step_matrices` derives that pair *from the
  tableau* (stage by stage), and a run of ``k`` steps with a constant input is
  ``Phi_rk^k x + (sum_{j<k} Phi_rk^j) Gamma_rk u`` (cached powers). That is algebraically the
  same as ``k`` RK-Gill steps and differs only by rounding; ``RKGill(stepwise=True)`` applies the
  tableau step by step instead (the reference path, and the only path for nonlinear plants).
  Input edges inside a step (which the PWM rules never produce, since fired widths are even
  counts of 1 ms and the step is 2 ms, but wheel-friction changes and thruster lags do) split
  the step: the step grid stays anchored at the period start, and the partial pieces are RK-Gill
  steps of the shorter length.
* :class:`Exact` -- event-driven exact propagation of a linear plant: over each piece with a
  constant input the ZOH solution ``x(L) = Phi(L) x + Gamma(L) u`` with
  ``[[Phi, Gamma], [0, I]] = expm([[A, B], [0, 0]] L)``, cached per distinct piece length in
  ticks. With the pulse form of :class:`InputProfile` the propagation over a period is done by
  superposition: ``x(T) = Phi(T) x + Gamma(T) u0 + sum_p amp_p (Gamma(T-start_p) -
  Gamma(T-stop_p)) e_p`` -- the same linear map as propagating segment by segment between the
  sorted edges (``Exact(superpose=False)`` does that; the tests check they agree), with a
  different run per batch row at the cost of one batched product.
* :class:`Adaptive` -- SciPy ``solve_ivp`` (any of its methods) between the edges; for nonlinear
  plants, and as a baseline.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from flexctl._validate import one_of, positive
from flexctl.errors import ParameterError
from flexctl.sim.clock import TickClock
from flexctl.sim.plant import LinearPlant, Plant, SwitchedLinearPlant, VaryingLinearPlant
from flexctl.sim.profile import InputProfile
from flexctl.sim.rowwise import matmul_rows

__all__ = [
    "ButcherTableau",
    "GILL",
    "CLASSIC_RK4",
    "rk_step",
    "rk_linear_step_matrices",
    "zoh_matrices",
    "RKGill",
    "Exact",
    "Adaptive",
    "Integrator",
    "Propagator",
]

FloatArray = NDArray[np.float64]
Deriv = Callable[[float, FloatArray, FloatArray], FloatArray]


@dataclass(frozen=True, eq=False)
class ButcherTableau:
    """An explicit Runge-Kutta method as data.

    Parameters
    ----------
    a : ndarray, shape (s, s)
        Stage coefficients (strictly lower triangular).
    b : ndarray, shape (s,)
        Weights.
    c : ndarray, shape (s,)
        Nodes (fractions of the step).
    order : int
        Order of accuracy.
    name : str
    """

    a: FloatArray
    b: FloatArray
    c: FloatArray
    order: int
    name: str

    def __post_init__(self) -> None:
        a = np.asarray(self.a, dtype=float)
        b = np.asarray(self.b, dtype=float)
        c = np.asarray(self.c, dtype=float)
        s = b.shape[0]
        if a.shape != (s, s) or c.shape != (s,):
            raise ParameterError("tableau.a", a.shape, f"must be {s} x {s} with c of length {s}")
        if np.any(np.triu(a) != 0.0):
            raise ParameterError("tableau.a", a.tolist(), "must be strictly lower triangular")
        if abs(b.sum() - 1.0) > 1e-14 or np.max(np.abs(a.sum(axis=1) - c)) > 1e-14:
            raise ParameterError("tableau", self.name, "needs sum(b) = 1 and row sums of a = c")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "c", c)


_R2 = math.sqrt(2.0)
#: Runge-Kutta-Gill 4th order (Gill 1951), the source's integrator.
GILL = ButcherTableau(
    a=np.array(
        [
            [0.0, 0.0, 0.0, 0.0],
            [0.5, 0.0, 0.0, 0.0],
            [(_R2 - 1.0) / 2.0, (2.0 - _R2) / 2.0, 0.0, 0.0],
            [0.0, -_R2 / 2.0, 1.0 + _R2 / 2.0, 0.0],
        ]
    ),
    b=np.array([1.0 / 6.0, (2.0 - _R2) / 6.0, (2.0 + _R2) / 6.0, 1.0 / 6.0]),
    c=np.array([0.0, 0.5, 0.5, 1.0]),
    order=4,
    name="runge-kutta-gill-4",
)

#: The classic 4th-order Runge-Kutta method (for comparison).
CLASSIC_RK4 = ButcherTableau(
    a=np.array([[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1.0, 0]], dtype=float),
    b=np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
    c=np.array([0.0, 0.5, 0.5, 1.0]),
    order=4,
    name="classic-rk4",
)


def rk_step(
    f: Deriv, t: float, x: FloatArray, u: FloatArray, h: float, tableau: ButcherTableau
) -> FloatArray:
    """One explicit Runge-Kutta step of ``x' = f(t, x, u)`` with ``u`` held over the step.

    Parameters
    ----------
    f : callable
        ``f(t, x, u)``, vectorised over the leading batch axis of ``x`` (N, n).
    t : float
        Time at the step start [s].
    x : ndarray, shape (N, n)
    u : ndarray, shape (N, m)
    h : float
        Step [s].
    tableau : ButcherTableau
    """
    s = tableau.b.shape[0]
    ks: list[FloatArray] = []
    for i in range(s):
        xi = x
        for j in range(i):
            if tableau.a[i, j] != 0.0:
                xi = xi + (h * tableau.a[i, j]) * ks[j]
        ks.append(f(t + tableau.c[i] * h, xi, u))
    out = x
    for i in range(s):
        out = out + (h * tableau.b[i]) * ks[i]
    return out


def rk_linear_step_matrices(
    A: FloatArray, B: FloatArray, h: float, tableau: ButcherTableau
) -> tuple[FloatArray, FloatArray]:
    """Step matrices of an explicit RK method on ``x' = A x + B u`` (``u`` held over the step).

    Stage ``i`` is ``k_i = P_i x + Q_i u`` with ``P_i = A (I + h sum_j a_ij P_j)`` and
    ``Q_i = A h sum_j a_ij Q_j + B``; the step is ``Phi = I + h sum_i b_i P_i``,
    ``Gamma = h sum_i b_i Q_i``. Derived from the tableau, so it *is* the method.
    """
    n = A.shape[0]
    eye = np.eye(n)
    s = tableau.b.shape[0]
    P: list[FloatArray] = []
    Q: list[FloatArray] = []
    for i in range(s):
        sp = np.zeros((n, n))
        sq = np.zeros_like(B)
        for j in range(i):
            if tableau.a[i, j] != 0.0:
                sp = sp + tableau.a[i, j] * P[j]
                sq = sq + tableau.a[i, j] * Q[j]
        P.append(A @ (eye + h * sp))
        Q.append(h * (A @ sq) + B)
    Phi = eye + h * sum(tableau.b[i] * P[i] for i in range(s))
    Gamma = h * sum(tableau.b[i] * Q[i] for i in range(s))
    return np.asarray(Phi), np.asarray(Gamma)


def zoh_matrices(A: FloatArray, B: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
    """Exact zero-order-hold pair ``(Phi, Gamma)`` over ``dt`` [s] via one augmented expm."""
    n, m = B.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = A
    aug[:n, n:] = B
    E = sla.expm(aug * dt)
    return np.ascontiguousarray(E[:n, :n]), np.ascontiguousarray(E[:n, n:])


# --------------------------------------------------------------------------------------------
# propagators


class Propagator:
    """Advances a batch of states over one :class:`InputProfile` (base class)."""

    plant: Plant
    clock: TickClock

    def propagate(self, x: FloatArray, profile: InputProfile, t0_ticks: int) -> FloatArray:
        """Return the states (N, n) at the end of ``profile``, starting from ``x`` at ``t0``."""
        raise NotImplementedError


def _segments(profile: InputProfile) -> list[tuple[float, float, FloatArray]]:
    """(a, b, u) for each piece between consecutive edges [ticks] (u is (N, m))."""
    e = profile.edges()
    return [
        (float(a), float(b), profile.value_at(float(a))) for a, b in zip(e[:-1], e[1:], strict=True)
    ]


def _row_profile(profile: InputProfile, i: int) -> InputProfile:
    """Row ``i`` of a batch profile as a one-run profile."""
    return InputProfile.unchecked(profile.length, profile.u0[i: i + 1], profile.cols,
                                  profile.amp[i: i + 1], profile.start[i: i + 1],
                                  profile.stop[i: i + 1])


def _each_row(fn: Callable[[FloatArray, InputProfile, int], FloatArray], x: FloatArray,
              profile: InputProfile, t0_ticks: int) -> FloatArray:
    """``fn`` (a one-run propagation) applied to each row alone: batch-size invariant."""
    out = np.empty_like(x)
    for i in range(x.shape[0]):
        out[i] = fn(x[i: i + 1], _row_profile(profile, i), t0_ticks)[0]
    return out


def _live_pulses(profile: InputProfile) -> list[int]:
    """Indices of the pulses of a one-run profile that act (non-zero width and amplitude)."""
    width = np.subtract(profile.stop[0], profile.start[0])
    if not np.count_nonzero(width):  # the common case (no firing): one cheap test
        return []
    live = np.flatnonzero((width != 0.0) & (profile.amp[0] != 0.0))
    return [int(p) for p in live]


class _LinearSegmentPropagator(Propagator):
    """Segment-by-segment propagation with cached (Phi, Gamma) per segment key."""

    def __init__(self, plant: LinearPlant, clock: TickClock) -> None:
        self.plant = plant
        self.lin = plant
        self.clock = clock
        self.cache: dict[Any, tuple[FloatArray, FloatArray]] = {}

    def segment(self, a: float, b: float) -> tuple[FloatArray, FloatArray]:  # pragma: no cover
        raise NotImplementedError

    def propagate(self, x: FloatArray, profile: InputProfile, t0_ticks: int) -> FloatArray:
        if profile.n_runs > 1:  # each row over its own edges (as alone), not the batch's union
            return _each_row(self._propagate_one, x, profile, t0_ticks)
        return self._propagate_one(x, profile, t0_ticks)

    def _propagate_one(self, x: FloatArray, profile: InputProfile, t0_ticks: int) -> FloatArray:
        for a, b, u in _segments(profile):
            Phi, Gam = self.segment(a, b)
            x = x @ Phi.T + u @ Gam.T
        return x


#: how many (Phi, Gamma) pairs of lengths off whole ticks :class:`ExactPropagator` keeps
_OFF_GRID_KEPT = 64


class ExactPropagator(_LinearSegmentPropagator):
    """Exact ZOH propagation, ``expm`` cached per piece length in ticks.

    For batches, the columns of ``Gamma(L)`` needed by the pulse superposition are gathered from
    a dense, lazily filled table indexed by ``L / grid`` (lengths on the ``grid``, e.g. whole
    milliseconds for PWM edges); lengths off the grid (exactly located events) use the cache.
    """

    def __init__(self, plant: LinearPlant, clock: TickClock, superpose: bool,
                 grid_ticks: int) -> None:
        super().__init__(plant, clock)
        self.superpose = superpose
        self.grid = float(grid_ticks)
        self._dense = np.zeros((0, plant.n_inputs, plant.n_states))  # [L / grid, col, :]
        self._filled = np.zeros(0, dtype=bool)
        self._zero_u0: FloatArray | None = None  # last read-only base input seen to be zero
        # one run: a pulse's column Gamma(T - start)[:, c] - Gamma(T - stop)[:, c] (contiguous),
        # cached for edges on whole ticks (fractional edges, exactly located events, are rare)
        self._pulse_cols: dict[tuple[int, float, float, int], FloatArray] = {}
        # (Phi, Gamma) of lengths off whole ticks (a few per cycle with a wheel event; a cache
        # of every one would grow without bound over a long run: ~20 kB each)
        self._off_grid: dict[float, tuple[FloatArray, FloatArray]] = {}
        self._phi_t: dict[int, FloatArray] = {}  # Phi(w)^T of propagate_pulses_one, per length
        self._wide_hit: tuple[Any, Any, Any, list[tuple[int, int, float, float]]] | None = None

    def phi_gamma(self, length: float) -> tuple[FloatArray, FloatArray]:
        """(Phi, Gamma) over ``length`` ticks (cached per distinct length)."""
        hit = self.cache.get(length)
        if hit is None:
            hit = self._off_grid.get(length)
            if hit is not None:
                return hit
            hit = zoh_matrices(self.lin.A, self.lin.B, length * self.clock.tick_s)
            if float(length).is_integer():
                self.cache[length] = hit
            else:  # an exactly located event: seldom met again, kept for its own cycle only
                if len(self._off_grid) >= _OFF_GRID_KEPT:
                    self._off_grid.clear()
                self._off_grid[length] = hit
        return hit

    def segment(self, a: float, b: float) -> tuple[FloatArray, FloatArray]:
        return self.phi_gamma(b - a)

    def pulse_column(self, length: int, start: float, stop: float, col: int) -> FloatArray:
        """``Gamma(length - start)[:, col] - Gamma(length - stop)[:, col]``: what a unit pulse
        on input ``col`` over ``[start, stop)`` ticks of a period of ``length`` ticks adds to the
        state at its end (cached for edges on whole ticks)."""
        key = (length, start, stop, col)
        hit = self._pulse_cols.get(key)
        if hit is None:
            hit = (self.phi_gamma(length - start)[1][:, col]
                   - self.phi_gamma(length - stop)[1][:, col])
            if start.is_integer() and stop.is_integer():
                self._pulse_cols[key] = hit
        return hit

    def propagate_pulses_one(self, x: FloatArray, t0_ticks: int, w_ticks: int,
                             pulses: list[tuple[float, int, float, float]]) -> FloatArray:
        """One run (``x`` (1, n)) over a period of ``w_ticks`` whose input is only the pulses
        ``(amp, col, start, stop)`` [ticks from the period start] (zero elsewhere): ``x Phi^T``
        (``ndarray.dot``: matmul's ``gemv``, the same bits, less overhead) plus
        :meth:`add_pulses_one`, the operations of :meth:`propagate` on that profile. The
        interface of :meth:`flexctl.sim.varying.VaryingExactPropagator.propagate_pulses_one`
        (``t0_ticks`` is not needed by a fixed plant)."""
        phi_t = self._phi_t.get(w_ticks)
        if phi_t is None:
            phi_t = self._phi_t[w_ticks] = self.phi_gamma(w_ticks)[0].T
        out = x.dot(phi_t)
        return self.add_pulses_one(out, w_ticks, pulses) if pulses else out

    def add_pulses_one(self, out: FloatArray, length: int,
                       pulses: list[tuple[float, int, float, float]]) -> FloatArray:
        """``out`` (1, n) plus the pulses ``(amp, col, start, stop)`` of one run over a period
        of ``length`` ticks, summed in their order into one vector (a pulse of zero amplitude
        adds nothing and is skipped; ``start != stop`` for each). The one-run superposition of
        :meth:`propagate`, also called directly by a closed loop that holds its pulses as
        floats."""
        acc = None
        cached = self._pulse_cols.get  # (pulse_column's cache, looked up here first)
        for a, c, s, e in pulses:
            if a == 0.0:  # zero amplitude: adds nothing
                continue
            col = cached((length, s, e, c))
            if col is None:
                col = self.pulse_column(length, s, e, c)
            if acc is None:
                acc = np.zeros(out.shape[1])
            acc += a * col
        return out if acc is None else out + acc

    def _wide_pulses(self, profile: InputProfile) -> list[tuple[int, int, float, float]]:
        """(index, column, start, stop) of the pulses of a one-run profile with non-zero width
        (``start != stop``), in their order. Kept for the next call when the profile's columns
        and edges are read-only arrays that own their data (the loop's shared edges of a cycle
        whose only changing part is the amplitudes)."""
        cols, start, stop = profile.cols, profile.start, profile.stop
        hit = self._wide_hit
        if hit is not None and hit[0] is cols and hit[1] is start and hit[2] is stop:
            return hit[3]
        wide = [(i, c, s, e) for i, (c, s, e) in enumerate(zip(
            cols.tolist(), start[0].tolist(), stop[0].tolist(), strict=True)) if s != e]
        if all(not v.flags.writeable and v.base is None for v in (cols, start, stop)):
            self._wide_hit = (cols, start, stop, wide)
        return wide

    def gamma_columns(self, lengths: FloatArray, cols: NDArray[np.int64]) -> FloatArray:
        """``Gamma(lengths[..., p])[:, cols[p]]``, shape ``lengths.shape + (n,)``."""
        idx = np.rint(lengths / self.grid).astype(np.int64)
        on = (idx * self.grid == lengths) & (idx >= 0)
        all_on = bool(on.all())
        if all_on:
            top = int(idx.max()) + 1
        else:
            top = int(idx[on].max()) + 1 if on.any() else 0
        if top > self._filled.shape[0]:
            grow = top - self._filled.shape[0]
            n, m = self.lin.n_states, self.lin.n_inputs
            self._dense = np.concatenate([self._dense, np.zeros((grow, m, n))])
            self._filled = np.concatenate([self._filled, np.zeros(grow, dtype=bool)])
        safe = idx if all_on else np.where(on, idx, 0)
        if not self._filled[safe].all():
            for j in np.unique(safe[~self._filled[safe]]):
                self._dense[j] = self.phi_gamma(float(j) * self.grid)[1].T
                self._filled[j] = True
        out = self._dense[safe, cols]  # cols broadcasts along the last axis
        if not all_on:
            for pos in zip(*np.nonzero(~on), strict=True):
                c = int(cols[pos[-1]])
                out[pos] = self.phi_gamma(float(lengths[pos]))[1][:, c]
        return out

    def propagate(self, x: FloatArray, profile: InputProfile, t0_ticks: int) -> FloatArray:
        """Superposition of the pulses on ``x Phi(T)^T``. Every row of a batch goes through the
        one-run arithmetic (row-wise products, pulses summed in the same order), so it equals
        the same run alone bit for bit."""
        if not self.superpose:
            return super().propagate(x, profile, t0_ticks)
        T = profile.length
        Phi, Gam = self.phi_gamma(T)
        out = matmul_rows(x, Phi.T)
        u0 = profile.u0
        if u0 is not self._zero_u0:
            if np.count_nonzero(u0):
                out = out + matmul_rows(u0, Gam.T)
            elif u0.base is None and not u0.flags.writeable:  # a caller's shared read-only zero
                self._zero_u0 = u0
        P = profile.cols.shape[0]
        if P == 0:
            return out
        n_runs = profile.n_runs
        if n_runs == 1:  # only the pulses that act (often none: a PWM cycle without firing)
            amps = profile.amp[0].tolist()
            return self.add_pulses_one(out, T, [(amps[i], c, s, e) for i, c, s, e
                                                in self._wide_pulses(profile)])
        # A pulse that does not act (zero width or amplitude) adds an exact zero to its row's
        # sum, so each row below is its one-run sum over its acting pulses in the same order.
        cols, amp, start, stop = profile.cols, profile.amp, profile.start, profile.stop
        rows, ps = np.nonzero((stop != start) & (amp != 0.0))
        if not rows.size:
            return out
        if rows.size <= max(8, n_runs // 4):
            # few pulses act (PWM batches: a few runs fire per cycle): each row as its one-run
            # propagation (the same sum, in the same order), no gather over the whole batch
            acc = np.zeros_like(out)
            for r, p in zip(rows.tolist(), ps.tolist(), strict=True):
                c = int(cols[p])
                acc[r] += amp[r, p] * (self.phi_gamma(T - float(start[r, p]))[1][:, c]
                                       - self.phi_gamma(T - float(stop[r, p]))[1][:, c])
        else:
            acting = np.unique(ps)
            sel = cols[acting]
            gs = self.gamma_columns(T - start[:, acting], sel)  # (N, P', n)
            ge = self.gamma_columns(T - stop[:, acting], sel)
            a = amp[:, acting]
            acc = np.zeros_like(out)
            for j in range(acting.size):  # pulse by pulse, as the one-run sum
                acc += a[:, j, None] * (gs[:, j] - ge[:, j])
        return out + acc


class SwitchedExactPropagator(Propagator):
    """Exact propagation of a :class:`SwitchedLinearPlant`: segment by segment between the
    input edges, each with the ZOH pair of ``A`` for the segment's on/off pattern (cached per
    pattern and length). Batch rows are propagated one by one (each has its own edges)."""

    def __init__(self, plant: SwitchedLinearPlant, clock: TickClock) -> None:
        self.plant = plant
        self.switched = plant
        self.clock = clock
        self.cache: dict[tuple[tuple[bool, ...], float], tuple[FloatArray, FloatArray]] = {}

    def phi_gamma(self, pattern: tuple[bool, ...], length: float) -> tuple[FloatArray, FloatArray]:
        """(Phi, Gamma) over ``length`` ticks with the switches in ``pattern`` (cached)."""
        key = (pattern, length)
        hit = self.cache.get(key)
        if hit is None:
            p = self.switched
            hit = zoh_matrices(p.A_for(pattern), p.B, length * self.clock.tick_s)
            self.cache[key] = hit
        return hit

    def propagate(self, x: FloatArray, profile: InputProfile, t0_ticks: int) -> FloatArray:
        out = np.empty_like(x)
        for i in range(x.shape[0]):
            xi = x[i: i + 1]
            for a, b, u in _segments(_row_profile(profile, i)):
                Phi, Gam = self.phi_gamma(self.switched.pattern(u[0]), b - a)
                xi = xi @ Phi.T + u @ Gam.T
            out[i] = xi[0]
        return out


class RKGillPropagator(_LinearSegmentPropagator):
    """RK step matrices from the tableau; cached powers for runs of whole steps."""

    def __init__(self, plant: LinearPlant, clock: TickClock, step: int, tableau: ButcherTableau):
        super().__init__(plant, clock)
        self.step = step
        self.tableau = tableau
        self._partial: dict[float, tuple[FloatArray, FloatArray]] = {}
        n, m = plant.n_states, plant.n_inputs
        self._pow: list[tuple[FloatArray, FloatArray]] = [(np.eye(n), np.zeros((n, m)))]
        self._sums: FloatArray | None = None

    def step_matrices(self, length: float) -> tuple[FloatArray, FloatArray]:
        """RK step pair for one step of ``length`` ticks (cached)."""
        hit = self._partial.get(length)
        if hit is None:
            hit = rk_linear_step_matrices(
                self.lin.A, self.lin.B, length * self.clock.tick_s, self.tableau
            )
            self._partial[length] = hit
        return hit

    def powers(self, k: int) -> tuple[FloatArray, FloatArray]:
        """``(Phi^k, sum_{j<k} Phi^j Gamma)`` for ``k`` whole steps."""
        Phi1, Gam1 = self.step_matrices(self.step)
        while len(self._pow) <= k:
            Pk, Sk = self._pow[-1]
            self._pow.append((Phi1 @ Pk, Phi1 @ Sk + Gam1))
        return self._pow[k]

    def propagate(self, x: FloatArray, profile: InputProfile, t0_ticks: int) -> FloatArray:
        """A period of ``K`` whole steps. One run: without acting pulses, the cached power pair
        (bit-identical to the segment path), else segment by segment. A batch with every edge on
        the step grid (PWM pulses at 2 ms): superposition on the cached sums
        ``S_k = sum_{j<k} Phi_rk^j Gamma_rk`` (a pulse over steps ``[a, b)`` adds
        ``amp (S_{K-a} - S_{K-b}) e_col``, algebraically the map of stepping through the
        period, different by rounding); otherwise segment by segment over the union of edges."""
        T, h = profile.length, self.step
        if T % h:
            return super().propagate(x, profile, t0_ticks)
        K = T // h
        PhiK, SK = self.powers(K)
        if profile.n_runs == 1:
            if _live_pulses(profile):  # pieces between the edges, as stepping (rare: firings)
                return super().propagate(x, profile, t0_ticks)
            out = x @ PhiK.T  # no pulse acts: K whole steps with the base input
            if np.count_nonzero(profile.u0):
                out = out + profile.u0 @ SK.T
            return out
        # a batch: every row as alone -- the rows without acting pulses by the power pair
        # (row-wise products), the others segment by segment over their own edges
        out = matmul_rows(x, PhiK.T)
        if np.count_nonzero(profile.u0):
            out = out + matmul_rows(profile.u0, SK.T)
        acting = np.flatnonzero(np.any((profile.stop != profile.start) & (profile.amp != 0.0),
                                       axis=1))
        for i in acting.tolist():
            out[i] = self._propagate_one(x[i: i + 1], _row_profile(profile, i), t0_ticks)[0]
        return out

    def sums_table(self, k: int) -> FloatArray:
        """``S_j^T`` for ``j = 0 .. k`` stacked, shape (k + 1, m, n) (cached)."""
        tab = self._sums
        if tab is None or tab.shape[0] <= k:
            self.powers(k)
            tab = np.stack([S.T for _, S in self._pow[: max(k + 1, len(self._pow))]])
            self._sums = tab
        return tab

    def segment(self, a: float, b: float) -> tuple[FloatArray, FloatArray]:
        h = self.step
        key = (a % h, b - a)
        hit = self.cache.get(key)
        if hit is not None:
            return hit
        n = self.plant.n_states
        Phi = np.eye(n)
        Gam = np.zeros((n, self.plant.n_inputs))
        pos = a
        if pos % h:  # partial step up to the next grid point (or to b)
            nxt = min((pos // h + 1) * h, b)
            P1, G1 = self.step_matrices(nxt - pos)
            Phi, Gam = P1 @ Phi, P1 @ Gam + G1
            pos = nxt
        k = int((b - pos) // h)
        if k:
            Pk, Sk = self.powers(k)
            Phi, Gam = Pk @ Phi, Pk @ Gam + Sk
            pos += k * h
        if pos < b:  # trailing partial step
            P1, G1 = self.step_matrices(b - pos)
            Phi, Gam = P1 @ Phi, P1 @ Gam + G1
        self.cache[key] = (Phi, Gam)
        return Phi, Gam


class StepwisePropagator(Propagator):
    """Generic tableau stepping (any plant): grid anchored at the period start, split at edges."""

    def __init__(
        self, plant: Plant, clock: TickClock, step: int,
        tableau: ButcherTableau,
    ) -> None:
        self.plant = plant
        self.clock = clock
        self.step = step
        self.tableau = tableau

    def propagate(self, x: FloatArray, profile: InputProfile, t0_ticks: int) -> FloatArray:
        if profile.n_runs > 1:  # each row on its own grid split at its own edges (as alone)
            return _each_row(self._propagate_one, x, profile, t0_ticks)
        return self._propagate_one(x, profile, t0_ticks)

    def _propagate_one(self, x: FloatArray, profile: InputProfile, t0_ticks: int) -> FloatArray:
        grid = np.arange(0, profile.length + 1, self.step, dtype=float)
        pts = np.unique(np.concatenate([grid, profile.edges()]))
        edges = profile.edges()
        tick = self.clock.tick_s
        j = 0
        u = profile.value_at(0)
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            while j + 1 < len(edges) and edges[j + 1] <= a:
                j += 1
                u = profile.value_at(float(edges[j]))
            x = rk_step(self.plant.f, (t0_ticks + a) * tick, x, u, (b - a) * tick, self.tableau)
        return x


class AdaptivePropagator(Propagator):
    """``solve_ivp`` over each piece between edges, each run of a batch alone (its own steps and
    error control: a run's result does not depend on the other runs)."""

    def __init__(
        self, plant: Plant, clock: TickClock, method: str,
        rtol: float, atol: float,
    ) -> None:
        self.plant = plant
        self.clock = clock
        self.method = method
        self.rtol = rtol
        self.atol = atol

    def propagate(self, x: FloatArray, profile: InputProfile, t0_ticks: int) -> FloatArray:
        if profile.n_runs > 1:
            return _each_row(self._propagate_one, x, profile, t0_ticks)
        return self._propagate_one(x, profile, t0_ticks)

    def _propagate_one(self, x: FloatArray, profile: InputProfile, t0_ticks: int) -> FloatArray:
        tick = self.clock.tick_s
        shape = x.shape
        for a, b, u in _segments(profile):
            def rhs(t: float, y: FloatArray, u: FloatArray = u) -> FloatArray:
                return self.plant.f(t, y.reshape(shape), u).ravel()

            sol = solve_ivp(
                rhs, ((t0_ticks + a) * tick, (t0_ticks + b) * tick), x.ravel(),
                method=self.method, rtol=self.rtol, atol=self.atol,
            )
            if not sol.success:
                raise ParameterError("integrator", self.method, f"solve_ivp failed: {sol.message}")
            x = sol.y[:, -1].reshape(shape)
        return x


# --------------------------------------------------------------------------------------------
# strategies


@dataclass(frozen=True)
class RKGill:
    """Fixed-step Runge-Kutta-Gill (4th order), the source's method.

    Parameters
    ----------
    step : float
        Step [s] (default 0.002 s); must be a whole number of clock ticks.
    stepwise : bool
        Apply the tableau step by step (reference path). Default False: for linear plants, use
        the step matrices derived from the tableau and their cached powers (same map).
    tableau : ButcherTableau
        The method (default :data:`GILL`).
    """

    step: float = 0.002
    stepwise: bool = False
    tableau: ButcherTableau = field(default=GILL)

    def __post_init__(self) -> None:
        positive("integrator.step", self.step)

    def prepare(self, plant: Plant, clock: TickClock) -> Propagator:
        """Propagator (with its caches) for ``plant``."""
        h = clock.period_ticks("integrator.step", self.step)
        if isinstance(plant, LinearPlant) and not self.stepwise:
            return RKGillPropagator(plant, clock, h, self.tableau)
        return StepwisePropagator(plant, clock, h, self.tableau)


@dataclass(frozen=True)
class Exact:
    """Exact event-driven ZOH propagation of a linear plant (matrix exponential).

    Parameters
    ----------
    superpose : bool
        Propagate a period by pulse superposition (default) or segment by segment. A
        :class:`~flexctl.sim.SwitchedLinearPlant` is always propagated segment by segment (one
        ``expm`` per on/off pattern and piece length). A
        :class:`~flexctl.sim.VaryingLinearPlant` (turning drives) is propagated by the tabulated
        first-order Dyson step of :mod:`flexctl.sim.varying` (always by superposition).
    grid_s : float
        Edge grid [s] of the dense table used for batches (default 0.001 s, the PWM count);
        edges off the grid are still exact (cached per length instead).
    """

    superpose: bool = True
    grid_s: float = 0.001

    def __post_init__(self) -> None:
        positive("integrator.grid_s", self.grid_s)

    def prepare(self, plant: Plant, clock: TickClock) -> Propagator:
        """Propagator (with its expm cache) for ``plant``."""
        if isinstance(plant, SwitchedLinearPlant):
            return SwitchedExactPropagator(plant, clock)
        if isinstance(plant, VaryingLinearPlant):  # turning drives: flexctl.sim.varying
            from flexctl.sim.varying import VaryingExactPropagator

            return VaryingExactPropagator(plant, clock,
                                          clock.period_ticks("integrator.grid_s", self.grid_s))
        if not isinstance(plant, LinearPlant):
            raise ParameterError(
                "integrator", "exact", "needs a linear plant (use Adaptive or RKGill)"
            )
        return ExactPropagator(plant, clock, self.superpose,
                               clock.period_ticks("integrator.grid_s", self.grid_s))


_IVP_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")


@dataclass(frozen=True)
class Adaptive:
    """Adaptive-step integration with SciPy ``solve_ivp``.

    Parameters
    ----------
    rtol, atol : float
        Tolerances passed to ``solve_ivp``.
    method : str
        One of RK45, RK23, DOP853, Radau, BDF, LSODA.
    """

    rtol: float = 1e-9
    atol: float = 1e-12
    method: str = "DOP853"

    def __post_init__(self) -> None:
        positive("integrator.rtol", self.rtol)
        positive("integrator.atol", self.atol)
        one_of("integrator.method", self.method, _IVP_METHODS)

    def prepare(self, plant: Plant, clock: TickClock) -> Propagator:
        """Propagator for ``plant``."""
        return AdaptivePropagator(plant, clock, self.method, self.rtol, self.atol)


Integrator = RKGill | Exact | Adaptive
