"""Figures (PNG) and one HTML report of a balloon design: a thin layer over
:class:`flexctl.balloon.analysis.ReportData` (no computation here beyond picking what to draw).
"""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

import numpy as np

from flexctl.balloon.analysis import BalloonAnalysis, ReportData
from flexctl.rlocus import RootLocusData
from flexctl.rlocus.plot import root_locus_plot

__all__ = ["FIGURES", "write_figures", "write_html", "write_report", "summary_lines"]

#: File names of the figures, in report order.
FIGURES: tuple[str, ...] = (
    "minor_loop_locus.png",
    "locus_uncompensated.png",
    "locus_compensated.png",
    "step_responses.png",
    "frequency_responses.png",
    "switch_in.png",
)


def _fmt_c(z: complex) -> str:
    z = complex(z)
    tiny = 1e-12 * max(1.0, abs(z))
    z = complex(0.0 if abs(z.real) < tiny else z.real, 0.0 if abs(z.imag) < tiny else z.imag)
    if abs(z.imag) < 1e-12 * max(1.0, abs(z)):
        return f"{z.real:.6g}"
    sign = "+" if z.imag >= 0 else "-"
    return f"{z.real:.6g} {sign} {abs(z.imag):.6g}j"


def summary_lines(a: BalloonAnalysis) -> list[str]:
    """Human-readable summary of an analysis, one item per line."""
    p = a.params
    comp = a.compensator
    comp_txt = (
        "none (G_c = 1)"
        if comp is None
        else f"K1 = {comp.K1:.6g}, K2 = {comp.K2:.6g}, K3 = {comp.K3:.6g}"
        f"  (poles {_fmt_c(comp.poles_zeros()[0][0])}, zeros {_fmt_c(comp.poles_zeros()[1][0])})"
    )
    m = a.margins.as_dict()

    def mtxt(key: str, unit: str) -> str:
        v = m[key]
        return "none" if v is None else f"{v:.4g}{unit}"

    lines = [
        f"balloon elevation loop: preset {p.name}, {a.form} model, K_c = {a.kc:g}, "
        f"K_s = {p.K_s:g} V/rad",
        f"compensator: {comp_txt}",
        "open-loop poles:   " + ", ".join(_fmt_c(z) for z in a.open_loop_poles),
        "open-loop zeros:   " + (", ".join(_fmt_c(z) for z in a.open_loop_zeros) or "none"),
        "closed-loop poles: " + ", ".join(_fmt_c(z) for z in a.closed_loop_poles),
        f"stable: {'yes' if a.stable else 'no'} (largest real part {a.max_real_part:.4g} 1/s)",
        "imaginary-axis crossings as K_c varies: "
        + (", ".join(f"K_c = {k:.6g} at {w:.5g} rad/s" for k, w in a.axis_crossings) or "none"),
        f"margins (python-control): gain {mtxt('gain_margin', '')} at "
        f"{mtxt('gain_margin_omega', ' rad/s')}, phase {mtxt('phase_margin_deg', ' deg')} at "
        f"{mtxt('phase_margin_omega', ' rad/s')}, stability margin {mtxt('stability_margin', '')}",
        "minor loop G_0 poles: "
        + ", ".join(_fmt_c(z) for z in a.minor_loop_poles)
        + "; zeros: "
        + ", ".join(_fmt_c(z) for z in a.minor_loop_zeros),
        f"swing periods: T1 = {a.periods.T1:.4g} s, T2 = {a.periods.T2:.4g} s, "
        f"T2' = {a.periods.T2_physical:.4g} s (exact double pendulum: "
        f"{a.periods.long_exact:.4g} s, {a.periods.short_exact:.4g} s)",
        f"error |thetaE/thetaS| at the long-period swing frequency w1 = "
        f"{a.long_pendulum_omega:.4g} rad/s: {a.error_db_at_long_pendulum:.2f} dB",
    ]
    return lines


def _locus_panel(
    data: RootLocusData, ax: Any, title: str, kc: float, label: str, zoom_omega: float | None
) -> None:
    """Locus with the roots at the operating gain; ``zoom_omega`` frames the swing pair."""
    root_locus_plot(data, ax, title=title, show_asymptotes=False)
    r = data.roots_at(kc)
    ax.plot(r.real, r.imag, "*", color="tab:red", ms=9, label=label)
    ax.legend(loc="lower left", fontsize=7)
    if zoom_omega is None:
        pts = np.concatenate([data.open_loop_poles, data.open_loop_zeros, r])
        span = 1.25 * float(np.max(np.abs(pts)))
        ax.set_xlim(-span, 0.35 * span)
        ax.set_ylim(-span, span)
        return
    allr = np.concatenate([data.roots.ravel(), r])

    def near(z: np.ndarray) -> np.ndarray:  # the swing pair region, not the fast branches
        return (
            (z.imag > 0.9 * zoom_omega) & (z.imag < 1.1 * zoom_omega) & (z.real > -0.1 * zoom_omega)
        )

    band = allr[near(allr)]
    x0, x1 = float(np.min(band.real)), float(np.max(band.real))
    y0, y1 = float(np.min(band.imag)), float(np.max(band.imag))
    pad = 0.15 * max(x1 - x0, y1 - y0, 1e-3 * zoom_omega)
    ax.set_xlim(min(x0, 0.0) - pad, max(x1, 0.0) + pad)
    ax.set_ylim(y0 - pad, y1 + pad)


