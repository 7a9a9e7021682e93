"""Figures of a :class:`flexctl.control.record.DesignRecord` (thin matplotlib layer)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from flexctl.control.record import DesignRecord

__all__ = ["locus_plot", "bode_plot", "save_record_figures"]


def locus_plot(rec: DesignRecord, ax: Any = None) -> Any:
    """z-plane root loci (gain 0..2 on each axis' command) with the unit circle."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6.0, 6.0))
    th = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(th), np.sin(th), "k:", lw=0.8)
    for (name, data), col in zip(rec.loci.items(), ("tab:blue", "tab:orange", "tab:green"),
                                 strict=False):
        r = data.roots
        for j in range(r.shape[1]):
            ax.plot(r[:, j].real, r[:, j].imag, "-", color=col, lw=0.8,
                    label=name if j == 0 else None)
        i1 = int(np.argmin(np.abs(data.params - 1.0)))
        ax.plot(r[i1].real, r[i1].imag, ".", color=col, ms=4)
    ax.set_xlabel("Re z")
    ax.set_ylabel("Im z")
    ax.set_aspect("equal")
    ax.set_title(f"{rec.mode}: closed-loop roots vs loop gain (0..2), dots at 1")
    ax.legend(loc="lower left")
    return ax


def bode_plot(rec: DesignRecord) -> Any:
    """Bode magnitude/phase of each loop L_i (broken at that axis' command)."""
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.0, 6.0), sharex=True)
    for name, fr in rec.bode.items():
        a1.semilogx(fr.omega, fr.magnitude_db, label=name)
        a2.semilogx(fr.omega, fr.phase_deg, label=name)
    a1.axhline(0.0, color="k", lw=0.6)
    a1.set_ylabel("|L| [dB]")
    a2.set_ylabel("phase [deg]")
    a2.set_xlabel("omega [rad/s]")
    a1.legend()
    a1.set_title(f"{rec.mode}: loop transfer per axis")
    return fig


def save_record_figures(rec: DesignRecord, out: Path) -> list[Path]:
    """Write ``<mode>_locus.png`` and ``<mode>_bode.png`` into ``out``."""
    import matplotlib.pyplot as plt

    files = []
    if rec.loci:
        ax = locus_plot(rec)
        p = out / f"{rec.mode}_locus.png"
        ax.figure.savefig(p, dpi=110)
        plt.close(ax.figure)
        files.append(p)
    if rec.bode:
        fig = bode_plot(rec)
        p = out / f"{rec.mode}_bode.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        files.append(p)
    return files
