"""Benchmark: building the ETS-VI model and its modal table; a 360-angle paddle sweep.

Run: ``.venv/bin/python benchmarks/bench_model.py``. Prints our figures and a baseline's side by
side (same process), with ratios. Baseline = what one writes without the structure: assemble,
then ``scipy.linalg.eig`` of the full 40 x 40 system matrix A (46) with eigenvectors, sort, and
recover frequencies, damping ratios and body amplitudes from the eigenvectors.
Targets (issue 3): model + modal table < 10 ms; 360-angle sweep with the table < 1 s.
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.linalg as sla

from flexctl.spacecraft import (
    assemble,
    ets6_description,
    mass_matrix,
    mass_matrix_function,
    modal_table,
)
from flexctl.spacecraft.modal import modal_arrays


def _best(fn, repeat: int = 7, number: int = 20) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def baseline_table(desc, g):
    s = assemble(desc, g)
    lam, vec = sla.eig(s.A)
    keep = lam.imag > 1e-9
    lam, vec = lam[keep], vec[:20, keep]
    order = np.argsort(np.abs(lam))
    lam, vec = lam[order], vec[:, order]
    wn = np.abs(lam)
    zeta = -lam.real / wn
    body = vec[:6] / np.linalg.norm(vec, axis=0)
    return wn / (2 * math.pi), zeta, body


def ours(desc, g):
    return modal_table(assemble(desc, g))


def main() -> None:
    desc = ets6_description()
    g = math.pi
    # agreement first: same frequencies
    f_ours = np.array([m.frequency_hz for m in ours(desc, g).elastic])
    f_base = baseline_table(desc, g)[0]
    print(f"max |f_ours - f_baseline| / f = {np.max(np.abs(f_ours - f_base) / f_base):.2e}")

    t_asm = _best(lambda: assemble(desc, g))
    t_m = _best(lambda: mass_matrix(desc, g))
    mfun = mass_matrix_function(desc)
    t_mf = _best(lambda: mfun(g), number=200)
    t_ours = _best(lambda: ours(desc, g))
    t_base = _best(lambda: baseline_table(desc, g))
    s = assemble(desc, g)
    a = s.A
    t_kern = _best(lambda: modal_arrays(s.M, s.D, s.K, 6), number=50)
    t_eig = _best(lambda: sla.eig(a), number=50)
    print(f"{'task':<44} {'ours':>10} {'baseline':>10} {'ratio':>7}")
    print(f"{'M(gamma): mass_matrix_function vs mass_matrix':<44} {t_mf * 1e6:8.1f}us "
          f"{t_m * 1e6:8.1f}us {t_m / t_mf:6.1f}x")
    print(f"{'assemble(desc, gamma)':<44} {t_asm * 1e6:8.1f}us {'':>10} {'':>7}")
    print(f"{'eigen kernel: structured eigh vs eig(A) 40x40':<44} {t_kern * 1e6:8.1f}us "
          f"{t_eig * 1e6:8.1f}us {t_eig / t_kern:6.2f}x")
    print(f"{'model + modal table (one angle)':<44} {t_ours * 1e3:8.3f}ms {t_base * 1e3:8.3f}ms "
          f"{t_base / t_ours:6.2f}x")

    angles = np.radians(np.arange(360.0))

    def sweep_ours():
        for a in angles:
            ours(desc, float(a))

    def sweep_base():
        for a in angles:
            baseline_table(desc, float(a))

    ts_ours = _best(sweep_ours, repeat=3, number=1)
    ts_base = _best(sweep_base, repeat=3, number=1)
    print(f"{'360-angle sweep with modal table':<44} {ts_ours * 1e3:8.1f}ms {ts_base * 1e3:8.1f}ms "
          f"{ts_base / ts_ours:6.2f}x")
    ok1 = t_ours < 10e-3
    ok2 = ts_ours < 1.0
    print(f"targets: table < 10 ms: {'met' if ok1 else 'NOT met'}; "
          f"sweep < 1 s: {'met' if ok2 else 'NOT met'}")


if __name__ == "__main__":
    main()
