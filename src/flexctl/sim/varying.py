"""Exact-enough propagation of slowly time-varying linear plants (turning drives).

Plant: ``x' = A(t) x + B(t) u`` (:class:`flexctl.sim.VaryingLinearPlant`) with matrices that
change by O(1) over hours and by ~1e-5 over a control period (a solar array turning once a day).
Over one period ``[0, w]`` (a profile of ``w`` ticks) we expand the exact transition about the
period midpoint ``t_m``: with ``A~ = [[A, B], [0, 0]]`` (the input held as a state) and
``dA~(t) = A~(t) - A~(t_m) = (t - t_m) X + O(rate^2)``, ``X = dA~/dt (t_m)``, the Dyson series in
the interaction picture gives, for any piece ``[a, a + L]`` of the period,

    U(a + L, a) = e^{A~ L} + J1(L) + (a - t_m) J0(L) + R,
    J0(L) = int_0^L e^{A~ (L - s)} X e^{A~ s} ds,   J1(L) = int_0^L s e^{A~ (L - s)} X e^{A~ s} ds,

(``J0`` is the Frechet derivative of ``e^{A~ L}`` in the direction ``L X``), with a remainder
``R`` of second order in the variation over the piece. Unlike a Magnus step, whose series needs
``|A| L < pi`` (the 2.8 Hz ETS-VI mode turns 4.4 rad per 0.25 s cycle), this converges for any
``|A| L``: its terms carry powers of ``|X| L^2``, not of ``|A| L``. ``e^{A~ L}``, ``J0`` and ``J1``
are the blocks of one matrix exponential (Van Loan):
``expm([[A~, X, 0], [0, A~, U], [0, 0, A~]] L) = [[e^{A~ L}, J0, J1], [0, ., .], [0, 0, .]]``.

A period is then propagated by pulse superposition as in :class:`flexctl.sim.Exact`:
``x(w) = F x + G(w) u0 + sum_p amp_p (G(w - start_p) - G(w - stop_p)) e_p`` with
``F = [e^{A L} + J1 - (L/2) J0]_xx`` at ``L = w`` and, for the input held from ``w - L`` to the
end, ``G(L) = [e^{A~ L} + J1(L) + (w/2 - L) J0(L)]_xu``. Both are smooth functions of ``t_m``:
they are computed at nodes ``t_j = j * node_spacing_s`` (with ``A(t_j)`` and a central-difference
``dA/dt``) and interpolated in ``t_m`` by the polynomial through the ``degree + 1`` nodes around
``t_m`` (centred monomial basis; the interpolated state is one row-wise product with the stacked
coefficient matrices). ``G`` columns on the ``grid_s`` edge grid (PWM: 1 ms) come from an exact
recursion over the grid at each node; off-grid lengths (exactly located events) from a Taylor
series in the offset to the nearest grid point. See ``docs/simulation.md`` ("Time-varying plants")
for the error bound (:func:`dyson_local_bound`) and its check against ``solve_ivp``.

Batch rows: every product over the rows is :func:`flexctl.sim.rowwise.matmul_rows`, the
interpolation weights are shared by all rows (one time), and each row's pulses are summed in its
one-run order, so every run of a batch is bit-identical to the same run alone.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from flexctl._validate import finite_array, positive
from flexctl.errors import ParameterError
from flexctl.sim.clock import TickClock
from flexctl.sim.integrators import Propagator
from flexctl.sim.plant import VaryingLinearPlant
from flexctl.sim.profile import InputProfile
from flexctl.sim.rowwise import matmul_rows

__all__ = [
    "VaryingExactPropagator",
    "OutputTrack",
    "node_spacing",
    "first_order_blocks",
    "grid_tables",
    "dyson_local_bound",
    "DEFAULT_NODE_SPACING_DEG",
]

FloatArray = NDArray[np.float64]

#: Default node spacing of the interpolation, in degrees of the fastest drive (with the default
#: degree 13: interpolation error ~5e-14 of the largest entry of the period map for ETS-VI).
DEFAULT_NODE_SPACING_DEG = 6.0
#: Sub-blocks per node interval in which the interpolation polynomial is re-expanded about the
#: sub-block centre and truncated (its terms fall like (1/8)^q there: 6 kept at one turn a day,
#: 180 s sub-blocks); the maps of a sub-block's periods are then one matrix product (a chunk).
_SUB_BLOCKS = 8
#: Terms dropped by the truncation sum to at most this fraction of the largest entry.
_TRUNCATION = 1e-17
#: Periods at least this long [ticks] take their maps from a sub-block's precomputed chunk.
_CHUNK_MIN_TICKS = 10_000
#: At most this many periods per chunk (8 MB of maps for ETS-VI).
_CHUNK_PERIODS = 512


def node_spacing(rates_rad_s: Any, spacing_deg: float = DEFAULT_NODE_SPACING_DEG) -> float:
    """Node spacing in time [s] for drives turning at ``rates_rad_s`` [rad/s].

    ``spacing_deg`` [deg] of the fastest drive (at one turn a day, 4 deg = 960 s). Raises if no
    drive turns (a fixed plant is an ordinary :class:`flexctl.sim.LinearPlant`).
    """
    rates = np.abs(finite_array("drive rates", rates_rad_s)).reshape(-1)
    sp = positive("node_spacing_deg", spacing_deg)
    fastest = float(rates.max()) if rates.size else 0.0
    if fastest == 0.0:
        raise ParameterError("drive rates", rates.tolist(),
                             "at least one drive must turn (use a fixed LinearPlant otherwise)")
    return math.radians(sp) / fastest


def _augmented(A: FloatArray, B: FloatArray) -> FloatArray:
    n, m = B.shape
    out = np.zeros((n + m, n + m))
    out[:n, :n] = A
    out[:n, n:] = B
    return out


def first_order_blocks(A: FloatArray, B: FloatArray, A_dot: FloatArray, B_dot: FloatArray,
                       length_s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Top rows of ``e^{A~ L}``, ``J0(L)`` and ``J1(L)`` (each (n, n + m)) by one expm.

    ``A~ = [[A, B], [0, 0]]``, ``X = [[A_dot, B_dot], [0, 0]]`` (see the module docstring):
    ``expm([[A~, X, 0], [0, A~, U], [0, 0, A~]] L)``, whose (1, 2) block is
    ``int_0^L e^{A~(L-s)} X e^{A~ s} ds`` and (1, 3) block ``int_0^L s e^{A~(L-s)} X e^{A~ s} ds``.

    Parameters
    ----------
    A, B : ndarray
        System (n, n) [1/s] and input (n, m) matrices at the expansion time.
    A_dot, B_dot : ndarray
        Their time derivatives [1/s^2, 1/s per input unit].
    length_s : float
        Piece length L [s].
    """
    n, m = B.shape
    k = n + m
    Aa = _augmented(A, B)
    Xa = _augmented(A_dot, B_dot)
    Z = np.zeros((3 * k, 3 * k))
    for b in range(3):
        Z[b * k:(b + 1) * k, b * k:(b + 1) * k] = Aa
    Z[:k, k:2 * k] = Xa
    Z[k:2 * k, 2 * k:] = np.eye(k)
    E = sla.expm(Z * length_s)
    return (np.ascontiguousarray(E[:n, :k]), np.ascontiguousarray(E[:n, k:2 * k]),
            np.ascontiguousarray(E[:n, 2 * k:]))


