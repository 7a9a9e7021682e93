"""Adaptive continuation of the roots of a one-parameter family, with optimal branch matching.

This is the generic kernel shared by the gain locus (:mod:`flexctl.rlocus.engine`) and the
parameter locus (:mod:`flexctl.rlocus.parameter`). It works on a sorted grid of parameter values
and refines it until the continuity criterion holds:

* every sample's roots come from a *root provider* (eigenvalue seeds + Newton polish, or
  Newton from interpolated guesses with an eigenvalue fallback);
* consecutive samples are matched by an optimal assignment (``linear_sum_assignment``) between
  the predicted roots of sample k (first-order predictor when a derivative is available) and the
  roots of sample k + 1; when each predicted root's nearest neighbour is distinct, that choice is
  already the optimal assignment and the solver is skipped;
* the *local scale* of root ``r`` at a sample is its distance to the nearest other closed-loop
  root or feature point (open-loop pole or zero), ignoring points it coincides with
  (distance <= 1e-7 of the problem scale: a root sitting on its starting pole, or a double root at
  a breakaway point); the scale of a segment is the larger of its two endpoint scales (away from
  coincidences the two differ by a few per cent); it is floored at ``ACCURACY_FACTOR`` (100)
  times the root's attainable accuracy (its first-order forward-error bound ``eps * scale /
  |chi'(r)|``), because below that the motion between samples is rounding noise (near a multiple
  root, e.g. a repeated pole given as polynomial coefficients);
* a segment whose largest displacement exceeds ``max_rel_step`` times its local scale is split,
  with enough new points for the ratio to drop below 1 if the path were straight; this repeats
  until no segment violates the rule.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

__all__ = [
    "RootProvider",
    "ContinuationResult",
    "continue_roots",
    "local_scales",
    "match",
    "ACCURACY_FACTOR",
]

#: The local scale is never taken below this many times a root's attainable accuracy: below
#: that, the sample-to-sample motion is rounding noise, not the locus (multiple roots).
ACCURACY_FACTOR = 100.0

CArr = NDArray[np.complex128]
FArr = NDArray[np.float64]
_EPS = float(np.finfo(float).eps)


@dataclass
class RootProvider:
    """Callbacks the continuation needs.

    Attributes
    ----------
    seeds : callable (M,) -> ((M, n) roots, (M, n) velocities or None, (M, n) accuracy or None)
        Polished roots from scratch (eigenvalues + Newton), with ``dr/dp`` when available
        (None: zero-order predictor) and the attainable accuracy of each root (rad/s).
    refine : callable ((M, n) guesses, (M,) params) -> (roots, (M,) ok, velocities, accuracy)
        Polished roots from guesses; ``ok`` False where the caller must fall back to ``seeds``.
    residual : callable ((M, n), (M,)) -> (M, n)
        Relative residuals.
    features : ndarray of complex
        Fixed feature points for the local scale (open-loop poles and zeros).
    scale : float
        Problem scale for the coincidence tolerance (rad/s).
    """

    seeds: Callable[[FArr], tuple[CArr, CArr | None, FArr | None]]
    refine: Callable[[CArr, FArr], tuple[CArr, NDArray[np.bool_], CArr | None, FArr | None]]
    residual: Callable[[CArr, FArr], FArr]
    features: CArr
    scale: float


@dataclass
class ContinuationResult:
    """Ordered samples: ``params`` (N,), ``roots`` (N, n), ``residuals`` (N,), step ratio."""

    params: FArr
    roots: CArr
    residuals: FArr
    max_step_ratio: float
    converged: bool


def local_scales(r: CArr, features: CArr, scale: float) -> FArr:
    """Local scale of each root in each row of ``r`` (M, n): see the module docstring."""
    x, y = r.real, r.imag
    tol = 1e-7 * np.maximum(scale, np.abs(r))
    tol2 = np.where(tol > 0, tol * tol, 1e-300)[:, :, None]
    d2 = np.square(x[:, :, None] - x[:, None, :])
    d2 += np.square(y[:, :, None] - y[:, None, :])
    np.putmask(d2, d2 <= tol2, np.inf)
    best = d2.min(axis=2)
    if features.size:
        fx, fy = features.real, features.imag
        yq = y
        if _conjugate_symmetric(features):
            # |r - f| over a conjugate-symmetric set equals |r' - f| over its upper half,
            # r' = Re r + j |Im r|: half the work, same result
            keep = fy >= 0
            fx, fy = fx[keep], fy[keep]
            yq = np.abs(y)
        e2 = np.square(x[:, :, None] - fx)
        e2 += np.square(yq[:, :, None] - fy)
        np.putmask(e2, e2 <= tol2, np.inf)
        np.minimum(best, e2.min(axis=2), out=best)
    return np.asarray(np.sqrt(best))


def _conjugate_symmetric(f: CArr) -> bool:
    """True if the multiset ``f`` equals its conjugate exactly."""
    a = np.sort_complex(f)
    return bool(np.array_equal(a, np.sort_complex(np.conj(f))))


def _floor(sc: FArr, acc: FArr | None) -> FArr:
    """Local scale floored at ``ACCURACY_FACTOR`` times the root's attainable accuracy."""
    if acc is None:
        return sc
    return np.asarray(np.maximum(sc, ACCURACY_FACTOR * acc))


def match(pred: CArr, nxt: CArr) -> NDArray[np.intp]:
    """Optimal assignment per row: ``perm[s, i]`` = index in ``nxt[s]`` matched to ``pred[s, i]``.
    """
    cost = np.abs(pred[:, :, None] - nxt[:, None, :])
    am = np.argmin(cost, axis=2)
    n = pred.shape[1]
    good = np.all(np.sort(am, axis=1) == np.arange(n)[None, :], axis=1)
    for s in np.flatnonzero(~good):
        _, cols = linear_sum_assignment(cost[s])
        am[s] = cols
    return np.asarray(am)


def _predict(
    prov: RootProvider, r: CArr, p0: FArr, p1: FArr, vel: CArr | None, sc: FArr
) -> CArr:
    if vel is None:
        return r
    with np.errstate(invalid="ignore", over="ignore"):
        step = vel * (p1 - p0)[:, None]
        ok = np.isfinite(step) & (np.abs(step) <= 0.5 * sc)
    return np.where(ok, r + np.where(ok, step, 0), r)


def _segment_data(
    prov: RootProvider, g: FArr, r: CArr, sc: FArr, vel: CArr | None, idx: NDArray[np.intp],
) -> tuple[NDArray[np.intp], FArr]:
    """Matching and step ratio of segments ``idx`` (segment k joins samples k and k+1)."""
    v = None if vel is None else vel[idx]
    pred = _predict(prov, r[idx], g[idx], g[idx + 1], v, sc[idx])
    perm = match(pred, r[idx + 1])
    nxt = np.take_along_axis(r[idx + 1], perm, axis=1)
    disp = np.abs(nxt - r[idx])
    sc_next = np.take_along_axis(sc[idx + 1], perm, axis=1)
    seg_scale = np.maximum(sc[idx], sc_next)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(np.isfinite(seg_scale), disp / seg_scale, 0.0)
        ratio = np.where(disp == 0, 0.0, ratio)
    return perm, np.max(ratio, axis=1)


def _collisions(
    g: FArr, r: CArr, perm: NDArray[np.intp], narrow: NDArray[np.intp]
) -> tuple[list[int], list[float]]:
    """Collision points inside narrow violating segments: (segment index, fraction t)."""
    segs: list[int] = []
    ts: list[float] = []
    n = r.shape[1]
    if n < 2:
        return segs, ts
    for k in narrow.tolist():
        a = r[k]
        b = r[k + 1][perm[k]]
        i = int(np.argmax(np.abs(b - a)))
        d = np.abs(a - a[i])
        d[i] = np.inf
        j = int(np.argmin(d))
        qa = (a[i] - a[j]) ** 2
        qb = (b[i] - b[j]) ** 2
        if qa == qb:
            continue
        t = float((qa / (qa - qb)).real)
        p = g[k] + t * (g[k + 1] - g[k])
        if 0.0 < t < 1.0 and g[k] < p < g[k + 1]:
            segs.append(k)
            ts.append(t)
    return segs, ts


