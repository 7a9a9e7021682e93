"""Make the figures of docs/spacecraft.md.

Run: ``MPLBACKEND=Agg .venv/bin/python docs/figures/make_spacecraft_figures.py``. Writes
``spacecraft_full_vs_rotational.png`` and ``spacecraft_gamma_sweep.png`` next to this script and
prints the numbers quoted in the docs.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from flexctl.spacecraft import (
    assemble,
    cantilever_table,
    ets6_description,
    modal_table,
    reduced_model,
    rotational_model,
)

HERE = Path(__file__).resolve().parent


def full_vs_rotational() -> None:
    desc = ets6_description()
    g = math.pi
    full = {m.name: m for m in modal_table(assemble(desc, g)).elastic}
    rot = {m.name: m for m in modal_table(rotational_model(desc, g)).elastic}
    red = {m.name: m for m in modal_table(reduced_model(desc, g)).elastic}
    cant = {c.name: c.frequency_hz for c in cantilever_table(desc)}
    names = sorted(full, key=lambda n: full[n].frequency_hz)
    print(f"{'mode':<32} {'cantilever':>10} {'full':>8} {'rotational':>10} {'reduced':>8} "
          f"{'full/rot-1':>10}  meff_full[kg]")
    for n in names:
        r = red.get(n)
        print(f"{n:<32} {cant[full[n].cantilever]:10.4f} {full[n].frequency_hz:8.4f} "
              f"{rot[n].frequency_hz:10.4f} {'' if r is None else f'{r.frequency_hz:8.4f}':>8} "
              f"{full[n].frequency_hz / rot[n].frequency_hz - 1:10.2e}  "
              f"{np.round(full[n].effective_mass, 1)}")
    y = np.arange(len(names))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 5), sharey=True)
    colour = ["tab:blue" if full[n].symmetry == "symmetric" else "tab:red" for n in names]
    ratio_full = [full[n].frequency_hz / cant[full[n].cantilever] for n in names]
    ratio_rot = [rot[n].frequency_hz / cant[rot[n].cantilever] for n in names]
    ax1.barh(y + 0.2, ratio_full, 0.4, label="full 20-DOF", color="tab:blue")
    ax1.barh(y - 0.2, ratio_rot, 0.4, label="rotational 17-DOF", color="tab:orange")
    ax1.set_yticks(y, names)
    ax1.set_xlim(0.9, 2.2)
    ax1.set_xlabel("system-mode frequency / cantilever frequency")
    ax1.legend(loc="lower right", fontsize=8)
    ax1.invert_yaxis()
    diff = [full[n].frequency_hz / rot[n].frequency_hz - 1 for n in names]
    ax2.barh(y, diff, 0.6, color=colour)
    ax2.set_xscale("log")
    ax2.set_xlabel("f_full / f_rotational - 1  (blue: symmetric, red: antisymmetric)")
    ax2.grid(True, axis="x", which="both", alpha=0.3)
    fig.suptitle("ETS-VI, gamma = 180 deg: dropping translation removes the recoil of the body "
                 "in the symmetric modes", fontsize=10)
    fig.tight_layout()
    fig.savefig(HERE / "spacecraft_full_vs_rotational.png", dpi=110)
    plt.close(fig)


def gamma_sweep() -> None:
    desc = ets6_description()
    gam = np.arange(0.0, 361.0, 2.0)
    ff = np.array([[m.frequency_hz for m in modal_table(assemble(desc, math.radians(a))).elastic]
                   for a in gam])
    fr = np.array([[m.frequency_hz for m in
                    modal_table(rotational_model(desc, math.radians(a))).elastic] for a in gam])
    fig, ax = plt.subplots(figsize=(8, 4.8))
    for j in range(ff.shape[1]):
        ax.plot(gam, ff[:, j], color="tab:blue", lw=1.2, label="full" if j == 0 else None)
        ax.plot(gam, fr[:, j], color="tab:orange", lw=1.0, ls="--",
                label="rotational" if j == 0 else None)
    ax.set_yscale("log")
    ax.set_xlabel("paddle angle gamma [deg]")
    ax.set_ylabel("elastic system-mode frequency [Hz]")
    ax.set_xticks(np.arange(0, 361, 45))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("ETS-VI system modes over a paddle revolution", fontsize=9)
    fig.tight_layout()
    fig.savefig(HERE / "spacecraft_gamma_sweep.png", dpi=110)
    plt.close(fig)
    spread = (ff.max(axis=0) - ff.min(axis=0)) / ff.mean(axis=0)
    print("relative frequency spread over gamma (full model), per mode:",
          np.array2string(spread, precision=4))


if __name__ == "__main__":
    full_vs_rotational()
    gamma_sweep()