def grid_tables(A: FloatArray, B: FloatArray, A_dot: FloatArray, B_dot: FloatArray,
                h_s: float, n_steps: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Input blocks of ``e^{A~ L}``, ``J0(L)``, ``J1(L)`` on the grid ``L = k h``, k = 0..n_steps.

    Exact recursion from the blocks at ``h`` (one :func:`first_order_blocks` call):
    ``Gam(L+h) = Phi(h) Gam(L) + Gam(h)``,
    ``J0(L+h) = Phi(h) J0(L) + J0xx(h) Gam(L) + J0xu(h)``,
    ``J1(L+h) = Phi(h) J1(L) + L (J0xx(h) Gam(L) + J0xu(h)) + J1xx(h) Gam(L) + J1xu(h)``
    (splitting the integrals at ``L``). Returns three arrays of shape (n_steps + 1, m, n)
    (transposed: ``[k, c, :]`` is input column ``c`` at length ``k h``).
    """
    n, m = B.shape
    P, J0, J1 = first_order_blocks(A, B, A_dot, B_dot, h_s)
    phi_h, gam_h = P[:, :n], P[:, n:]
    side = np.vstack([J0[:, :n], J1[:, :n]])  # (2n, n)
    j0u, j1u = J0[:, n:], J1[:, n:]
    out = np.zeros((n_steps + 1, 3, m, n))
    S = np.zeros((n, 3 * m))
    for k in range(n_steps):
        g = S[:, :m]
        pg = side @ g
        p0 = pg[:n] + j0u
        add = np.hstack([gam_h, p0, (k * h_s) * p0 + pg[n:] + j1u])
        S = phi_h @ S + add
        out[k + 1] = S.reshape(n, 3, m).transpose(1, 2, 0)
    return (np.ascontiguousarray(out[:, 0]), np.ascontiguousarray(out[:, 1]),
            np.ascontiguousarray(out[:, 2]))


def dyson_local_bound(kappa: float, a_norm: float, b_norm: float, length_s: float,
                      deriv_err: float = 0.0) -> float:
    """Bound on ``|U(a + L, a) - e^{A~ L} - J1 - (a - t_m) J0|`` for a piece of length L.

    With ``|e^{A~ t}| <= kappa`` for ``0 <= t <= L``, ``|dA~/dt| <= a_norm``,
    ``|d^2 A~/dt^2| <= b_norm`` over the piece and an error ``deriv_err`` of the X used:

        kappa^2 b L^3 / 24 + kappa (e^q - 1 - q) + kappa^2 deriv_err L^2 / 4,  q = kappa a L^2 / 4

    (first term: the curvature of A~ in the first-order Dyson term, ``int |s - L/2|^2 / 2``;
    second: the Dyson terms of order >= 2, ``|D_k| <= kappa^{k+1} (a L^2/4)^k / k!``; third: X).
    The norm is the induced 2-norm of the augmented state [x; u]. Stated for a piece centred at
    ``t_m``; a piece ending at the period end (``L <= w``) has ``|s - t_m| <= L`` instead of
    ``L / 2``, so its bound is at most 4x (curvature) and 16x (second order) larger: use
    :func:`dyson_local_bound` with ``2 L``.
    """
    L = float(length_s)
    q = kappa * a_norm * L * L / 4.0
    return (kappa * kappa * b_norm * L ** 3 / 24.0 + kappa * (math.expm1(q) - q)
            + kappa * kappa * deriv_err * L * L / 4.0)


@dataclass
class _Node:
    """Everything tabulated at one node time."""

    t_s: float
    A: FloatArray
    B: FloatArray
    A_dot: FloatArray
    B_dot: FloatArray
    windows: dict[int, FloatArray] = field(default_factory=dict)  # w ticks -> (n, n + m)
    grid: FloatArray | None = None  # (K+1, m, 3, n): Gam, J0, J1 of each input column
    outputs: dict[str, FloatArray] = field(default_factory=dict)


class VaryingExactPropagator(Propagator):
    """Propagator of a :class:`flexctl.sim.VaryingLinearPlant` (see the module docstring).

    Created by ``Exact().prepare(plant, clock)``; holds the node cache (a sliding window of
    nodes and interval coefficients, so memory does not grow with the run length).
    """

    def __init__(self, plant: VaryingLinearPlant, clock: TickClock, grid_ticks: int) -> None:
        self.plant = plant
        self.vplant = plant
        self.clock = clock
        self.grid_ticks = int(grid_ticks)
        self.h_s = self.grid_ticks * clock.tick_s
        self.delta = float(plant.node_spacing_s)
        self.n, self.m = int(plant.n_states), int(plant.n_inputs)
        k = int(plant.degree) + 1
        self.k = k
        self.offsets = np.arange(k) - (k // 2 - 1)  # nodes i + o around interval [i, i + 1)
        self._vinv = _vandermonde_inverse([Fraction(2 * int(o) - 1, 2) for o in self.offsets])
        self._q = np.arange(k, dtype=float)
        # re-expansion about sub-block centres: p(u) = sum_q c_q u^q, u = u_b + v / S with
        # v in [-1/2, 1/2): d_r = sum_{q >= r} binom(q, r) u_b^(q - r) S^-r c_q
        S = _SUB_BLOCKS
        self._trans = np.zeros((S, k, k))
        for b in range(S):
            ub = -0.5 + (b + 0.5) / S
            for q in range(k):
                for r in range(q + 1):
                    self._trans[b, r, q] = math.comb(q, r) * ub ** (q - r) * S ** (-r)
        self._local_cache: dict[tuple[int, int], dict[tuple[Any, ...], Any]] = {}
        self._nodes: dict[int, _Node] = {}
        self._coef: dict[int, dict[tuple[Any, ...], Any]] = {}  # interval -> key -> coefficients
        self._cycle_cols: dict[tuple[float, int], FloatArray] = {}
        self._cycle_mats: tuple[FloatArray, ...] | None = None
        # whole-period pulse columns by chunk (:meth:`_full_column`): (w, phase, first, end)
        # and the columns made so far, col -> (end - first, n)
        self._full_key: tuple[int, int, int, int, int] | None = None
        self._full_p: FloatArray = np.zeros((0, 0))
        self._full_cols: dict[int, FloatArray] = {}
        self._chunk: tuple[int, int, int, FloatArray] | None = None  # w, first, end, maps
        self.stats = {"nodes": 0, "expm": 0, "intervals": 0, "offgrid_columns": 0, "chunks": 0}
        self._out_memo: dict[tuple[str, float], FloatArray] = {}
        self._pow_memo: tuple[float, FloatArray] | None = None

    # ------------------------------------------------------------------ nodes and intervals
    def node(self, j: int) -> _Node:
        """The data at node ``j`` (time ``j * node_spacing_s``), computed on first use."""
        nd = self._nodes.get(j)
        if nd is not None:
            return nd
        t = j * self.delta
        d = self.vplant.step_s
        A, B = self._matrices(t)
        Ap, Bp = self._matrices(t + d)
        Am, Bm = self._matrices(t - d)
        nd = _Node(t, A, B, (Ap - Am) / (2 * d), (Bp - Bm) / (2 * d))
        if self.vplant.outputs is not None:
            nd.outputs = {str(key): np.array(val, dtype=float)
                          for key, val in self.vplant.outputs(t).items()}
        self._nodes[j] = nd
        self.stats["nodes"] += 1
        return nd

    def _matrices(self, t: float) -> tuple[FloatArray, FloatArray]:
        A, B = self.vplant.matrices(float(t))
        A = np.asarray(A, dtype=float)
        B = np.asarray(B, dtype=float)
        if A.shape != (self.n, self.n) or B.shape != (self.n, self.m):
            raise ParameterError("plant.matrices", (A.shape, B.shape),
                                 f"must return A ({self.n}, {self.n}) and B ({self.n}, {self.m})")
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
            raise ParameterError("plant.matrices", f"t = {t:g} s", "returned non-finite values")
        return A, B

    def _window(self, nd: _Node, w_ticks: int) -> FloatArray:
        hit = nd.windows.get(w_ticks)
        if hit is None:
            L = w_ticks * self.clock.tick_s
            P, J0, J1 = first_order_blocks(nd.A, nd.B, nd.A_dot, nd.B_dot, L)
            self.stats["expm"] += 1
            hit = P + J1 - (0.5 * L) * J0
            nd.windows[w_ticks] = hit
        return hit

    def _grid(self, nd: _Node, k_needed: int) -> FloatArray:
        g = nd.grid
        if g is None or g.shape[0] <= k_needed:
            top = max(k_needed, 0 if g is None else g.shape[0] - 1)
            g = np.ascontiguousarray(np.stack(grid_tables(nd.A, nd.B, nd.A_dot, nd.B_dot,
                                                          self.h_s, top), axis=2))
            self.stats["expm"] += 1
            nd.grid = g
        return g

    def _locate(self, t_s: float) -> tuple[int, FloatArray]:
        """Interval index and the powers ``u^q`` of the centred local variable at ``t_s``."""
        s = t_s / self.delta
        i = math.floor(s)
        u = s - i - 0.5
        return i, u ** self._q

    def _locate_local(self, t_s: float) -> tuple[int, int, float]:
        """Interval, sub-block and the sub-block's local variable v in [-1/2, 1/2) at t_s."""
        s = t_s / self.delta
        i = math.floor(s)
        z = (s - i) * _SUB_BLOCKS
        b = min(int(z), _SUB_BLOCKS - 1)
        return i, b, z - b - 0.5

    def _local(self, i: int, b: int, key: tuple[Any, ...],
               value: Callable[[_Node], FloatArray]) -> FloatArray:
        """Coefficients of ``value`` re-expanded about the centre of sub-block ``b`` of interval
        ``i`` in its local variable, truncated where the rest is below ``_TRUNCATION``."""
        table = self._local_cache.get((i, b))
        if table is None:
            table = {}
            self._local_cache[(i, b)] = table
            if len(self._local_cache) > 2:
                del self._local_cache[next(iter(self._local_cache))]
        hit = table.get(key)
        if hit is None:
            c = self._coefficients(i, key, value)
            cn = self._coef[i].get(("cnorm", *key))
            if cn is None:
                cn = np.abs(c.reshape(c.shape[0], -1)).max(axis=1)
                self._coef[i][("cnorm", *key)] = cn
            tb = self._trans[b]
            # |d_r| <= sum_q |T_rq| |c_q|: the rows kept are those whose bounded tail
            # sum_{r' >= r} |d_r'| / 2^r' exceeds the truncation (|v| <= 1/2)
            tail = np.cumsum(((np.abs(tb) @ cn) * 0.5 ** self._q)[::-1])[::-1]
            big = np.flatnonzero(tail > _TRUNCATION * max(float(cn[0]), 1e-300))
            keep = int(big[-1]) + 1 if big.size else 1
            hit = np.ascontiguousarray(
                (tb[:keep] @ c.reshape(c.shape[0], -1)).reshape((keep, *c.shape[1:])))
            table[key] = hit
        return hit

    def _coefficients(self, i: int, key: tuple[Any, ...],
                      value: Callable[[_Node], FloatArray]) -> FloatArray:
        """Centred-monomial coefficients (k, ...) of ``value(node)`` on interval ``i``."""
        table = self._coef.get(i)
        if table is None:
            table = {}
            self._coef[i] = table
            self.stats["intervals"] += 1
            if len(self._coef) > 2:  # keep two intervals: this one and the latest other
                del self._coef[next(j for j in self._coef if j != i)]  # the oldest other
                keep = [j + int(o) for j in self._coef for o in (self.offsets[0], self.offsets[-1])]
                low, high = min(keep), max(keep)
                for j in [j for j in self._nodes if not low <= j <= high]:
                    del self._nodes[j]
        hit = table.get(key)
        if hit is None:
            vals = np.stack([value(self.node(i + int(o))) for o in self.offsets])
            hit = (self._vinv @ vals.reshape(self.k, -1)).reshape(vals.shape)
            table[key] = hit
        return hit

    def _window_local(self, i: int, b: int, w_ticks: int) -> FloatArray:
        """Local coefficients of the transposed period map ``[F, G(w)]^T`` on sub-block ``b``
        of interval ``i``, shape (K, (n + m) n): ``[1, v, v^2, ...] @`` this is the map at the
        local variable v, rows of ``F^T`` then of ``G^T`` (for row-vector products)."""
        table = self._local_cache.get((i, b))
        hit = None if table is None else table.get(("FT", w_ticks))
        if hit is None:
            d = self._local(i, b, ("F", w_ticks), lambda nd: self._window(nd, w_ticks))
            hit = np.ascontiguousarray(np.transpose(d, (0, 2, 1)).reshape(d.shape[0], -1))
            self._local_cache[(i, b)][("FT", w_ticks)] = hit
        return hit

    def _period_map(self, t0_ticks: int, w_ticks: int) -> FloatArray:
        """``[F, G(w)]^T`` ((n + m), n) of the period ``[t0, t0 + w)`` at its midpoint.

        Periods of at least ``_CHUNK_MIN_TICKS`` take their map from a *chunk*: the maps of the
        periods of the same phase (``t0 mod w``) in a block of ``_CHUNK_PERIODS`` whose midpoint
        lies in the sub-block, computed by one matrix product when the run enters it (a chunk
        always holds the same periods, wherever a run starts or continues, so its values do not
        depend on that).
        Shorter windows (the observer's samples) are evaluated one by one."""
        n, m = self.n, self.m
        tick = self.clock.tick_s
        if w_ticks < _CHUNK_MIN_TICKS:
            i, b, vv = self._locate_local((t0_ticks + 0.5 * w_ticks) * tick)
            d = self._window_local(i, b, w_ticks)
            return (_powers(vv, d.shape[0]) @ d).reshape(n + m, n)
        ch = self._chunk
        if (ch is not None and ch[0] == w_ticks and ch[1] <= t0_ticks < ch[2]
                and (t0_ticks - ch[1]) % w_ticks == 0):
            return ch[3][(t0_ticks - ch[1]) // w_ticks]
        i, b, _ = self._locate_local((t0_ticks + 0.5 * w_ticks) * tick)
        # the chunk: periods j (t0 = phase + j w) of block j // _CHUNK_PERIODS whose midpoint
        # is in this sub-block (the same float test as _locate_local): canonical, whatever the
        # period the run enters it at
        phase, j = t0_ticks % w_ticks, t0_ticks // w_ticks
        j_lo = (j // _CHUNK_PERIODS) * _CHUNK_PERIODS
        cand = phase + w_ticks * np.arange(j_lo, j_lo + _CHUNK_PERIODS, dtype=np.int64)
        s_ = (cand + 0.5 * w_ticks) * tick / self.delta
        ii = np.floor(s_)
        z = (s_ - ii) * _SUB_BLOCKS
        bb = np.minimum(z.astype(np.int64), _SUB_BLOCKS - 1)
        idx = np.flatnonzero((ii == i) & (bb == b))
        first, t = int(cand[idx[0]]), int(cand[idx[-1]]) + w_ticks
        vs = z[idx] - bb[idx] - 0.5
        d = self._window_local(i, b, w_ticks)
        P = vs[:, None] ** self._q[: d.shape[0]]
        mats = (P @ d).reshape(idx.size, n + m, n)
        self._chunk = (w_ticks, first, t, mats)
        self.stats["chunks"] += 1
        return mats[(t0_ticks - first) // w_ticks]

    # ------------------------------------------------------------------ public evaluation
    def _output_local(self, name: str, t_s: float) -> FloatArray:
        """The output ``name`` at ``t_s`` (the sum over the local coefficients, as
        ``np.tensordot(powers, d, axes=1)``: the same ``dot`` of the same reshaped operands),
        the last few kept (the loop asks for several outputs at the same instant)."""
        key = (name, t_s)
        hit = self._out_memo.get(key)
        if hit is not None:
            return hit
        i, b, vv = self._locate_local(float(t_s))
        if self.vplant.outputs is None or name not in self.node(i).outputs:
            raise ParameterError("output", name, "is not an output of this plant")
        d = self._local(i, b, ("out", name), lambda nd: nd.outputs[name])
        k = d.shape[0]
        pk = self._pow_memo
        if pk is None or pk[0] != vv or pk[1].shape[1] < k:
            pk = (vv, _powers(vv, max(k, self.k)).reshape(1, -1))
            self._pow_memo = pk
        out = np.dot(pk[1][:, :k], d.reshape(k, -1)).reshape(d.shape[1:])
        if len(self._out_memo) >= 8:
            self._out_memo.clear()
        self._out_memo[key] = out
        return out

    def track(self, name: str, times_s: Any) -> OutputTrack:
        """The output ``name`` at a fixed increasing sequence of times (a loop's cycle
        instants), evaluated a chunk of times at a time (:class:`OutputTrack`)."""
        return OutputTrack(self, name, times_s)

    def output(self, name: str, t_s: float) -> FloatArray:
        """The plant output matrix ``name`` (see ``VaryingLinearPlant.outputs``) at ``t_s``."""
        return self._output_local(name, t_s).copy()

    def apply_output(self, name: str, x: FloatArray, t_s: float) -> FloatArray:
        """``x @ output(name, t_s)`` for a batch ``x`` (N, r) and an output of shape (r, c):
        one row-wise product with the stacked coefficients (each row as alone)."""
        mat = self._output_local(name, t_s)
        if mat.ndim != 2 or x.ndim != 2 or x.shape[1] != mat.shape[0]:
            raise ParameterError("output", name, f"must be a matrix with {x.shape[-1]} rows "
                                 "to multiply the rows of x")
        return matmul_rows(x, mat)

    def matrices_at(self, t_s: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Interpolated ``A, B, dA/dt, dB/dt`` at ``t_s`` (from the nodes)."""
        i, pw = self._locate(float(t_s))
        out = []
        for name in ("A", "B", "A_dot", "B_dot"):
            c = self._coefficients(i, (name,), _attribute(name))
            out.append(np.asarray(np.tensordot(pw, c, axes=1)))
        return out[0], out[1], out[2], out[3]

    def transition(self, t0_ticks: int, w_ticks: int) -> tuple[FloatArray, FloatArray]:
        """The interpolated period maps ``(F (n, n), G(w) (n, m))`` of a period starting at
        ``t0_ticks`` of ``w_ticks`` (``x(w) = F x + G(w) u0`` for a constant input)."""
        t_m = (t0_ticks + 0.5 * w_ticks) * self.clock.tick_s
        i, pw = self._locate(t_m)
        c = self._coefficients(i, ("F", w_ticks), lambda nd: self._window(nd, w_ticks))
        full = np.tensordot(pw, c, axes=1)
        return np.asarray(full[:, :self.n]), np.asarray(full[:, self.n:])

    def interpolation_error_estimate(self, t_s: float, w_ticks: int, samples: int = 17) -> float:
        """Estimated max-abs interpolation error of the period map ``[F, G(w)]`` on the interval
        of ``t_s``: the largest difference between the degree-``k-1`` interpolant used and the
        degree-``k`` one through one more node, over ``samples`` points of the interval (the
        standard next-term estimate of polynomial interpolation)."""
        i, _ = self._locate(float(t_s))
        k = self.k
        offs = np.arange(k + 1) - (k // 2 - 1)
        vals = np.stack([self._window(self.node(i + int(o)), w_ticks) for o in offs])
        worst = 0.0
        for s in np.linspace(0.0, 1.0, samples):
            lo = _lagrange(offs[:k].astype(float), s)
            hi = _lagrange(offs.astype(float), s)
            diff = np.tensordot(hi, vals, axes=1) - np.tensordot(lo, vals[:k], axes=1)
            worst = max(worst, float(np.abs(diff).max()))
        return worst

    def second_order_term(self, t_s: float, length_s: float, points: int = 12,
                          offset_s: float | None = None) -> FloatArray:
        """The leading terms left out for a piece of ``length_s`` [s] centred at the node
        nearest ``t_s`` (top rows (n, n + m) of the augmented map): the second-order Dyson term
        and the curvature of the variation in the first-order one, both of second order in the
        drive rate::

            D2 = int_0^L int_0^s1 e^{A~ (L - s1)} dA(s1) e^{A~ (s1 - s2)} dA(s2) e^{A~ s2} ds2 ds1
               + int_0^L e^{A~ (L - s)} (s - L/2)^2 / 2 Y e^{A~ s} ds

        with ``dA(s) = (s - L/2) X``, ``X = dA~/dt``, ``Y = d^2A~/dt^2`` (central differences of
        the plant's matrices), by Gauss-Legendre quadrature (``points`` x ``points``). It is the
        error estimate of a period (``docs/simulation.md``). ``offset_s``: the piece's start
        minus the expansion time (default ``-L/2``, a centred piece; ``T/2 - L`` for the input
        held from ``T - L`` to the end of a period ``T``), so that ``s - L/2`` above reads
        ``s + offset``."""
        j = round(float(t_s) / self.delta)
        nd = self.node(j)
        Aa = _augmented(nd.A, nd.B)
        Xa = _augmented(nd.A_dot, nd.B_dot)
        d = self.vplant.step_s * 10.0
        Ap, Bp = self._matrices(nd.t_s + d)
        Am, Bm = self._matrices(nd.t_s - d)
        Ya = _augmented((Ap - 2 * nd.A + Am) / d ** 2, (Bp - 2 * nd.B + Bm) / d ** 2)
        L = float(length_s)
        c0 = -0.5 * L if offset_s is None else float(offset_s)
        x, w = np.polynomial.legendre.leggauss(points)
        s1 = 0.5 * L * (x + 1.0)
        w1 = 0.5 * L * w
        out = np.zeros_like(Aa)
        for a, wa in zip(s1, w1, strict=True):
            ea = sla.expm(Aa * a)
            out += wa * (sla.expm(Aa * (L - a)) @ ((0.5 * (a + c0) ** 2) * Ya) @ ea)
            left = sla.expm(Aa * (L - a)) @ ((a + c0) * Xa)
            s2 = 0.5 * a * (x + 1.0)
            w2 = 0.5 * a * w
            inner = np.zeros_like(Aa)
            for b, wb in zip(s2, w2, strict=True):
                inner += wb * (sla.expm(Aa * (a - b)) @ ((b + c0) * Xa) @ sla.expm(Aa * b))
            out += wa * (left @ inner)
        return np.asarray(out[: self.n])

    def local_error_bound(self, t_s: float, length_s: float, samples: int = 33) -> float:
        """:func:`dyson_local_bound` for a piece of ``length_s`` [s] near ``t_s`` (2-norm of the
        augmented state): ``kappa`` from ``|e^{A~ t}|`` sampled on ``[0, length]`` plus its
        Lipschitz margin, ``dA/dt`` and ``d^2A/dt^2`` from the nodes around ``t_s`` (the second
        and third differences, widened by 10 %), the central-difference error from the third
        difference. Uses ``2 * length_s`` (pieces that end at the period end)."""
        j = round(float(t_s) / self.delta)
        nodes = [self.node(j + o) for o in (-2, -1, 0, 1, 2)]
        aug = [_augmented(nd.A, nd.B) for nd in nodes]
        d = self.delta
        c = nodes[2]
        Aa = aug[2]
        Xa = _augmented(c.A_dot, c.B_dot)
        second = max(float(np.linalg.norm((aug[o + 1] - 2 * aug[o] + aug[o - 1]) / d ** 2, 2))
                     for o in (1, 2, 3))
        third = float(np.linalg.norm((aug[4] - 2 * aug[3] + 2 * aug[1] - aug[0])
                                     / (2 * d ** 3), 2))
        L = 2.0 * float(length_s)
        ts = np.linspace(0.0, L, samples)
        norms = [float(np.linalg.norm(sla.expm(Aa * t), 2)) for t in ts]
        kappa = max(norms) * (1.0 + float(np.linalg.norm(Aa, 2)) * L / (2 * (samples - 1)))
        a_norm = 1.1 * float(np.linalg.norm(Xa, 2))
        deriv_err = self.vplant.step_s ** 2 / 6.0 * 1.1 * third
        return dyson_local_bound(kappa, a_norm, 1.1 * second, L, deriv_err)

    # ------------------------------------------------------------------ propagation
    def _column(self, i: int, pw: FloatArray, length: float, col: int, w_ticks: int
                ) -> FloatArray:
        """``G(L)[:, col]`` at the cycle's interpolation point (L in ticks, maybe fractional)."""
        key = (length, col)
        hit = self._cycle_cols.get(key)
        if hit is not None:
            return hit
        g = self.grid_ticks
        kg = int(round(length / g))
        w_s = w_ticks * self.clock.tick_s
        if kg * g == length:
            tab = self._coef[i]
            comb = tab.get(("Gw", kg, col, w_ticks))
            if comb is None:
                c3 = self._grid_column_coefficients(i, kg, col, w_ticks)  # (k, 3, n)
                comb = np.ascontiguousarray(c3[:, 0] + c3[:, 2]
                                            + (0.5 * w_s - kg * self.h_s) * c3[:, 1])
                tab[("Gw", kg, col, w_ticks)] = comb
            hit = pw @ comb
        else:
            c3 = self._grid_column_coefficients(i, kg, col, w_ticks)
            hit = self._offgrid(pw, c3[:, 0], c3[:, 1], c3[:, 2], i, kg, length, col, w_s)
        self._cycle_cols[key] = hit
        return hit

    def _grid_column_coefficients(self, i: int, kg: int, col: int, w_ticks: int) -> FloatArray:
        """Interval coefficients (k, 3, n) of input column ``col`` of ``Gam``, ``J0``, ``J1``
        at grid length ``kg h`` (only this column: a pulse needs one)."""
        tab = self._coef[i]
        hit = tab.get(("Gcol", kg, col))
        if hit is None:
            top = max(kg, w_ticks // self.grid_ticks)
            grids = tab.get(("grids", top))
            if grids is None:  # the nodes' grid tables of this interval, once
                grids = [self._grid(self.node(i + int(o)), top) for o in self.offsets]
                tab[("grids", top)] = grids
            vals = np.stack([g[kg, col] for g in grids])  # (k, 3, n)
            hit = (self._vinv @ vals.reshape(self.k, -1)).reshape(vals.shape)
            tab[("Gcol", kg, col)] = hit
        return hit

    def _offgrid(self, pw: FloatArray, cG: FloatArray, c0: FloatArray, c1: FloatArray, i: int,
                 kg: int, length: float, col: int, w_s: float) -> FloatArray:
        # cG, c0, c1: (k, n) interval coefficients of column col at the grid length kg h
        """Taylor series in the offset ``r`` from the grid length ``L0 = kg h`` (the derivatives
        ``Gam' = A Gam + b``, ``J0' = g + A J0``, ``J1' = L g + A J1`` with ``g = A_dot Gam +
        b_dot``, differentiated repeatedly) at the interpolated matrices of the cycle."""
        self.stats["offgrid_columns"] += 1
        if self._cycle_mats is None:
            self._cycle_mats = self._mats_at(i, pw)
        A, B, Ad, Bd = self._cycle_mats
        tick = self.clock.tick_s
        L0 = kg * self.h_s
        r = length * tick - L0
        gam = pw @ cG
        j0 = pw @ c0
        j1 = pw @ c1
        # derivative sequences: Gam^(d), J0^(d), J1^(d); g^(d) = A_dot Gam^(d) (+ b_dot at d = 0)
        G_d, J0_d, J1_d = gam, j0, j1
        g_prev = np.zeros(self.n)
        g_d = Ad @ gam + Bd[:, col]
        sg, s0, s1 = gam.copy(), j0.copy(), j1.copy()
        fac = 1.0
        for d in range(40):
            if d == 0:
                G_n = A @ G_d + B[:, col]
            else:
                G_n = A @ G_d
            J0_n = g_d + A @ J0_d
            J1_n = L0 * g_d + d * g_prev + A @ J1_d
            fac *= r / (d + 1)
            tg, t0, t1 = fac * G_n, fac * J0_n, fac * J1_n
            sg += tg
            s0 += t0
            s1 += t1
            G_d, J0_d, J1_d = G_n, J0_n, J1_n
            g_prev, g_d = g_d, Ad @ G_n
            scale = float(np.abs(sg).max()) + float(np.abs(s1).max()) + 1e-300
            if float(np.abs(tg).max()) + float(np.abs(t1).max()) + float(
                    np.abs(t0).max()) * (abs(w_s) + abs(L0) + abs(r)) <= 1e-17 * scale:
                break
        return np.asarray(sg + s1 + (0.5 * w_s - (L0 + r)) * s0)

    def _mats_at(self, i: int, pw: FloatArray) -> tuple[FloatArray, ...]:
        out = []
        for name in ("A", "B", "A_dot", "B_dot"):
            c = self._coefficients(i, (name,), _attribute(name))
            out.append(np.asarray(np.tensordot(pw, c, axes=1)))
        return tuple(out)

    def _pulse_point(self, t0_ticks: int, w: int) -> tuple[int, FloatArray]:
        """The interval and powers of the period's midpoint for its pulse columns (a new
        cycle for :meth:`_column`'s cache; the interval's coefficient table made)."""
        self._cycle_cols = {}
        self._cycle_mats = None
        i, pw = self._locate((t0_ticks + 0.5 * w) * self.clock.tick_s)
        self._coefficients(i, ("F", w), lambda nd: self._window(nd, w))  # the interval's table
        return i, pw

    def propagate_pulses_one(self, x: FloatArray, t0_ticks: int, w_ticks: int,
                             pulses: list[tuple[float, int, float, float]]) -> FloatArray:
        """One run (``x`` (1, n)) over the period ``[t0, t0 + w)`` whose input is only the
        pulses ``(amp, col, start, stop)`` [ticks from the period start] (zero elsewhere):
        :meth:`propagate` of that profile, the same operations (a closed loop holding its pulses
        as floats calls this instead of building the profile)."""
        out = matmul_rows(x, self._period_map(t0_ticks, w_ticks)[: self.n])
        return self._add_pulses_one(out, t0_ticks, w_ticks, pulses)

    def _add_pulses_one(self, out: FloatArray, t0_ticks: int, w: int,
                        pulses: Any) -> FloatArray:
        """``out`` (1, n) plus the pulses ``(amp, col, start, stop)`` that act (non-zero width
        and amplitude), summed in their order (the one-run superposition of propagate). A
        pulse over the whole period takes its column from :meth:`_full_column` (a chunk of
        periods; the same values as :meth:`_column`'s)."""
        live = [(a, c, s, e) for a, c, s, e in pulses if e != s and a != 0.0]
        if not live:
            return out
        T = float(w)
        point = None
        acc = np.zeros(self.n)
        column = self._column
        for a, c, s, e in live:
            if e == T and s == 0.0:
                full = self._full_column(t0_ticks, w, c)
                if full is not None:
                    acc += a * full
                    continue
            if point is None:
                point = self._pulse_point(t0_ticks, w)
            i, pw = point
            if e == T:  # on to the end: G(0) is exactly 0, G(T - s) - 0 is G(T - s)
                acc += a * column(i, pw, T - s, c, w)
            else:
                acc += a * (column(i, pw, T - s, c, w) - column(i, pw, T - e, c, w))
        return out + acc

    def _full_column(self, t0_ticks: int, w: int, col: int) -> FloatArray | None:
        """``G(w)[:, col]`` of the period ``[t0, t0 + w)`` at its interpolation point (what
        :meth:`_column` gives for a pulse over the whole period), from a *chunk*: the periods
        of the same phase (``t0 mod w``) in the block of ``_CHUNK_PERIODS`` whose midpoints lie
        in the same interval, the powers of the local variable of each (as
        :meth:`_pulse_point`) times the interval's column coefficients, each row its own product
        (:func:`flexctl.sim.rowwise.matmul_rows`). None when ``w`` is not on the grid (the
        Taylor series of :meth:`_offgrid` then)."""
        kg = w // self.grid_ticks
        if kg * self.grid_ticks != w:
            return None
        p, phase = divmod(t0_ticks, w)
        key = self._full_key
        if key is None or key[0] != w or key[1] != phase or not key[2] <= p < key[3]:
            self._full_fill(p, phase, w)
            key = self._full_key
            assert key is not None
        cols = self._full_cols.get(col)
        if cols is None:
            i = key[4]
            self._coefficients(i, ("F", w), lambda nd: self._window(nd, w))  # (kept or made)
            comb = self._coef[i].get(("Gw", kg, col, w))
            if comb is None:  # as _column's on-grid case
                c3 = self._grid_column_coefficients(i, kg, col, w)
                comb = np.ascontiguousarray(c3[:, 0] + c3[:, 2]
                                            + (0.5 * (w * self.clock.tick_s)
                                               - kg * self.h_s) * c3[:, 1])
                self._coef[i][("Gw", kg, col, w)] = comb
            cols = matmul_rows(self._full_p, comb)
            self._full_cols[col] = cols
        return cols[p - key[2]]

    def _full_fill(self, p: int, phase: int, w: int) -> None:
        """The chunk of :meth:`_full_column` holding period ``p`` (of phase ``phase``)."""
        p_lo = (p // _CHUNK_PERIODS) * _CHUNK_PERIODS
        tick = self.clock.tick_s
        ip = math.floor((phase + p * w + 0.5 * w) * tick / self.delta)
        us: list[float] = []
        first = p
        for q in range(p_lo, p_lo + _CHUNK_PERIODS):  # _pulse_point's _locate, period by period
            sq = (phase + q * w + 0.5 * w) * tick / self.delta
            iq = math.floor(sq)
            if iq == ip:
                if not us:
                    first = q
                us.append(sq - iq - 0.5)
            elif us:  # the times increase: the interval's periods are contiguous
                break
        i = ip
        self._coefficients(i, ("F", w), lambda nd: self._window(nd, w))  # the interval's table
        q_pow = self._q
        self._full_p = np.array([u ** q_pow for u in us])
        self._full_key = (w, phase, first, first + len(us), i)
        self._full_cols = {}

    def propagate(self, x: FloatArray, profile: InputProfile, t0_ticks: int) -> FloatArray:
        """States at the end of ``profile`` (see the module docstring)."""
        w = int(profile.length)
        mt = self._period_map(t0_ticks, w)  # [F, G]^T: shared by every row
        n = self.n
        out = matmul_rows(x, mt[:n])
        u0 = profile.u0
        if np.count_nonzero(u0):  # (a zero row of u0 adds exact zeros: rows as alone)
            out = out + matmul_rows(u0, mt[n:])
        if profile.cols.shape[0] == 0:
            return out
        N = x.shape[0]
        T = float(w)
        if N == 1:  # the pulses on floats
            return self._add_pulses_one(out, t0_ticks, w, zip(
                profile.amp[0].tolist(), profile.cols.tolist(), profile.start[0].tolist(),
                profile.stop[0].tolist(), strict=True))
        cols, amp, start, stop = profile.cols, profile.amp, profile.start, profile.stop
        rows, ps = np.nonzero((stop != start) & (amp != 0.0))
        if not rows.size:
            return out
        i, pw = self._pulse_point(t0_ticks, w)
        acc2 = np.zeros_like(out)
        for r, p in zip(rows.tolist(), ps.tolist(), strict=True):
            c = int(cols[p])
            acc2[r] += amp[r, p] * (self._column(i, pw, T - float(start[r, p]), c, w)
                                    - self._column(i, pw, T - float(stop[r, p]), c, w))
        return out + acc2


class OutputTrack:
    """A plant output of a :class:`VaryingExactPropagator` at the times ``times_s[j]``.

    ``at(j)`` is bit-identical to ``prop.output(name, times_s[j])`` (the same local
    coefficients, the same powers of the local variable, each row its own ``gemv`` through
    :func:`flexctl.sim.rowwise.matmul_rows`), but the matrices are computed for a *chunk* of
    times at once: the times of the block of ``_CHUNK_PERIODS`` indices of ``j`` whose instants
    lie in the sub-block of ``times_s[j]``. A chunk depends only on ``j`` and the times, not on
    where a run starts or which rows it has. The matrices returned are read-only views.

    Parameters
    ----------
    prop : VaryingExactPropagator
    name : str
        An output of the plant (``VaryingLinearPlant.outputs``).
    times_s : array_like
        Strictly increasing times [s].
    """

    def __init__(self, prop: VaryingExactPropagator, name: str, times_s: Any) -> None:
        t = np.array(finite_array("times_s", times_s), dtype=float).reshape(-1)
        if t.size > 1 and not bool(np.all(np.diff(t) > 0.0)):
            raise ParameterError("times_s", "a sequence", "must be strictly increasing")
        if prop.vplant.outputs is None:
            raise ParameterError("output", name, "is not an output of this plant")
        self.prop, self.name, self.times = prop, name, t
        self.lo = self.hi = 0
        self.mats: FloatArray = np.zeros((0,))
        self.rows: list[FloatArray] = []  # the chunk's matrices, mats[r] for each r
        self.tlist: list[float] = []  # the chunk's times

    def at(self, j: int) -> FloatArray:
        """The output at ``times_s[j]``."""
        if not self.lo <= j < self.hi:
            self._fill(j)
        return self.mats[j - self.lo]

    def at_time(self, j: int, t_s: float) -> FloatArray | None:
        """The output at ``times_s[j]`` if that is ``t_s`` (else None: not an instant of the
        track, or ``j`` out of its range)."""
        if not self.lo <= j < self.hi:
            if not 0 <= j < self.times.size:
                return None
            self._fill(j)
        r = j - self.lo
        return self.rows[r] if self.tlist[r] == t_s else None

    def _fill(self, j: int) -> None:
        prop = self.prop
        j_lo = (j // _CHUNK_PERIODS) * _CHUNK_PERIODS
        t = self.times[j_lo: j_lo + _CHUNK_PERIODS]
        # _locate_local on every time (the same float operations)
        s_ = t / prop.delta
        ii = np.floor(s_)
        z = (s_ - ii) * _SUB_BLOCKS
        bb = np.minimum(z.astype(np.int64), _SUB_BLOCKS - 1)
        r = j - j_lo
        i, b = int(ii[r]), int(bb[r])
        idx = np.flatnonzero((ii == ii[r]) & (bb == b))  # contiguous: the times increase
        name = self.name
        if name not in prop.node(i).outputs:
            raise ParameterError("output", name, "is not an output of this plant")
        d = prop._local(i, b, ("out", name), lambda nd: nd.outputs[name])
        k = d.shape[0]
        vs = z[idx] - bb[idx] - 0.5
        P = np.empty((idx.size, k))
        P[:, 0] = 1.0
        for q in range(1, k):  # as _powers: v^q = v^(q-1) * v
            P[:, q] = P[:, q - 1] * vs
        mats = matmul_rows(P, d.reshape(k, -1)).reshape((idx.size, *d.shape[1:]))
        mats.setflags(write=False)
        self.lo, self.hi = j_lo + int(idx[0]), j_lo + int(idx[-1]) + 1
        self.mats = mats
        self.rows = list(mats)
        self.tlist = t[idx].tolist()


def _vandermonde_inverse(nodes: list[Fraction]) -> FloatArray:
    """Inverse of the Vandermonde matrix ``V[a, q] = nodes[a]^q``, computed exactly in rational
    arithmetic and rounded once (a floating-point inverse loses ~cond(V) eps: 1e-11 at 14
    half-integer nodes, which shows as a spurious slope of a constant plant)."""
    k = len(nodes)
    aug = [[x ** q for q in range(k)] + [Fraction(int(a == b)) for b in range(k)]
           for a, x in enumerate(nodes)]
    for col in range(k):
        piv = next(r for r in range(col, k) if aug[r][col] != 0)
        aug[col], aug[piv] = aug[piv], aug[col]
        pv = aug[col][col]
        aug[col] = [e / pv for e in aug[col]]
        for r in range(k):
            if r != col and aug[r][col] != 0:
                f = aug[r][col]
                aug[r] = [e - f * g for e, g in zip(aug[r], aug[col], strict=True)]
    return np.array([[float(e) for e in row[k:]] for row in aug])  # [q, a]: c = V^-1 f


def _powers(v: float, k: int) -> FloatArray:
    """``[1, v, v^2, ..., v^(k-1)]``."""
    out = [1.0]
    for _ in range(k - 1):
        out.append(out[-1] * v)
    return np.array(out)


def _attribute(name: str) -> Callable[[_Node], FloatArray]:
    """``node -> getattr(node, name)`` (a named matrix of the node)."""
    def get(nd: _Node) -> FloatArray:
        return np.asarray(getattr(nd, name))
    return get


def _lagrange(nodes: FloatArray, s: float) -> FloatArray:
    """Lagrange weights of ``nodes`` at ``s``."""
    w = np.ones(nodes.size)
    for a in range(nodes.size):
        for b in range(nodes.size):
            if a != b:
                w[a] *= (s - nodes[b]) / (nodes[a] - nodes[b])
    return w