def _insert(
    prov: RootProvider,
    st: _State,
    seg: NDArray[np.intp],
    ng: FArr,
    max_rel_step: float,
) -> None:
    """Insert samples at parameters ``ng`` (sorted, unique), ``ng[i]`` inside segment ``seg[i]``.

    Guesses: cubic Hermite from both ends' velocities (linear where they are not trustworthy)
    along the current matching; Newton on the characteristic equation via ``prov.refine``, with
    the eigenvalue seeds as fallback where it fails. The segment data of the new segments are
    recomputed, the others carried over.
    """
    g, r, sc, vel, perm, ratio = st.g, st.r, st.sc, st.vel, st.perm, st.ratio
    ga, gb = g[seg], g[seg + 1]
    tt = ((ng - ga) / (gb - ga))[:, None]
    pm = perm[seg]
    a = r[seg]
    b = np.take_along_axis(r[seg + 1], pm, axis=1)
    guess = a + tt * (b - a)
    if vel is not None:
        # cubic Hermite predictor from the end velocities, where they are trustworthy
        h = (gb - ga)[:, None]
        lim = 3.0 * np.abs(b - a) + 1e-12 * prov.scale
        with np.errstate(invalid="ignore", over="ignore"):
            va = vel[seg] * h
            vb = np.take_along_axis(vel[seg + 1], pm, axis=1) * h
            good = (np.isfinite(va) & np.isfinite(vb) & (np.abs(va) <= lim)
                    & (np.abs(vb) <= lim))
        va = np.where(good, va, 0)
        vb = np.where(good, vb, 0)
        t2 = tt * tt
        t3 = t2 * tt
        herm = ((2 * t3 - 3 * t2 + 1) * a + (t3 - 2 * t2 + tt) * va
                + (-2 * t3 + 3 * t2) * b + (t3 - t2) * vb)
        guess = np.where(good, herm, guess)
    nr, ok, nvel, nacc = prov.refine(guess, ng)
    if not np.all(ok):
        fb = np.flatnonzero(~ok)
        seeded, svel, sacc = prov.seeds(ng[fb])
        pm = match(guess[fb], seeded)
        nr[fb] = np.take_along_axis(seeded, pm, axis=1)
        if nvel is not None and svel is not None:
            nvel[fb] = np.take_along_axis(svel, pm, axis=1)
        if nacc is not None and sacc is not None:
            nacc[fb] = np.take_along_axis(sacc, pm, axis=1)
    nsc = _floor(local_scales(nr, prov.features, prov.scale), nacc)
    # merge
    allg = np.concatenate([g, ng])
    order = np.argsort(allg, kind="stable")
    g = allg[order]
    r = np.concatenate([r, nr])[order]
    sc = np.concatenate([sc, nsc])[order]
    if vel is not None and nvel is not None:
        vel = np.concatenate([vel, nvel])[order]
    is_new = np.concatenate([np.zeros(order.size - ng.size, bool), np.ones(ng.size, bool)])
    is_new = is_new[order]
    # old segment data carried over where both ends are old and adjacent in the new grid
    new_perm = np.empty((g.size - 1, r.shape[1]), dtype=np.intp)
    new_ratio = np.zeros(g.size - 1)
    seg_new = is_new[:-1] | is_new[1:]
    keep = np.flatnonzero(~seg_new)
    # segment index in the old grid for a kept segment starting at new position i
    old_index = np.cumsum(~is_new) - 1
    new_perm[keep] = perm[old_index[keep]]
    new_ratio[keep] = ratio[old_index[keep]]
    recompute = np.flatnonzero(seg_new)
    if recompute.size:
        pm, rt = _segment_data(prov, g, r, sc, vel, recompute)
        new_perm[recompute] = pm
        new_ratio[recompute] = rt / max_rel_step
    st.g, st.r, st.sc, st.vel, st.perm, st.ratio = g, r, sc, vel, new_perm, new_ratio


@dataclass
class _State:
    """Samples of the continuation and the data of their segments (mutated by ``_insert``)."""

    g: FArr
    r: CArr
    sc: FArr
    vel: CArr | None
    perm: NDArray[np.intp]
    ratio: FArr


