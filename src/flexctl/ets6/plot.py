"""The source's four figure kinds for one run: attitude, rates, control torque, and wheel tacho
pulses (wheel modes) or thruster counts (thruster modes). Thin matplotlib layer over
:class:`flexctl.ets6.telemetry.Telemetry` DataFrames."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

__all__ = ["attitude_figure", "rates_figure", "torque_figure", "actuator_figure", "save_all"]

_AX = ("roll", "pitch", "yaw")


def _three(df: pd.DataFrame, cols: list[str], ylabel: str, title: str,
           extra: list[str] | None = None) -> Figure:
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
    for i, (ax, col) in enumerate(zip(axes, cols, strict=True)):
        ax.plot(df["t_s"], df[col], lw=0.8, label=col)
        if extra is not None:
            ax.plot(df["t_s"], df[extra[i]], lw=0.8, ls="--", label=extra[i])
            ax.legend(loc="upper right", fontsize=7)
        ax.set_ylabel(f"{_AX[i]} [{ylabel}]")
        ax.grid(True, lw=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def attitude_figure(df: pd.DataFrame) -> Figure:
    """Attitude angles with the command [deg]."""
    return _three(df, [f"{a}_deg" for a in _AX], "deg", "Attitude",
                  extra=[f"{a}_cmd_deg" for a in _AX])


def rates_figure(df: pd.DataFrame) -> Figure:
    """Attitude rates [deg/s]."""
    return _three(df, [f"{a}_rate_deg_s" for a in _AX], "deg/s", "Attitude rate")


def torque_figure(df: pd.DataFrame) -> Figure:
    """Commanded control torques [N m]."""
    return _three(df, [f"torque_cmd_{a}_nm" for a in _AX], "N m", "Control torque command")


def actuator_figure(df: pd.DataFrame, wheels: bool) -> Figure:
    """Wheel tachometer pulses per cycle (``wheels``) or thruster counts per cycle."""
    fig, ax = plt.subplots(figsize=(8, 4))
    if wheels:
        for i in range(1, 5):
            ax.plot(df["t_s"], df[f"tacho_pulses_{i}"], lw=0.8, label=f"wheel {i}")
        ax.set_ylabel("tacho pulses per cycle")
        ax.set_title("Wheel tachometer pulses")
    else:
        for i in range(1, 7):
            ax.step(df["t_s"], df[f"thruster_counts_{i}"], lw=0.8, where="post",
                    label=f"{i}A")
        ax.set_ylabel("counts per cycle [ms]")
        ax.set_title("Thruster counts")
    ax.set_xlabel("time [s]")
    ax.legend(fontsize=7, ncol=3)
    ax.grid(True, lw=0.3)
    fig.tight_layout()
    return fig


def save_all(df: pd.DataFrame, out_dir: str | Path, wheels: bool) -> list[Path]:
    """Write the four figures as PNG into ``out_dir``; returns their paths."""
    out = Path(out_dir)
    paths = []
    for name, fig in (("attitude", attitude_figure(df)), ("rates", rates_figure(df)),
                      ("torque", torque_figure(df)), ("actuators", actuator_figure(df, wheels))):
        p = out / f"{name}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths
