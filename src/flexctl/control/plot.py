"""Figures of a :class:`flexctl.control.record.DesignRecord` (thin matplotlib layer)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from flexctl.control.record import DesignRecord

__all__ = ["locus_plot", "bode_plot", "save_record_figures"]


def locus_plot(rec: DesignRecord, ax: Any = None) -> Any:
    """Root loci (gain 0..2 on each axis' command) in the s-plane equivalent ``ln(z) / dt``.

    Two panels: the rigid-body / low-frequency region and a zoom on the flexible modes near the
    imaginary axis (where a destabilised mode would cross). Dots mark the design gain 1.
    """
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11.0, 5.0))
    dt = rec.controller.dt
    cols = {"roll": "tab:blue", "pitch": "tab:orange", "yaw": "tab:green"}
    for name, data in rec.loci.items():
        with np.errstate(divide="ignore", invalid="ignore"):
            sr = np.log(data.roots.astype(complex)) / dt
        i1 = int(np.argmin(np.abs(data.params - 1.0)))
        for a in (a1, a2):
            for j in range(sr.shape[1]):
                a.plot(sr[:, j].real, sr[:, j].imag, "-", color=cols.get(name, "k"), lw=0.8,
                       label=name if j == 0 and a is a1 else None)
            a.plot(sr[i1].real, sr[i1].imag, ".", color=cols.get(name, "k"), ms=4)
    a1.set_xlim(-0.15, 0.01)
    a1.set_ylim(-0.01, 0.12)
    a1.set_title(f"{rec.mode}: low-frequency roots (rad/s)")
    a2.set_xlim(-0.06, 0.01)
    a2.set_ylim(0.0, 2 * np.pi * 2.0)
    a2.set_title("flexible modes, zoom on Re s ~ 0")
    for a in (a1, a2):
        a.axvline(0.0, color="k", lw=0.6)
        a.set_xlabel("Re s [1/s]")
        a.set_ylabel("Im s [rad/s]")
    a1.legend(loc="upper left")
    fig.tight_layout()
    return fig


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
        fig = locus_plot(rec)
        p = out / f"{rec.mode}_locus.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        files.append(p)
    if rec.bode:
        fig = bode_plot(rec)
        p = out / f"{rec.mode}_bode.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        files.append(p)
    return files
