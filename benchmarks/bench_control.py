"""Benchmark: closed-loop analysis of the ETS-VI control modes.

Run: ``.venv/bin/python benchmarks/bench_control.py [--repeat 3]``

Times, per mode, (1) one full-plant discrete closed-loop assembly + eigenvalues
(:func:`flexctl.control.loop.loop_model`) and (2) the 81-plant robustness grid, against the
baseline of the same closed loop built from python-control blocks (``state_space`` ZOH plant,
static thruster map or the wheel-loop StateSpace, pitch-filter transfer functions as
StateSpace blocks, ``series`` + ``feedback``) followed by ``numpy.linalg.eigvals`` -- the way a
python-control user would do it. The spectral radii of both are checked equal first.
"""

from __future__ import annotations

import argparse
import math
import time
import warnings

import control
import numpy as np

from flexctl.control.controllers import design_mode
from flexctl.control.loop import (
    Perturbation,
    loop_model,
    perturbed_model,
    thruster_linearisation,
    wheel_loop_matrices,
)
from flexctl.sensors.pitch_filter import PitchFilterParams, pitch_filter_transfer
from flexctl.spacecraft import assemble, ets6_description, state_space


def baseline_radius(model, ctl) -> float:
    desc = model.description
    dt = ctl.dt
    if ctl.actuator == "thrusters":
        plant = state_space(model, inputs=("thrusters",), dt=dt)[:6, :]
        act = control.ss([], [], [], thruster_linearisation(desc), dt)
    else:
        plant = state_space(model, inputs=("torque",), dt=dt)[:6, :]
        act = control.ss(*wheel_loop_matrices(desc, dt), dt)
    pf = desc.pitch_filter
    tf = pitch_filter_transfer(PitchFilterParams(K1=pf.K1, K2=pf.K2, dt=dt))
    four = control.append(*(control.ss(t) for t in (tf.angle_from_angle, tf.angle_from_rate,
                                                     tf.rate_from_angle, tf.rate_from_rate)))
    split = control.ss([], [], [], np.array([[1.0, 0], [0, 1], [1, 0], [0, 1]]), dt)
    merge = control.ss([], [], [], np.array([[1.0, 1, 0, 0], [0, 0, 1, 1]]), dt)
    blocks = control.append(control.ss([], [], [], np.eye(4), dt), merge * four * split)
    perm = np.zeros((6, 6))
    for k, src in enumerate((0, 2, 3, 5, 1, 4)):
        perm[k, src] = 1.0
    sens = control.ss([], [], [], perm.T, dt) * blocks * control.ss([], [], [], perm, dt)
    closed = control.feedback(ctl.ss() * sens * plant * act, np.eye(3), sign=1)
    ev = np.linalg.eigvals(closed.A)
    ev = ev[np.abs(ev - 1.0) > 1e-9]
    return float(np.max(np.abs(ev)))


def ours_radius(model, ctl) -> float:
    ev = loop_model(model, ctl).eigenvalues()
    ev = ev[np.abs(ev - 1.0) > 1e-9]
    return float(np.max(np.abs(ev)))


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    desc = ets6_description()
    model = assemble(desc, math.pi)
    grid = [Perturbation(f, m, d, i) for f in (0.9, 1, 1.1) for m in (0.8, 1, 1.2)
            for d in (0.5, 1, 1.5) for i in (0.9, 1, 1.1)]
    print(f"{'mode':10s} {'what':22s} {'flexctl [s]':>12s} {'python-control [s]':>19s} "
          f"{'ratio':>7s}")
    for mode in ("lqg", "freqshape", "wheel"):
        bench_mode(mode, desc, model, grid, args.repeat)


def bench_mode(mode, desc, model, grid, repeat: int) -> None:
    ctl, _ = design_mode(mode, desc, None, analyse=False)
    r1, r2 = ours_radius(model, ctl), baseline_radius(model, ctl)
    assert abs(r1 - r2) < 1e-9, (mode, r1, r2)
    t_ours = best(lambda: ours_radius(model, ctl), repeat)
    t_base = best(lambda: baseline_radius(model, ctl), repeat)
    print(f"{mode:10s} {'one loop + eig':22s} {t_ours:12.4f} {t_base:19.4f} "
          f"{t_base / t_ours:7.2f}")

    def grid_ours() -> None:
        for p in grid:
            loop_model(model, ctl, perturbation=p).eigenvalues()

    def grid_base() -> None:
        # python-control has no thrust-scale input: time the 27 unit-thrust points, x3
        for p in grid:
            if p.thruster_force == 1.0:
                baseline_radius(perturbed_model(model, p), ctl)

    t_go = best(grid_ours, 1)
    t_gb = best(grid_base, 1) * 3.0
    print(f"{mode:10s} {'81-plant grid':22s} {t_go:12.3f} {t_gb:19.3f} {t_gb / t_go:7.2f}")
    print(f"{'':10s} spectral radius {r1:.6f} (both)")

if __name__ == "__main__":
    main()
