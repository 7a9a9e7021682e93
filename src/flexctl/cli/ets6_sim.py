"""``flexctl ets6 simulate``: the ETS-VI closed-loop simulation.

Writes into ``--out``: ``telemetry.parquet`` (or ``.csv`` with ``--csv``), the four figures
(``attitude.png``, ``rates.png``, ``torque.png``, ``actuators.png``) and ``summary.json``.
``--json`` prints the summary on standard output. Every input (scenario file, model file, mode,
integrator) is validated before the simulation starts.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import numpy as np

from flexctl._validate import positive
from flexctl.cli._common import add_common_flags, dump_json, ensure_out_dir
from flexctl.errors import ParameterError

__all__ = ["register"]


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``simulate`` to the ``ets6`` command group."""
    from flexctl.ets6.closed_loop import INTEGRATORS
    from flexctl.ets6.modes import MODES

    p = commands.add_parser("simulate", help="closed-loop simulation of the ETS-VI (2500 s)")
    add_common_flags(p)
    p.add_argument("--mode", default="pd", choices=sorted(MODES), help="controller (default pd)")
    p.add_argument("--integrator", default="exact", choices=INTEGRATORS,
                   help="exact (ZOH, event-driven), rk-gill (2 ms, the source's) or adaptive")
    p.add_argument("--duration", type=float, default=None, help="run length [s] (default 2500)")
    p.add_argument("--seed", type=int, default=None, help="seed of the run")
    p.add_argument("--scenario", default=None, help="scenario TOML file")
    p.add_argument("--float32", action="store_true", help="controller arithmetic in float32")
    p.add_argument("--csv", action="store_true", help="write telemetry as CSV, not Parquet")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--out", default="out/ets6", help="output folder (default out/ets6)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from flexctl.ets6.closed_loop import make_integrator, make_setup, run_closed_loop
    from flexctl.ets6.modes import make_controller
    from flexctl.ets6.scenario import Scenario, load_scenario
    from flexctl.ets6.telemetry import summary

    scenario = load_scenario(args.scenario) if args.scenario else Scenario()
    changes: dict[str, Any] = {}
    if args.duration is not None:
        d = positive("--duration", args.duration)
        changes["duration_s"] = d
        if not args.scenario:
            from flexctl.ets6.scenario import default_schedule

            changes["commands"] = default_schedule(d)
    if args.seed is not None:
        if args.seed < 0:
            raise ParameterError("--seed", args.seed, "must be >= 0")
        changes["seed"] = args.seed
    if changes:
        scenario = scenario.replace(**changes)
    setup = make_setup(scenario)
    controller = make_controller(args.mode, setup, np.float32 if args.float32 else np.float64)
    integrator = make_integrator(args.integrator, scenario)
    out = ensure_out_dir(args.out)

    bar: Any = None
    progress = None
    if scenario.n_cycles >= 2000 and sys.stderr.isatty() or args.integrator == "adaptive":
        from tqdm import tqdm

        bar = tqdm(total=scenario.n_cycles, unit="cycle", file=sys.stderr, leave=False,
                   mininterval=0.5)

        def progress(done: int, total: int) -> None:
            bar.n = done
            if done == total or done % 200 == 0:
                bar.refresh()

    t0 = time.perf_counter()
    tel = run_closed_loop(setup, controller, integrator, progress=progress)
    wall = time.perf_counter() - t0
    if bar is not None:
        bar.close()
    summ: dict[str, Any] = {"wall_time_s": wall}
    summ.update(summary(tel, count_s=setup.pwm.count_s))
    summ.update({"mode": args.mode, "integrator": args.integrator, "seed": scenario.seed,
                 "real_time_factor": summ["sim_time_s"] / wall if wall > 0 else None})
    from flexctl.control.evaluate import simulate_extras

    summ.update(simulate_extras(args.mode, setup, tel.frame(0)))
    fmt = "csv" if args.csv else "parquet"
    tel_path = tel.write(out / f"telemetry.{fmt}", fmt=fmt)
    files = [str(tel_path)]
    if not args.no_plots:
        from flexctl.ets6.plot import save_all

        uses_wheels = args.mode.endswith("wheel") or args.mode == "wheel"
        files += [str(p) for p in save_all(tel.frame(0), out, wheels=uses_wheels)]
    summ["files"] = files
    (out / "summary.json").write_text(json.dumps(summ, indent=2) + "\n", encoding="utf-8")
    if args.json:
        dump_json(summ)
    else:
        att = ", ".join(f"{a:+.4f}" for a in summ["final_attitude_deg"])
        settled = summ["max_abs_attitude_error_settled_deg"]
        err = "n/a (no sample 150 s after a command change)" if not summ[
            "settled_samples"] else ", ".join(f"{a:.4f}" for a in settled)
        print(f"ETS-VI {args.mode} / {args.integrator}: {summ['sim_time_s']:.0f} s simulated in "
              f"{wall:.2f} s ({summ['real_time_factor']:.0f}x real time)")
        print(f"  final attitude [deg]: {att}")
        print(f"  max |error| after settling [deg]: {err}")
        print(f"  thruster on-time: {summ['thruster_on_time_s']:.2f} s; max wheel speed "
              f"{summ['max_wheel_speed_rpm']:.1f} rpm")
        print(f"  wrote {len(files)} files + summary.json to {out}")
    return 0
