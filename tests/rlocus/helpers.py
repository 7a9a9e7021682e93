"""Independent checks shared by the root-locus tests (written from the documented definitions)."""

from __future__ import annotations

import math

import numpy as np

EPS = float(np.finfo(float).eps)


def _padded(num, den):
    num = np.asarray(num, float)
    den = np.asarray(den, float)
    return np.concatenate([np.zeros(den.size - num.size), num]), den


def coeff_residual(num, den, roots, gains):
    """Componentwise backward error |D + K N| / (sum |d_i r^i| + |K| sum |n_i r^i|)."""
    num, den = _padded(num, den)
    r = np.asarray(roots)
    k = np.asarray(gains)[:, None]
    val = np.polyval(den, r) + k * np.polyval(num, r)
    ar = np.abs(r)
    scale = np.polyval(np.abs(den), ar) + np.abs(k) * np.polyval(np.abs(num), ar)
    return np.where(scale > 0, np.abs(val) / np.where(scale > 0, scale, 1.0), 0.0)


def attainable_accuracy(num, den, roots, gains):
    """min over j = 1..3 of (beta S / |chi^(j)(r) / j!|)^(1/j), S = sum |c_i| |r|^i.

    The forward-error bound of a (possibly multiple) root of ``c = den + K num`` implied by its
    backward error ``beta = max(coefficient residual, eps)``.
    """
    beta_all = np.maximum(coeff_residual(num, den, roots, gains), EPS)
    num, den = _padded(num, den)
    r = np.asarray(roots)
    out = np.full(r.shape, np.inf)
    for i, k in enumerate(np.asarray(gains)):
        c = den + k * num
        s = np.polyval(np.abs(c), np.abs(r[i]))
        beta = beta_all[i]
        d = c
        for j in range(1, 4):
            d = np.polyder(d)
            if d.size == 0:
                break
            t = np.abs(np.polyval(d, r[i])) / math.factorial(j)
            with np.errstate(divide="ignore", invalid="ignore"):
                bound = np.where(s > 0, (beta * s / t) ** (1.0 / j), 0.0)
            out[i] = np.minimum(out[i], bound)
    return out


def max_step_over_scale(data, num=None, den=None):
    """Largest |r_j(k+1) - r_j(k)| over the local scale of the segment.

    Local scale of a root at a sample: distance to the nearest other closed-loop root, open-loop
    pole or zero, ignoring points closer than 1e-7 of the problem scale (coincident: a root on
    its starting pole, a double root at a breakaway point), and never below 100 times the root's
    attainable accuracy when ``num, den`` are given; segment scale: the larger of the two
    endpoint scales.
    """
    feats = np.concatenate([data.open_loop_poles, data.open_loop_zeros]).astype(complex)
    scale = max(float(np.max(np.abs(feats))), 1e-300)
    r = data.roots
    n = r.shape[1]
    ell = np.full(r.shape, np.inf)
    for j in range(n):
        tol = 1e-7 * np.maximum(scale, np.abs(r[:, j]))
        cands = [np.abs(r[:, j] - r[:, i]) for i in range(n) if i != j]
        cands += [np.abs(r[:, j] - f) for f in feats]
        for d in cands:
            ell[:, j] = np.minimum(ell[:, j], np.where(d > tol, d, np.inf))
    if num is not None:
        ell = np.maximum(ell, 100.0 * attainable_accuracy(num, den, r, data.gains))
    disp = np.abs(np.diff(r, axis=0))
    seg = np.maximum(ell[:-1], ell[1:])
    ratio = np.where(disp == 0, 0.0, disp / seg)
    return float(np.max(ratio))


def same_multiset(a, b, atol):
    """True if the complex values ``a`` and ``b`` agree as multisets (optimal pairing)."""
    from scipy.optimize import linear_sum_assignment

    a = np.asarray(a, complex)
    b = np.asarray(b, complex)
    if a.shape != b.shape:
        return False
    cost = np.abs(a[:, None] - b[None, :])
    rows, cols = linear_sum_assignment(cost)
    return bool(np.max(cost[rows, cols], initial=0.0) <= atol)
