"""Balloon loops: step responses from roots and residues (flexctl.lti.responses) against
python-control's control.step_response, same systems and time grid, in one process.

Run: .venv/bin/python benchmarks/bench_balloon.py
Accuracy reference: a high-accuracy matrix-exponential evaluation (scipy.linalg.expm at each
time of the augmented [[A, B], [0, 0]] matrix of the interconnected Lagrange state space).
"""

from __future__ import annotations

import time
import warnings

import control
import numpy as np
import scipy.linalg

from flexctl.balloon import Compensator, model, preset
from flexctl.balloon.params import DEFAULT_COMPENSATORS
from flexctl.lti.responses import step_response


def _best_pair(fa, fb, repeat: int = 40) -> tuple[float, float]:  # noqa: ANN001
    """Best-of-``repeat`` times of two callables, measured alternately (load-fair)."""
    ba = bb = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fa()
        t1 = time.perf_counter()
        fb()
        t2 = time.perf_counter()
        ba, bb = min(ba, t1 - t0), min(bb, t2 - t1)
    return ba, bb


def _reference(ss: control.StateSpace, t: np.ndarray) -> np.ndarray:
    A, B = np.asarray(ss.A), np.asarray(ss.B)
    C = np.asarray(ss.C)[ss.noutputs - 2 : ss.noutputs - 1]
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A
    M[:n, n:] = B
    return np.array([float((C @ scipy.linalg.expm(tk * M)[:n, n])[0]) for tk in t])


def main() -> None:
    p = preset("30cm")
    comp = Compensator(*DEFAULT_COMPENSATORS["30cm"])
    t = np.linspace(0.0, 20.0, 2001)
    cases = [
        ("simplified K_c=1", 1.0, None, "simplified"),
        ("simplified K_c=5 compensated", 5.0, comp, "simplified"),
        ("full K_c=1", 1.0, None, "full"),
        ("full K_c=5 compensated", 5.0, comp, "full"),
    ]
    print(f"step response, {t.size} samples over 0..20 s; time = best of 40, measured alternately")
    hdr = (
        f"{'system':30s} {'ours ms':>9s} {'python-control ms':>18s} {'speed-up':>9s} "
        f"{'ours max err':>13s} {'p-c max err':>12s}"
    )
    print(hdr)
    for name, kc, c, form in cases:
        tf = model.closed_loop(p, kc, c, form)  # type: ignore[arg-type]
        ss = model.closed_loop_state_space(p, kc, c, form)  # type: ignore[arg-type]
        ref = _reference(ss, t)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t_ours, t_pc = _best_pair(
                lambda tf=tf: step_response(tf, t), lambda tf=tf: control.step_response(tf, t)
            )
            y_ours = step_response(tf, t).y
            y_pc = np.asarray(control.step_response(tf, t).outputs)
        scale = float(np.max(np.abs(ref)))
        e_ours = float(np.max(np.abs(y_ours - ref))) / scale
        e_pc = float(np.max(np.abs(y_pc - ref))) / scale
        print(
            f"{name:30s} {1e3 * t_ours:9.3f} {1e3 * t_pc:18.3f} {t_pc / t_ours:9.1f} "
            f"{e_ours:13.2e} {e_pc:12.2e}"
        )


if __name__ == "__main__":
    main()
