"""Parameter root locus: roots as a function of any scalar model parameter.

``char_fn(p)`` returns either the characteristic polynomial's real coefficients (highest power
first, ``form="polynomial"``) or a closed-loop system matrix (``form="matrix"``) at parameter
value ``p``. The same adaptive continuation as the gain locus runs over ``[p_min, p_max]``
(:mod:`flexctl.rlocus.continuation`): optimal assignment matching between samples, and splitting
of every interval in which a root moves more than ``max_rel_step`` of its local scale (distance to
the nearest other root, or to one of the optional fixed ``features``).

Roots: polynomial form -- eigenvalues of the companion matrix, Newton-polished on the
coefficients (residual = componentwise backward error
``|c(r)| / sum |c_i| |r|^i``); matrix form -- eigenvalues of the matrix (residual =
``||A v - r v|| / (||A||_2 ||v||)`` with the eigenvector ``v``, the normwise backward error of
the eigenpair, an upper bound of ``sigma_min(A - r I) / ||A||_2``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from flexctl._validate import finite, one_of, positive
from flexctl.errors import ParameterError
from flexctl.rlocus.chareq import _taylor
from flexctl.rlocus.continuation import RootProvider, Solved, collapsed, continue_roots, match
from flexctl.rlocus.data import ParameterLocusData

__all__ = ["parameter_locus"]

CArr = NDArray[np.complex128]
FArr = NDArray[np.float64]


def _poly_eval(c: FArr, r: CArr) -> tuple[CArr, CArr]:
    p = np.zeros_like(r)
    dp = np.zeros_like(r)
    for i in range(c.shape[1]):
        dp = dp * r + p
        p = p * r + c[:, i : i + 1]
    return p, dp


def _poly_residual(c: FArr, r: CArr) -> FArr:
    p, _ = _poly_eval(c, r)
    ar = np.abs(r)
    s = np.zeros_like(ar)
    for i in range(c.shape[1]):
        s = s * ar + np.abs(c[:, i : i + 1])
    return np.asarray(np.abs(p) / np.where(s > 0, s, 1.0))


def _poly_accuracy(c: FArr, r: CArr) -> FArr:
    """Forward-error bound of each root implied by its backward error (see ``chareq``).

    ``min_j (beta S / |c^(j)(r) / j!|)^(1/j)``, ``j = 1..3``, ``beta = max(residual, eps)``.
    """
    eps = float(np.finfo(float).eps)
    _, dp = _poly_eval(c, r)
    ar = np.abs(r)
    s = np.zeros_like(ar)
    for i in range(c.shape[1]):
        s = s * ar + np.abs(c[:, i : i + 1])
    beta = np.maximum(_poly_residual(c, r), eps)
    with np.errstate(divide="ignore", invalid="ignore"):
        acc = np.where(s > 0, beta * s / np.abs(dp), 0.0)
    sus = acc > 1e-9 * np.maximum(ar, 1.0)
    if np.any(sus):
        ii, jj = np.nonzero(sus)
        t = _taylor(c[ii], r[ii, jj], 3)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            for order in (2, 3):
                acc[ii, jj] = np.minimum(
                    acc[ii, jj], (beta[ii, jj] * s[ii, jj] / np.abs(t[order])) ** (1.0 / order)
                )
    return np.asarray(acc)


def _poly_polish(c: FArr, r: CArr, iters: int = 6) -> tuple[CArr, FArr]:
    r = r.copy()
    res = _poly_residual(c, r)
    n = r.shape[1]
    if n > 1:
        d = np.abs(r[:, :, None] - r[:, None, :])
        d[:, np.arange(n), np.arange(n)] = np.inf
        lim = 0.25 * np.min(d, axis=2)
    else:
        lim = np.full(r.shape, np.inf)
    for _ in range(iters):
        p, dp = _poly_eval(c, r)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = p / dp
        step = np.where(np.isfinite(step), step, 0.0)
        big = np.abs(step) > lim
        with np.errstate(divide="ignore", invalid="ignore"):
            fac = np.where(big, lim / np.where(big, np.abs(step), 1.0), 1.0)
        step = step * fac
        cand = r - step
        rc = _poly_residual(c, cand)
        better = rc < res
        if not np.any(better):
            break
        r = np.where(better, cand, r)
        res = np.where(better, rc, res)
    return r, res


def parameter_locus(
    char_fn: Callable[[float], Any],
    p_min: float,
    p_max: float,
    *,
    form: Literal["polynomial", "matrix"] = "polynomial",
    n_initial: int = 33,
    max_rel_step: float = 0.02,
    features: Any = (),
) -> ParameterLocusData:
    """Roots of ``char_fn(p)`` for ``p`` in ``[p_min, p_max]``, continuous in ``p``.

    Parameters
    ----------
    char_fn : callable float -> array
        Characteristic polynomial coefficients (highest power first, constant degree) or a square
        closed-loop system matrix, depending on ``form``.
    p_min, p_max : float
        Parameter range (the parameter's own units), ``p_min < p_max``.
    form : {"polynomial", "matrix"}
    n_initial : int
        Number of equally spaced initial samples (>= 2).
    max_rel_step : float
        Largest root displacement between neighbouring samples relative to the local scale.
    features : array of complex, optional
        Fixed points (rad/s) that also set the local scale (e.g. open-loop zeros).

    Returns
    -------
    ParameterLocusData
    """
    if not callable(char_fn):
        raise ParameterError("char_fn", type(char_fn).__name__, "must be callable")
    lo = finite("p_min", p_min)
    hi = finite("p_max", p_max)
    if not lo < hi:
        raise ParameterError("p_max", p_max, f"must be > p_min = {lo:g}")
    one_of("form", form, ("polynomial", "matrix"))
    if isinstance(n_initial, bool) or not isinstance(n_initial, int) or n_initial < 2:
        raise ParameterError("n_initial", n_initial, "must be an integer >= 2")
    rel = positive("max_rel_step", max_rel_step)
    feats = np.asarray(features, dtype=complex).ravel()
    if not np.all(np.isfinite(feats)):
        raise ParameterError("features", features, "must be finite")

    shape: list[tuple[int, ...]] = []

    def evaluate(ps: FArr) -> FArr:
        rows = []
        for p in ps:
            val = np.asarray(char_fn(float(p)))
            if np.iscomplexobj(val):
                if np.any(val.imag != 0):
                    raise ParameterError(f"char_fn({p:g})", "complex", "must return real numbers")
                val = val.real
            val = val.astype(float)
            if not np.all(np.isfinite(val)):
                raise ParameterError(f"char_fn({p:g})", val.tolist(), "must be finite")
            if form == "polynomial":
                if val.ndim != 1 or val.size < 2:
                    raise ParameterError(f"char_fn({p:g})", val.tolist(),
                                         "must return >= 2 polynomial coefficients")
                if val[0] == 0:
                    raise ParameterError(f"char_fn({p:g})", val.tolist(),
                                         "leading coefficient must be nonzero (constant degree)")
            elif val.ndim != 2 or val.shape[0] != val.shape[1] or val.shape[0] == 0:
                raise ParameterError(f"char_fn({p:g})", val.shape, "must return a square matrix")
            if not shape:
                shape.append(val.shape)
            elif val.shape != shape[0]:
                raise ParameterError(f"char_fn({p:g})", val.shape,
                                     f"must keep the shape {shape[0]} over the range")
            rows.append(val)
        return np.asarray(rows)

    cache: dict[float, FArr] = {}

    def values(ps: FArr) -> FArr:
        miss = [p for p in ps if float(p) not in cache]
        if miss:
            for p, v in zip(miss, evaluate(np.asarray(miss)), strict=True):
                cache[float(p)] = v
        return np.asarray([cache[float(p)] for p in ps])

    if form == "polynomial":

        def seeds(ps: FArr) -> Solved:
            c = values(ps)
            c = c / c[:, :1]
            n = c.shape[1] - 1
            comp = np.zeros((ps.size, n, n))
            comp[:, 0, :] = -c[:, 1:]
            if n > 1:
                i = np.arange(n - 1)
                comp[:, i + 1, i] = 1.0
            r = np.asarray(np.linalg.eigvals(comp), complex)
            r = _poly_polish(c, r)[0]
            return Solved(r, None, _poly_accuracy(c, r))

        def refine(guess: CArr, ps: FArr, spacing: FArr) -> Solved:
            c = values(ps)
            c = c / c[:, :1]
            r, res = _poly_polish(c, guess)
            ok = np.all(res <= 1e-11, axis=1) & ~collapsed(r, guess)
            return Solved(r, None, _poly_accuracy(c, r), ok=ok)

        def residual(r: CArr, ps: FArr) -> FArr:
            c = values(ps)
            return _poly_residual(c / c[:, :1], r)

    else:

        def seeds(ps: FArr) -> Solved:
            return Solved(np.asarray(np.linalg.eigvals(values(ps)), complex))

        def refine(guess: CArr, ps: FArr, spacing: FArr) -> Solved:
            r = seeds(ps).roots
            perm = match(guess, r)
            return Solved(np.take_along_axis(r, perm, axis=1), ok=np.ones(ps.size, bool))

        def residual(r: CArr, ps: FArr) -> FArr:
            # normwise backward error of the eigenpairs: ||A v - r v|| / (||A||_2 ||v||)
            a = values(ps)
            w, v = np.linalg.eig(a)
            perm = match(r, np.asarray(w, complex))
            w = np.take_along_axis(w, perm, axis=1)
            v = np.take_along_axis(v, perm[:, None, :], axis=2)
            av = a.astype(complex) @ v
            res = np.linalg.norm(av - v * w[:, None, :], axis=1)
            vn = np.linalg.norm(v, axis=1)
            nrm = np.linalg.norm(a, ord=2, axis=(1, 2))[:, None]
            out = res / np.where(nrm * vn > 0, nrm * vn, 1.0)
            # the eigenvalues r were matched to w (the same computation): account for any gap
            gap = np.abs(r - w) / np.where(nrm > 0, nrm, 1.0)
            return np.asarray(out + gap)

    grid = np.linspace(lo, hi, n_initial)
    first = seeds(grid[:1])[0]
    scale = max(float(np.max(np.abs(first))), float(np.max(np.abs(feats), initial=0.0)), 1e-300)
    prov = RootProvider(
        seeds=seeds, refine=refine, residual=residual, features=feats, scale=scale
    )
    res = continue_roots(prov, grid, max_rel_step=rel, geometric=False)
    return ParameterLocusData(params=res.params, roots=res.roots, residuals=res.residuals)
