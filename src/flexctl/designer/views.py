"""Data layer of the designer: everything the page draws, computed from a :class:`DesignState`.

:func:`compute_views` is pure (state in, :class:`ViewData` out) and knows nothing of Bokeh; the
app only copies these arrays into its data sources.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexctl.designer import _analysis
from flexctl.designer.plant import build_plant
from flexctl.designer.robust import (
    RobustSummary,
    robustness_summary,
    varied_plant,
)
from flexctl.designer.state import (
    DesignState,
    Requirements,
    balloon_gains,
    compensated,
    expand_pairs,
    open_loop,
)

__all__ = [
    "PoleRow",
    "Region",
    "ViewData",
    "compute_views",
    "compute_overlay",
    "pole_rows",
    "step_horizon",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PoleRow:
    """One closed-loop pole with its damping ratio, natural frequency and requirement check.

    Attributes
    ----------
    s : complex
        The pole (rad/s).
    zeta : float
        Damping ratio ``-Re(s)/|s|`` (0 at the origin; negative when unstable).
    wn : float
        Natural frequency ``|s|`` (rad/s).
    violations : tuple of str
        Requirements this pole breaks ("zeta_min", "ts_max", "wn_min").
    """

    s: complex
    zeta: float
    wn: float
    violations: tuple[str, ...]


@dataclass(frozen=True)
class Region:
    """A shaded "forbidden" region of the s-plane (polygons, rad/s)."""

    name: str
    xs: tuple[tuple[float, ...], ...]
    ys: tuple[tuple[float, ...], ...]


@dataclass(frozen=True)
class ViewData:
    """Everything the designer draws for one state."""

    revision: int
    gain: float
    branches: tuple[tuple[FloatArray, FloatArray], ...]
    plant_poles: NDArray[np.complex128]
    plant_zeros: NDArray[np.complex128]
    comp_zeros: NDArray[np.complex128]
    comp_poles: NDArray[np.complex128]
    closed_loop_poles: NDArray[np.complex128]
    rows: tuple[PoleRow, ...]
    stable: bool
    t: FloatArray
    step: FloatArray
    w: FloatArray
    out_mag_db: FloatArray
    out_phase_deg: FloatArray
    err_mag_db: FloatArray
    err_phase_deg: FloatArray
    margins: Any
    swing_band: tuple[float, float] | None
    swing_marks: tuple[float, ...]
    regions: tuple[Region, ...]
    violations: tuple[str, ...]
    robust_branches: tuple[tuple[FloatArray, FloatArray], ...]
    robust: RobustSummary | None
    extent: tuple[float, float, float, float]
    balloon_gains: tuple[float, float, float] | None
    error: str | None
    pick: _analysis.LocusPick | None


def pole_rows(poles: NDArray[np.complex128], req: Requirements) -> tuple[PoleRow, ...]:
    """Damping, natural frequency and requirement violations of each closed-loop pole."""
    rows = []
    for p in poles:
        wn = float(abs(p))
        zeta = float(-p.real / wn) if wn > 0 else 0.0
        bad = []
        if req.zeta_min is not None and zeta < req.zeta_min:
            bad.append("zeta_min")
        if req.ts_max is not None and -p.real < 4.0 / req.ts_max:
            bad.append("ts_max")
        if req.wn_min is not None and wn < req.wn_min:
            bad.append("wn_min")
        rows.append(PoleRow(s=complex(p), zeta=zeta, wn=wn, violations=tuple(bad)))
    return tuple(rows)


def step_horizon(poles: NDArray[np.complex128]) -> float:
    """A step-response length (s) that shows the slowest closed-loop mode settle (or diverge)."""
    wn = np.abs(poles)
    nonzero = wn[wn > 1e-12]
    if nonzero.size == 0:
        return 10.0
    sigma = -poles.real[wn > 1e-12]
    t_fast = 10.0 / float(np.max(nonzero))
    if np.any(sigma <= 0):
        grow = float(np.max(-sigma))
        t = 8.0 / grow if grow > 0 else 60.0 * 2 * math.pi / float(np.min(nonzero))
    else:
        t = 6.0 / float(np.min(sigma))
    t = min(t, 60.0 * 2 * math.pi / float(np.min(nonzero)), 1e4 * t_fast)
    return float(max(t, t_fast))


def _frequency_grid(
    features: NDArray[np.complex128], band: tuple[float, float] | None
) -> FloatArray:
    mags = np.abs(features)
    mags = mags[mags > 1e-9]
    lo = float(np.min(mags)) if mags.size else 1.0
    hi = float(np.max(mags)) if mags.size else 1.0
    if band is not None:
        lo, hi = min(lo, band[0]), max(hi, band[1])
    w = [np.logspace(math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1, 400)]
    for p in features:  # resolve lightly damped peaks and notches
        wn = abs(p)
        if wn > 1e-9:
            zeta = abs(p.real) / wn
            if zeta < 0.2:
                w.append(wn * (1 + np.linspace(-4, 4, 25) * max(zeta, 1e-4)))
    grid = np.unique(np.concatenate(w))
    return grid[grid > 0]


def _regions(req: Requirements, big: float) -> tuple[Region, ...]:
    out = []
    if req.zeta_min is not None:
        z = req.zeta_min
        c = math.sqrt(max(1 - z * z, 0.0))
        xs = (0.0, -z * big, big, big)
        upper = (0.0, c * big, big, 0.0)
        lower = (0.0, -c * big, -big, 0.0)
        out.append(Region("zeta_min", (xs, xs), (upper, lower)))
    if req.ts_max is not None:
        x0 = -4.0 / req.ts_max
        out.append(Region("ts_max", ((x0, big, big, x0),), ((-big, -big, big, big),)))
    if req.wn_min is not None:
        th = np.linspace(0, 2 * math.pi, 73)
        r = req.wn_min
        out.append(
            Region("wn_min", (tuple(r * np.cos(th)),), (tuple(r * np.sin(th)),))
        )
    return tuple(out)


def _extent(points: NDArray[np.complex128]) -> tuple[float, float, float, float]:
    pts = points[np.isfinite(points)]
    if pts.size == 0:
        return (-1.0, 1.0, -1.0, 1.0)
    r = max(float(np.max(np.abs(pts))), 1e-6)
    xmin = min(float(np.min(pts.real)), 0.0)
    xmax = max(float(np.max(pts.real)), 0.0)
    ymax = max(float(np.max(np.abs(pts.imag))), 0.1 * r)
    pad = 0.25 * max(xmax - xmin, 2 * ymax, 0.1 * r)
    return (xmin - pad, xmax + pad, -ymax - pad, ymax + pad)


def _branches(lines: _analysis.LocusLines) -> tuple[tuple[FloatArray, FloatArray], ...]:
    roots = lines.roots
    return tuple(
        (np.ascontiguousarray(roots[:, j].real), np.ascontiguousarray(roots[:, j].imag))
        for j in range(roots.shape[1])
    )


def compute_overlay(
    state: DesignState,
) -> tuple[tuple[tuple[FloatArray, FloatArray], ...], RobustSummary | None]:
    """Robustness overlay of ``state``: the faint loci and the worst-case summary.

    Returns ``((), None)`` when the overlay is off.
    """
    rob = state.robustness
    if rob.parameter is None:
        return (), None
    factors = np.linspace(1 - rob.spread, 1 + rob.spread, rob.samples)
    loops = [
        compensated(varied_plant(state.loop, rob.parameter, float(f)), state.zeros, state.poles)
        for f in factors
    ]
    branches: tuple[tuple[FloatArray, FloatArray], ...] = ()
    for ln, ld in loops:
        branches += _branches(_analysis.overlay_locus(ln, ld))
    return branches, robustness_summary(factors, loops, state.gain, rob.parameter)


def compute_views(state: DesignState, *, overlay: bool = True) -> ViewData:
    """Compute every view of ``state``: locus, closed-loop poles, step, Bode, margins, overlay.

    Parameters
    ----------
    state : DesignState
    overlay : bool
        Include the robustness overlay (:func:`compute_overlay`); the app computes it in a
        second step so that the main views update first.
    """
    plant = build_plant(state.loop)
    num, den = open_loop(state)
    k = state.gain
    lines = _analysis.locus(num, den)
    poles = _analysis.closed_loop_poles(num, den, k)
    rows = pole_rows(poles, state.requirements)
    stable = bool(np.all(poles.real < 0))

    kn = np.asarray(num) * k
    cl_den = np.polyadd(np.asarray(den), kn)
    t = np.linspace(0.0, step_horizon(poles), 600)
    y = _analysis.step(tuple(kn), tuple(cl_den), t)

    features = np.concatenate([poles, lines.open_loop_poles, lines.open_loop_zeros])
    w = _frequency_grid(features, plant.swing_band)
    out, err = _analysis.loop_frequency(tuple(kn), den, w)
    marg = _analysis.margins(tuple(kn), den)

    plant_poles = np.roots(plant.den) if len(plant.den) > 1 else np.zeros(0, complex)
    plant_zeros = np.roots(plant.num) if len(plant.num) > 1 else np.zeros(0, complex)
    comp_zeros = expand_pairs(state.zeros)
    comp_poles = expand_pairs(state.poles)
    extent = _extent(np.concatenate([features, comp_zeros, comp_poles]))
    big = 20.0 * max(abs(v) for v in extent)

    robust_branches, summary = compute_overlay(state) if overlay else ((), None)

    violations = tuple(sorted({v for r in rows for v in r.violations}))
    return ViewData(
        revision=state.revision,
        gain=k,
        branches=_branches(lines),
        plant_poles=np.asarray(plant_poles, complex),
        plant_zeros=np.asarray(plant_zeros, complex),
        comp_zeros=comp_zeros,
        comp_poles=comp_poles,
        closed_loop_poles=poles,
        rows=rows,
        stable=stable,
        t=t,
        step=y,
        w=w,
        out_mag_db=20 * np.log10(np.maximum(np.abs(out), 1e-300)),
        out_phase_deg=np.degrees(np.unwrap(np.angle(out))),
        err_mag_db=20 * np.log10(np.maximum(np.abs(err), 1e-300)),
        err_phase_deg=np.degrees(np.unwrap(np.angle(err))),
        margins=marg,
        swing_band=plant.swing_band,
        swing_marks=plant.swing_marks,
        regions=_regions(state.requirements, big),
        violations=violations,
        robust_branches=robust_branches,
        robust=summary,
        extent=extent,
        balloon_gains=balloon_gains(state),
        error=state.error,
        pick=state.pick,
    )