def write_figures(data: ReportData, out: Path) -> list[Path]:
    """Write the PNG figures of :data:`FIGURES` into ``out`` and return their paths."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    a = data.analysis
    kc = a.kc
    paths: list[Path] = []

    def save(fig: Any, name: str) -> None:
        path = out / name
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)

    ws = 2 * np.pi / a.periods.short_exact
    # 1. minor loop (its operating gain is 1: G_0 already carries n^2 K_T K_f / (R I_T))
    fig, axs = plt.subplots(1, 2, figsize=(11.0, 5.0))
    for ax, zoom in ((axs[0], None), (axs[1], ws)):
        _locus_panel(
            data.minor_locus,
            ax,
            "minor loop G_0" + (" (swing pair zoom)" if zoom else ""),
            1.0,
            "K = 1 (actual loop)",
            zoom,
        )
    save(fig, FIGURES[0])

    # 2./3. whole loop without and with compensation: full view and swing-pair zoom
    for name, locus, what in (
        (FIGURES[1], data.locus_uncompensated, "without compensation"),
        (FIGURES[2], data.locus_compensated, "with compensation"),
    ):
        fig, axs = plt.subplots(1, 2, figsize=(11.0, 5.0))
        for ax, zoom in ((axs[0], None), (axs[1], ws)):
            _locus_panel(
                locus,
                ax,
                f"elevation loop {what}" + (" (swing pair zoom)" if zoom else ", K = K_c"),
                kc,
                f"K_c = {kc:g}",
                zoom,
            )
        save(fig, name)

    # 4. step responses
    fig, ax = plt.subplots(figsize=(7.0, 4.5))
    for lab, y in zip(data.steps.labels, data.steps.responses, strict=True):
        ax.plot(data.steps.t, y, label=lab)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("theta3 / thetaS step")
    ax.set_ylim(-0.5, 2.5)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8)
    ax.set_title("closed-loop step responses (from roots and residues)")
    save(fig, FIGURES[3])

    # 5. frequency responses with the swing band shaded
    fig, axs = plt.subplots(1, 2, figsize=(11.0, 4.5))
    for ax, key, title in (
        (axs[0], "output", "|theta3 / thetaS|"),
        (axs[1], "error", "|thetaE / thetaS|"),
    ):
        for fr, lab in (
            (data.freq_uncompensated, "no compensator"),
            (data.freq_compensated, "compensated"),
        ):
            resp = getattr(fr, key)
            ax.semilogx(resp.omega, resp.magnitude_db, label=lab)
        ax.axvspan(*data.swing_band, color="tab:orange", alpha=0.2, label="line-pendulum band")
        ax.axvline(a.long_pendulum_omega, color="tab:orange", lw=0.8)
        ax.set_xlabel("omega (rad/s)")
        ax.set_ylabel("dB")
        ax.set_title(f"{title}, K_c = {kc:g}")
        ax.grid(True, which="both", lw=0.3)
        ax.legend(fontsize=8)
    save(fig, FIGURES[4])

    # 6. switch-in time history
    sim = data.switch_in
    fig, axs = plt.subplots(2, 1, figsize=(8.0, 6.0), sharex=True)
    axs[0].plot(sim.t, np.degrees(sim.theta2), lw=0.8, label="gondola th2")
    axs[0].plot(sim.t, np.degrees(sim.theta1), lw=0.8, label="line th1")
    axs[1].plot(sim.t, np.degrees(sim.theta_e), lw=0.8, color="tab:green", label="error thetaE")
    for ax in axs:
        if sim.switch_time is not None:
            ax.axvline(sim.switch_time, color="k", ls="--", lw=0.8, label="compensator in")
        ax.set_ylabel("deg")
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=8, loc="upper left")
    axs[0].set_title(f"nonlinear simulation, K_c = {kc:g}: compensator switched in")
    axs[1].set_xlabel("time (s)")
    save(fig, FIGURES[5])
    return paths


def write_html(data: ReportData, out: Path, figures: list[Path]) -> Path:
    """Write ``report.html`` (summary + figures) into ``out`` and return its path."""
    a = data.analysis
    rc = data.report_compensator
    note = ""
    if a.compensator is None:
        note = (
            "<p>The analysed design has no compensator; the compensated figures use the preset's "
            f"default compensator K1 = {rc.K1:.6g}, K2 = {rc.K2:.6g}, K3 = {rc.K3:.6g}.</p>"
        )
    items = "\n".join(f"<li>{html.escape(line)}</li>" for line in summary_lines(a))
    imgs = "\n".join(
        f'<figure><img src="{html.escape(f.name)}" alt="{html.escape(f.stem)}">'
        f"<figcaption>{html.escape(f.stem.replace('_', ' '))}</figcaption></figure>"
        for f in figures
    )
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>flexctl balloon report: {html.escape(a.params.name)}</title>
<style>body{{font-family:sans-serif;max-width:1150px;margin:1em auto}}
img{{max-width:100%}} li{{font-family:monospace;margin:.2em 0}}</style></head>
<body><h1>Balloon-borne telescope elevation loop</h1>
<ul>
{items}
</ul>
{note}
{imgs}
</body></html>
"""
    path = out / "report.html"
    path.write_text(page, encoding="utf-8")
    return path


def write_report(data: ReportData, out: Path) -> list[Path]:
    """Write all figures and the HTML report into ``out``; return every written path."""
    out.mkdir(parents=True, exist_ok=True)
    figs = write_figures(data, out)
    return [*figs, write_html(data, out, figs)]
