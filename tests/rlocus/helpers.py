"""Independent checks shared by the root-locus tests (written from the issue's definitions)."""

from __future__ import annotations

import numpy as np


def coeff_residual(num, den, roots, gains):
    """Componentwise backward error |D + K N| / (sum |d_i r^i| + |K| sum |n_i r^i|)."""
    num = np.asarray(num, float)
    den = np.asarray(den, float)
    num = np.concatenate([np.zeros(den.size - num.size), num])
    r = np.asarray(roots)
    k = np.asarray(gains)[:, None]
    val = np.polyval(den, r) + k * np.polyval(num, r)
    ar = np.abs(r)
    scale = np.polyval(np.abs(den), ar) + np.abs(k) * np.polyval(np.abs(num), ar)
    return np.where(scale > 0, np.abs(val) / np.where(scale > 0, scale, 1.0), 0.0)


def max_step_over_scale(data):
    """Largest |r_j(k+1) - r_j(k)| over the local scale of the segment.

    Local scale of a root at a sample: distance to the nearest other closed-loop root, open-loop
    pole or zero, ignoring points closer than 1e-7 of the problem scale (coincident: a root on
    its starting pole, a double root at a breakaway point); segment scale: the larger of the two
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
    disp = np.abs(np.diff(r, axis=0))
    seg = np.maximum(ell[:-1], ell[1:])
    ratio = np.where(disp == 0, 0.0, disp / seg)
    return float(np.max(ratio))
