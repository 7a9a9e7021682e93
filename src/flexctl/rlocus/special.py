"""Exact special points of a root locus ``D(s) + K N(s) = 0``, ``K > 0``.

All functions work on the positive locus of the system passed in; the engine passes ``-L`` for
the complementary (negative-gain) locus and flips the signs of the gains it reports.

* asymptotes: ``q = n - m`` branches go to infinity along ``s^q = -K k``; centroid
  ``(sum p - sum z) / q``;
* breakaway / break-in points: roots of ``N D' - N' D`` (seeds) polished by Newton on
  ``h(s) = N'/N - D'/D`` in the native form, kept where ``K = -D/N`` is real and > 0;
* imaginary-axis crossings: with ``D(jw) = Dr + j Di`` and ``N(jw) = Nr + j Ni`` (real polynomials
  in w), eliminating K gives ``Dr Ni - Di Nr = 0``; its real roots w >= 0 are polished by Newton
  on the two real equations ``Re, Im (D(jw) + K N(jw)) = 0`` in the unknowns (w, K);
* departure angle at a complex pole ``p`` of multiplicity ``mu``: near ``p`` the locus obeys
  ``(s - p)^mu = -K k prod(p - z) / prod'(p - p_i)``, so the angle is
  ``arg(-k prod(p - z) / prod'(p - p_i)) / mu``; the arrival angle at a zero ``z`` is
  ``arg(-D(z) / (k prod'(z - z_j))) / mu`` (``prod'`` omits the point itself).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from flexctl.lti.convert import SisoSystem
from flexctl.rlocus.chareq import CoefficientEquation, FactoredEquation
from flexctl.rlocus.data import Asymptotes, Crossing, SpecialPoint

__all__ = [
    "asymptotes",
    "breakaway_points",
    "imaginary_axis_crossings",
    "departure_angles",
    "arrival_angles",
    "clusters",
]

Eq = CoefficientEquation | FactoredEquation


def clusters(values: NDArray[np.complex128], rtol: float = 1e-6) -> list[tuple[complex, int]]:
    """Group nearly equal complex values: list of ``(mean, multiplicity)``."""
    vals = list(np.asarray(values, complex))
    out: list[tuple[complex, int]] = []
    used = [False] * len(vals)
    for i, v in enumerate(vals):
        if used[i]:
            continue
        group = [v]
        used[i] = True
        for j in range(i + 1, len(vals)):
            if not used[j] and abs(vals[j] - v) <= rtol * max(1.0, abs(v)):
                group.append(vals[j])
                used[j] = True
        out.append((complex(np.mean(group)), len(group)))
    return out


def asymptotes(sys: SisoSystem) -> Asymptotes:
    """Asymptote centroid (rad/s) and angles (deg) of the positive locus of ``sys``."""
    q = sys.relative_degree
    if q <= 0:
        return Asymptotes(centroid=None, angles_deg=())
    centroid = float((np.sum(sys.poles).real - np.sum(sys.zeros).real) / q)
    base = math.pi if sys.gain > 0 else 0.0  # arg(-k)
    angles = tuple(
        float(math.degrees((base + 2.0 * math.pi * i) / q) % 360.0) for i in range(q)
    )
    return Asymptotes(centroid=centroid, angles_deg=tuple(sorted(angles)))


def _feature_scale(sys: SisoSystem) -> float:
    feats = np.concatenate([sys.poles, sys.zeros])
    return float(max(np.max(np.abs(feats)) if feats.size else 0.0, 1e-300))


def breakaway_points(sys: SisoSystem, eq: Eq) -> tuple[SpecialPoint, ...]:
    """Breakaway and break-in points (real and complex) with gains > 0, sorted by gain."""
    num, den = sys.num, sys.den
    b: NDArray[np.float64] = np.polysub(
        np.polymul(num, np.polyder(den)), np.polymul(np.polyder(num), den)
    )
    b = np.trim_zeros(np.atleast_1d(b), "f")
    if b.size <= 1:
        return ()
    seeds = np.roots(b)
    scale = _feature_scale(sys)
    pts: list[SpecialPoint] = []
    for s0 in seeds:
        s = complex(s0)
        last = np.inf
        for _ in range(60):
            h, hp = eq.dlogl(np.array([s]))
            if not (np.isfinite(h[0]) and np.isfinite(hp[0])) or hp[0] == 0:
                break
            ds = complex(h[0] / hp[0])
            if abs(ds) >= last and abs(ds) <= 1e-12 * max(abs(s), scale):
                break  # stagnated at rounding level
            s -= ds
            last = abs(ds)
            if abs(ds) <= 1e-16 * max(abs(s), scale):
                break
        if abs(s.imag) <= 1e-12 * max(abs(s), scale):
            s = complex(s.real, 0.0)
        d, _, _, n, _, _ = eq.derivs(np.array([s]))
        dv, nv = complex(d[0]), complex(n[0])
        if not (np.isfinite(dv) and np.isfinite(nv)) or nv == 0:
            continue
        k = -dv / nv
        # Exclude points that are open-loop poles (K = 0) or zeros (K = inf).
        if min(np.min(np.abs(s - sys.poles), initial=np.inf),
               np.min(np.abs(s - sys.zeros), initial=np.inf)) <= 1e-7 * max(abs(s), scale):
            continue
        if not (k.real > 0 and abs(k.imag) <= 1e-8 * abs(k)):
            continue
        # Confirm it is a multiple root: h(s) ~ 0 relative to its terms.
        h, _ = eq.dlogl(np.array([s]))
        terms = np.sum(1.0 / np.abs(s - sys.poles)) + np.sum(1.0 / np.abs(s - sys.zeros))
        if abs(h[0]) > 1e-6 * terms:
            continue
        if any(abs(s - p.s) <= 1e-8 * max(abs(s), scale) for p in pts):
            continue
        pts.append(SpecialPoint(s=s, gain=float(k.real)))
    # enforce conjugate symmetry in the output
    out = []
    for p in pts:
        if p.s.imag < 0 and not any(abs(q.s - p.s.conjugate()) <= 1e-8 * scale for q in pts):
            continue
        out.append(p)
    return tuple(sorted(out, key=lambda p: (p.gain, p.s.real, p.s.imag)))


def _jw_parts(c: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Real polynomials (in w) of the real and imaginary parts of ``c(jw)``."""
    deg = c.size - 1
    re = np.zeros(deg + 1)
    im = np.zeros(deg + 1)
    for i, a in enumerate(c):
        k = deg - i
        sgn = (1.0, 1.0, -1.0, -1.0)[k % 4]
        if k % 2 == 0:
            re[i] = sgn * a
        else:
            im[i] = sgn * a
    return re, im


