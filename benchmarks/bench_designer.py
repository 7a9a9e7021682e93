# ruff: noqa: E402  (BLAS threads are pinned before NumPy is imported)
"""Benchmark: the designer's server-side update after an edit, for loops up to order 20.

Run: ``.venv/bin/python benchmarks/bench_designer.py [--repeats 10]``

For each loop and each kind of edit it times
* ours: ``update`` (validation included) + ``compute_views`` (locus, closed-loop poles, step,
  Bode of output/input and error/input, margins) + ``push_views`` into Bokeh data sources
  attached to a Bokeh Document (what the server does before it sends the patch to the browser);
* baseline: python-control for the same edit: ``control.root_locus_map`` + ``control.feedback``
  + ``control.step_response`` + ``control.frequency_response`` (output/input and error/input) +
  ``control.stability_margins``, on the same time and frequency grids.

Edits: "gain" (slider move: the locus is reused, only poles, step and Bode change) and "move
zero" (a compensator zero dragged to a new place each repeat: everything is recomputed, no cache
hit). The robustness overlay (5 coarse loci) is computed after the main views are sent and is
timed separately. Target: main update < 100 ms for order <= 20.

BLAS is pinned to one thread (before NumPy loads) for ours and the baseline alike: the matrices
are at most 21 x 21 and a multi-threaded OpenBLAS is much slower on a shared machine (the same
setting is recommended for the server: ``OPENBLAS_NUM_THREADS=1 flexctl designer``).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import dataclasses
import statistics
import time

import control
import numpy as np
from bokeh.document import Document
from bokeh.models import Column

from flexctl.designer.app import make_sources, push_views
from flexctl.designer.plant import LoopSpec, loop_spec_from_name
from flexctl.designer.state import (
    MoveRoot,
    SetGain,
    SetRobustness,
    initial_state,
    open_loop,
    update,
)
from flexctl.designer.views import compute_overlay, compute_views


def flexible_loop(order: int) -> LoopSpec:
    """Rigid double integrator + lightly damped collocated modes (plant of order ``order``)."""
    n_modes = (order - 2) // 2
    w = np.geomspace(0.8, 12.0, n_modes)
    poles = [0.0, 0.0]
    zeros = []
    for i, wi in enumerate(w):
        zeta = 0.005 + 0.002 * i
        poles += [wi * complex(-zeta, np.sqrt(1 - zeta**2))]
        poles += [np.conj(poles[-1])]
        wz = wi * 0.93
        zeros += [wz * complex(-zeta, np.sqrt(1 - zeta**2))]
        zeros += [np.conj(zeros[-1])]
    num = np.real(np.poly(zeros))
    den = np.real(np.poly(poles))
    return LoopSpec(kind="coefficients", num=tuple(num), den=tuple(den))


def cases() -> list[tuple[str, object]]:
    out = []
    bal = initial_state(LoopSpec(kind="balloon"))  # full double pendulum + K1/K2/K3 compensator
    out.append(("balloon simplified", bal))
    full = initial_state(LoopSpec(kind="balloon", form="full"))  # double pendulum
    out.append(("balloon full", full))
    pitch = initial_state(loop_spec_from_name("ets6-pitch"))  # reduced model + PD
    out.append(("ETS-VI pitch", pitch))
    flex = initial_state(flexible_loop(18))
    flex = dataclasses.replace(flex, gain=0.05, zeros=(-0.2 + 0j,), poles=(-0.3 + 0.4j,))
    flex = update(flex, SetGain(0.05))
    out.append(("flexible 18 + C", flex))
    return out


def order(state) -> int:  # noqa: ANN001
    return len(open_loop(state)[1]) - 1


def ours(state, edit, sources) -> tuple[float, float, float]:  # noqa: ANN001
    """(wall time, CPU time, wall time of the locus engine alone) of one edit."""
    from flexctl.designer import _analysis

    t_locus = 0.0
    if isinstance(edit, MoveRoot):  # the engine alone on the edited loop
        num, den = open_loop(update(state, edit))
        t0 = time.perf_counter()
        _analysis.root_locus_map(
            (np.asarray(num), np.asarray(den)), max_rel_step=_analysis.DISPLAY_STEP
        )
        t_locus = time.perf_counter() - t0
    _analysis._locus_data.cache_clear()  # no cache hit for the edited loop ...
    compute_views(state, overlay=False)  # ... but the page's current views are cached
    t0, c0 = time.perf_counter(), time.process_time()
    new = update(state, edit)
    v = compute_views(new, overlay=False)
    push_views(sources, v)
    return time.perf_counter() - t0, time.process_time() - c0, t_locus


def page(state, edits_: list) -> list[float]:  # noqa: ANN001
    """Wall time of ``DesignerApp.apply`` (sources, read-outs, widgets; overlay off)."""
    from flexctl.designer import _analysis
    from flexctl.designer.app import DesignerApp
    from flexctl.designer.state import Robustness

    app = DesignerApp(state.loop)
    base = dataclasses.replace(state, robustness=Robustness(), revision=app.state.revision + 1)
    out = []
    for e in edits_:
        app._set_state(base)
        if isinstance(e, MoveRoot):
            _analysis._locus_data.cache_clear()
            app._set_state(dataclasses.replace(base, revision=base.revision + 1))
        t0 = time.perf_counter()
        app.apply(e)
        out.append(time.perf_counter() - t0)
        assert app.state.error is None, app.state.error
    return out


def baseline(state, edit) -> float:  # noqa: ANN001
    new = update(state, edit)
    v = compute_views(new, overlay=False)  # only for the grids, outside the timing
    num, den = open_loop(new)
    t, w = v.t, v.w
    t0 = time.perf_counter()
    loop = new.gain * control.tf(list(num), list(den))
    control.root_locus_map(control.tf(list(num), list(den)))
    cl = control.feedback(loop, 1)
    control.step_response(cl, T=t)
    control.frequency_response(cl, w)
    control.frequency_response(control.feedback(1, loop), w)
    control.stability_margins(loop)
    return time.perf_counter() - t0


def edits(state, kind: str, repeats: int) -> list:  # noqa: ANN001
    if kind == "gain":
        return [SetGain(state.gain * (1.0 + 0.01 * (i + 1))) for i in range(repeats)]
    z = state.zeros[0]
    return [MoveRoot("zero", 0, complex(z.real * (1.0 + 0.013 * (i + 1)), z.imag * 1.01))
            for i in range(repeats)]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=10)
    args = ap.parse_args()
    doc = Document()
    sources = make_sources()
    doc.add_root(Column(children=[]))
    for src in sources.values():
        doc.add_root(src)
    print(f"{'loop (order)':22s} {'edit':10s} {'ours ms':>8s} {'(cpu)':>7s} {'locus':>6s} "
          f"{'page':>6s} {'python-control ms':>18s} {'ratio':>6s} {'overlay ms':>11s}")
    worst = 0.0
    for name, state in cases():
        n = order(state)
        for kind in ("gain", "move zero"):
            es = edits(state, kind, args.repeats)
            compute_views(state, overlay=False)  # warm the nominal locus (as the page has it)
            runs = [ours(state, e, sources) for e in es]
            ours_t = [r[0] for r in runs]
            cpu_t = [r[1] for r in runs]
            loc_t = [r[2] for r in runs]
            base_t = [baseline(state, e) for e in es]
            page_t = page(state, es)
            rob = update(update(state, es[-1]), SetRobustness(
                "swing_frequency" if state.loop.kind == "balloon" else "frequency_scale", 0.2, 5))
            t0 = time.perf_counter()
            compute_overlay(rob)
            t_ov = time.perf_counter() - t0
            mo, mb = statistics.median(ours_t), statistics.median(base_t)
            worst = max(worst, max(ours_t))
            print(f"{name:22s} {kind:10s} {1e3 * mo:8.1f} {1e3 * statistics.median(cpu_t):7.1f} "
                  f"{1e3 * statistics.median(loc_t):6.1f} {1e3 * statistics.median(page_t):6.1f} "
                  f"{1e3 * mb:18.1f} {mb / mo:6.2f} "
                  f"{1e3 * t_ov:11.1f}  (order {n}, max {1e3 * max(ours_t):.1f} ms)")
    print(f"slowest main update (wall): {1e3 * worst:.1f} ms (target < 100 ms)")
    print("medians over the repeats; 'locus' = the root-locus engine alone within 'ours' (0 for "
          "gain edits: the locus is reused); cpu = process time of ours; page = the same edit "
          "through DesignerApp.apply (sources + HTML read-outs + widgets, overlay off).")
    print("ratio = python-control time / ours (> 1: ours faster); python-control's locus has no "
          "special points and no at(s); ours includes the Bokeh source update.")


if __name__ == "__main__":
    main()
