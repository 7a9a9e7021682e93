"""Matplotlib view of a :class:`flexctl.rlocus.RootLocusData` (a thin layer, no computation)."""

from __future__ import annotations

from typing import Any

import numpy as np

from flexctl.rlocus.data import RootLocusData

__all__ = ["root_locus_plot"]


def root_locus_plot(
    data: RootLocusData,
    ax: Any = None,
    *,
    show_special: bool = True,
    show_asymptotes: bool = True,
    title: str | None = None,
    xlim: tuple[float, float] | None = None,
    ylim: tuple[float, float] | None = None,
) -> Any:
    """Draw the branches, open-loop poles (x) and zeros (o) and the special points.

    Parameters
    ----------
    data : RootLocusData
    ax : matplotlib Axes, optional
        Axes to draw into; a new figure is made when None.
    show_special : bool
        Mark breakaway points (diamonds) and imaginary-axis crossings (squares).
    show_asymptotes : bool
        Draw the asymptotes from the centroid (dotted).
    title : str, optional
    xlim, ylim : (float, float), optional
        Axis limits (rad/s); by default they frame the poles, zeros and special points.

    Returns
    -------
    matplotlib Axes
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6.0, 5.0))
    for j in range(data.roots.shape[1]):
        br = data.roots[:, j]
        ax.plot(br.real, br.imag, "-", lw=1.3)
    p, z = data.open_loop_poles, data.open_loop_zeros
    ax.plot(p.real, p.imag, "kx", ms=8, mew=1.5, label="open-loop poles")
    if z.size:
        ax.plot(z.real, z.imag, "ko", ms=7, mfc="none", mew=1.5, label="open-loop zeros")
    pts = [complex(x) for x in np.concatenate([p, z])]
    if show_special:
        if data.breakaway_points:
            b = np.array([q.s for q in data.breakaway_points])
            ax.plot(b.real, b.imag, "D", color="tab:red", ms=6, label="breakaway")
            pts += list(b)
        if data.crossings:
            w = np.array([c.omega for c in data.crossings])
            ax.plot(np.zeros(2 * w.size), np.concatenate([w, -w]), "s", color="tab:purple",
                    ms=6, label="j-axis crossing")
            pts += [complex(0, x) for x in w]
    arr = np.array(pts, dtype=complex)
    span = float(np.max(np.abs(arr - np.mean(arr)))) if arr.size else 1.0
    span = span if span > 0 else 1.0
    cx, cy = float(np.mean(arr.real)), 0.0
    if show_asymptotes and data.asymptotes.centroid is not None:
        c = data.asymptotes.centroid
        for a in data.asymptotes.angles_deg:
            e = np.exp(1j * np.radians(a)) * 3 * span
            ax.plot([c, c + e.real], [0, e.imag], ":", color="0.5", lw=0.8)
    ax.set_xlim(xlim or (cx - 1.6 * span, cx + 1.6 * span))
    ax.set_ylim(ylim or (cy - 1.6 * span, cy + 1.6 * span))
    ax.axhline(0, color="0.7", lw=0.6)
    ax.axvline(0, color="0.7", lw=0.6)
    ax.set_xlabel("real part (rad/s)")
    ax.set_ylabel("imaginary part (rad/s)")
    ax.set_title(title or ("complementary root locus (K <= 0)" if data.negative else "root locus"))
    ax.legend(loc="best", fontsize=8)
    return ax