def imaginary_axis_crossings(sys: SisoSystem, eq: Eq) -> tuple[Crossing, ...]:
    """Imaginary-axis crossings (omega >= 0 rad/s, gain > 0), sorted by gain."""
    num, den = sys.num, sys.den
    dr, di = _jw_parts(den)
    nr, ni = _jw_parts(num)
    e = np.polysub(np.polymul(dr, ni), np.polymul(di, nr))
    e = np.trim_zeros(np.atleast_1d(e), "f")
    seeds: list[float] = [0.0]
    if e.size > 1:
        for w in np.roots(e):
            if abs(w.imag) <= 1e-3 * max(abs(w), 1e-300) and w.real > 0:
                seeds.append(float(w.real))
    scale = _feature_scale(sys)
    found: list[Crossing] = []
    for w0 in seeds:
        s = np.array([1j * w0])
        d, dd, _, n, dn, _ = eq.derivs(s)
        if n[0] == 0 or not np.isfinite(n[0]):
            continue
        kc = -d[0] / n[0]
        w, k = w0, float(kc.real)
        last = np.inf
        for _ in range(40):
            s = np.array([1j * w])
            d, dd, _, n, dn, _ = eq.derivs(s)
            f = d[0] + k * n[0]
            fw = 1j * (dd[0] + k * dn[0])
            fk = n[0]
            jac = np.array([[fw.real, fk.real], [fw.imag, fk.imag]])
            rhs = -np.array([f.real, f.imag])
            try:
                dw, dk = np.linalg.solve(jac, rhs)
            except np.linalg.LinAlgError:
                break
            if not (np.isfinite(dw) and np.isfinite(dk)):
                break
            size = abs(dw) / max(abs(w), scale) + abs(dk) / max(abs(k), 1e-300)
            if size >= last and size <= 1e-12:
                break  # stagnated at rounding level
            w += float(dw)
            k += float(dk)
            last = size
            if size <= 1e-16:
                break
        s = np.array([1j * w])
        d, _, _, n, _, _ = eq.derivs(s)
        res = abs(d[0] + k * n[0]) / max(abs(d[0]) + abs(k * n[0]), 1e-300)
        if not (res <= 1e-10 and k > 0 and np.isfinite(k)):
            continue
        # K = 0 means an open-loop pole on the axis (a start, not a crossing)
        if np.min(np.abs(1j * w - sys.poles), initial=np.inf) <= 1e-9 * max(abs(w), scale):
            continue
        w = abs(w)
        if any(abs(w - c.omega) <= 1e-9 * max(w, scale) and abs(k - c.gain) <= 1e-9 * k
               for c in found):
            continue
        found.append(Crossing(omega=float(w), gain=float(k)))
    return tuple(sorted(found, key=lambda c: (c.gain, c.omega)))


def departure_angles(sys: SisoSystem) -> dict[complex, float]:
    """Departure angle (deg, in (-180, 180]) at each complex open-loop pole."""
    out: dict[complex, float] = {}
    pc = clusters(sys.poles)
    zs = sys.zeros
    for p, mu in pc:
        if abs(p.imag) <= 1e-12 * max(1.0, abs(p)):
            continue
        others = np.array([q for q, m in pc for _ in range(m) if q != p], complex)
        val = -sys.gain * np.prod(p - zs) / np.prod(p - others)
        ang = math.degrees(math.atan2(val.imag, val.real) / mu)
        out[p] = _wrap(ang)
    return out


def arrival_angles(sys: SisoSystem) -> dict[complex, float]:
    """Arrival angle (deg, in (-180, 180]) at each complex open-loop zero."""
    out: dict[complex, float] = {}
    zc = clusters(sys.zeros)
    for z, mu in zc:
        if abs(z.imag) <= 1e-12 * max(1.0, abs(z)):
            continue
        others = np.array([q for q, m in zc for _ in range(m) if q != z], complex)
        val = -np.prod(z - sys.poles) / (sys.gain * np.prod(z - others))
        ang = math.degrees(math.atan2(val.imag, val.real) / mu)
        out[z] = _wrap(ang)
    return out


def _wrap(a: float) -> float:
    a = (a + 180.0) % 360.0 - 180.0
    return 180.0 if a == -180.0 else a
