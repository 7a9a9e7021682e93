"""``flexctl ets6 design`` and ``flexctl ets6 compare``: the ETS-VI control modes.

``design --mode lqg|freqshape|wheel [--out DIR] [--json]`` runs the design, writes
``<mode>_record.json`` and the figures (``<mode>_locus.png``, ``<mode>_bode.png``) into ``--out``
and prints the requirement results (or the record as JSON).

``compare [--duration S] [--out DIR]`` runs the three modes (scenario run, impulse runs) and
writes the comparison table as ``compare.csv`` and ``compare.html``; ``--extras`` adds
``precision.csv`` (float32 vs float64 controller arithmetic) and ``gamma_sweep.csv`` (stability
and 300 s step performance every 30 deg of paddle angle, controller designed at 180 deg).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from flexctl._validate import positive
from flexctl.cli._common import add_common_flags, dump_json, ensure_out_dir

__all__ = ["register"]

_MODES = ("lqg", "freqshape", "wheel")


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``design`` and ``compare`` to the ``ets6`` group."""
    p = commands.add_parser("design", help="design an ETS-VI control mode and its record")
    add_common_flags(p)
    p.add_argument("--mode", required=True, choices=_MODES)
    p.add_argument("--out", default="out/ets6-design", help="output folder")
    p.add_argument("--json", action="store_true", help="print the record as JSON")
    p.add_argument("--no-loci", action="store_true", help="skip root loci and Bode data")
    p.set_defaults(handler=_design)
    c = commands.add_parser("compare", help="compare the three ETS-VI control modes")
    add_common_flags(c)
    c.add_argument("--duration", type=float, default=2500.0, help="scenario length [s]")
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--out", default="out/ets6-compare", help="output folder")
    c.add_argument("--json", action="store_true", help="print the table as JSON")
    c.add_argument("--extras", action="store_true",
                   help="also float32 vs float64 runs (precision.csv) and a paddle-angle sweep "
                        "every 30 deg with 300 s runs (gamma_sweep.csv)")
    c.set_defaults(handler=_compare)


def _design(args: argparse.Namespace) -> int:
    from flexctl.control.controllers import design_mode
    from flexctl.spacecraft import ets6_description

    out = ensure_out_dir(args.out)
    _, rec = design_mode(args.mode, ets6_description(), None, loci=not args.no_loci)
    d = rec.as_dict()
    files = [out / f"{args.mode}_record.json"]
    files[0].write_text(json.dumps(d, indent=1) + "\n", encoding="utf-8")
    from flexctl.control.plot import save_record_figures

    files += save_record_figures(rec, out)
    if args.json:
        d["files"] = [str(f) for f in files]
        dump_json(d)
        return 0
    rob = rec.robustness
    print(f"ETS-VI {args.mode}: controller order {rec.controller.n_states}, "
          f"{rec.controller.actuator}")
    print(f"  nominal spectral radius {rec.spectral_radius:.6f} "
          f"(< {rec.requirements.max_radius}: {rec.stable}; {rec.conserved} conserved at z = 1)")
    if rob is not None:
        print(f"  robustness grid: worst radius {rob.worst_radius:.6f} at {rob.worst.as_dict()}, "
              f"{rob.stable_fraction * 100:.1f} % of {len(rob.points)} plants stable")
    for ax, m in rec.margins.items():
        print(f"  {ax:5s}: GM {m.gain_margin:.2f} ({m.gain_margin_db:.1f} dB) at "
              f"{m.gain_margin_omega:.3f} rad/s, PM {m.phase_margin_deg:.1f} deg at "
              f"{m.phase_margin_omega:.4f} rad/s")
    if rec.pwm_radius:
        worst = max(r for _, r in rec.pwm_radius)
        print(f"  PWM describing-function gains {rec.requirements.pwm_gain_range}: "
              f"worst radius {worst:.6f}")
    print(f"  wrote {len(files)} files to {out}")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from flexctl.control.evaluate import compare_modes

    d = positive("--duration", args.duration)
    out = ensure_out_dir(args.out)
    table = compare_modes(duration_s=d, seed=args.seed)
    table.to_csv(out / "compare.csv", index=False)
    (out / "compare.html").write_text(table.to_html(index=False, float_format=lambda x: f"{x:.4g}"),
                                      encoding="utf-8")
    if args.extras:
        _extras(out, d, args.seed)
    if args.json:
        dump_json(table.to_dict(orient="records"))
    else:
        print(table.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
        print(f"wrote compare.csv, compare.html to {out}")
    return 0


def _extras(out: Path, duration_s: float, seed: int) -> None:
    import pandas as pd

    from flexctl.control.evaluate import gamma_sweep, precision_comparison

    prec = [dict(mode=m, **precision_comparison(m, duration_s=duration_s, seed=seed))
            for m in _MODES]
    pd.DataFrame(prec).to_csv(out / "precision.csv", index=False)
    rows = []
    for m in _MODES:
        for r in gamma_sweep(m, list(range(0, 360, 30)), performance_s=300.0, seed=seed):
            flat = {"mode": m, "gamma_deg": r["gamma_deg"],
                    "spectral_radius": r["spectral_radius"]}
            for i, ax in enumerate(("roll", "pitch", "yaw")):
                flat[f"{ax}_settling_time_s"] = r["step_metrics"][ax]["settling_time_s"]
                flat[f"{ax}_overshoot_pct"] = r["step_metrics"][ax]["overshoot_pct"]
                flat[f"{ax}_max_abs_error_deg"] = r["max_abs_error_deg"][i]
            rows.append(flat)
    pd.DataFrame(rows).to_csv(out / "gamma_sweep.csv", index=False)