#: Initial grids larger than this are seeded by eigenvalues at every ``_SEED_STRIDE``-th point
#: only; the other points are inserted by continuation (Newton from Hermite guesses, with the
#: eigenvalue fallback), which is several times cheaper per sample than an eigenvalue solve.
_SEED_MIN = 24
_SEED_STRIDE = 4


def continue_roots(
    prov: RootProvider,
    grid: FArr,
    *,
    max_rel_step: float = 0.02,
    max_points: int = 40000,
    max_passes: int = 60,
    geometric: bool = True,
) -> ContinuationResult:
    """Run the adaptive continuation on the sorted parameter ``grid``; see the module docstring."""
    g_all = np.asarray(grid, float)
    if g_all.size > _SEED_MIN:
        anchor = np.zeros(g_all.size, bool)
        anchor[::_SEED_STRIDE] = True
        anchor[-1] = True
    else:
        anchor = np.ones(g_all.size, bool)
    g = g_all[anchor]
    r, vel, acc = prov.seeds(g)
    converged = False
    sc = _floor(local_scales(r, prov.features, prov.scale), acc)
    perm, ratio = _segment_data(prov, g, r, sc, vel, np.arange(g.size - 1))
    st = _State(g, r, sc, vel, perm, ratio / max_rel_step)
    if not np.all(anchor):
        rest = g_all[~anchor]
        seg = np.searchsorted(g, rest) - 1
        _insert(prov, st, seg, rest, max_rel_step)
    collision_passes = 0
    for _ in range(max_passes):
        g, r, perm, ratio = st.g, st.r, st.perm, st.ratio
        # Segments narrower than 8 ulps of their parameter values are not split further; a jump
        # left there is two roots passing through a double root between the samples: insert the
        # collision point instead (where (r_i - r_j)^2, analytic and ~linear in p, vanishes).
        width_ok = np.abs(np.diff(g)) > 8 * _EPS * np.maximum(np.abs(g[:-1]), np.abs(g[1:]))
        bad = np.flatnonzero((ratio > 1.0) & width_ok)
        narrow = np.flatnonzero((ratio > 1.0) & ~width_ok)
        cseg, ct = _collisions(g, r, perm, narrow) if collision_passes < 8 else ([], [])
        if cseg:
            collision_passes += 1
        if bad.size == 0 and not cseg:
            converged = not np.any(ratio > 1.0)
            break
        if g.size >= max_points:
            break
        counts = np.clip(np.ceil(ratio[bad] * 1.05).astype(int) - 1, 1, 200)
        seg = np.repeat(bad, counts)
        offs = np.repeat(np.cumsum(counts) - counts, counts)
        j = np.arange(seg.size) - offs + 1
        t = j / np.repeat(counts + 1, counts)
        lin = np.zeros(seg.size, bool)
        if cseg:
            seg = np.concatenate([seg, np.asarray(cseg, dtype=np.intp)])
            t = np.concatenate([t, np.asarray(ct)])
            lin = np.concatenate([lin, np.ones(len(cseg), bool)])
        ga, gb = g[seg], g[seg + 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            quo = gb / ga
            geo = geometric & (ga * gb > 0) & (np.abs(quo) > 1.2) & ~lin
            ng = np.where(geo, ga * np.abs(quo) ** t, ga + (gb - ga) * t)
        keep = (ng > np.minimum(ga, gb)) & (ng < np.maximum(ga, gb))
        if not np.any(keep):
            break
        seg, ng = seg[keep], ng[keep]
        ng, first = np.unique(ng, return_index=True)
        _insert(prov, st, seg[first], ng, max_rel_step)
    g, r, perm, ratio = st.g, st.r, st.perm, st.ratio
    # compose the matchings into continuous branches
    n = r.shape[1]
    ordered = np.empty_like(r)
    cur = np.arange(n)
    ordered[0] = r[0]
    for k in range(g.size - 1):
        cur = perm[k][cur]
        ordered[k + 1] = r[k + 1][cur]
    res = np.max(prov.residual(ordered, g), axis=1) if n else np.zeros(g.size)
    return ContinuationResult(
        params=g,
        roots=ordered,
        residuals=res,
        max_step_ratio=float(np.max(ratio, initial=0.0) * max_rel_step),
        converged=converged,
    )
