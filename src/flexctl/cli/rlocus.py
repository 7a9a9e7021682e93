"""``flexctl rlocus EXPR``: the root locus of any transfer function, with its special points."""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

from flexctl.cli._common import add_common_flags, dump_json, ensure_out_dir, parse_float_list
from flexctl.errors import ParameterError

__all__ = ["register", "run", "summary"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``rlocus`` command."""
    p = sub.add_parser(
        "rlocus",
        help="root locus of a transfer function",
        description="Root locus of 1 + K L(s) = 0 for a transfer function given as text "
        "(e.g. \"(s+2)/(s*(s^2+2*s+5))\") or as --num/--den coefficient lists. Text or lists "
        "that start with '-' need '--' before EXPR or the '=' form: --num=-1,2.",
    )
    p.add_argument("expr", nargs="?", metavar="EXPR", help="transfer function of s, as text")
    p.add_argument("--num", help="numerator coefficients, highest power first: \"1,2\"")
    p.add_argument("--den", help="denominator coefficients, highest power first: \"1,2,5,0\"")
    p.add_argument("--negative", action="store_true", help="complementary locus (K <= 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", metavar="DIR", help="write rlocus.png and rlocus.json into DIR")
    add_common_flags(p)
    p.set_defaults(handler=run)


def _system(args: argparse.Namespace) -> tuple[list[float], list[float]]:
    from flexctl.expr import parse_transfer_function

    has_coeffs = args.num is not None or args.den is not None
    if args.expr is not None and has_coeffs:
        raise ParameterError("EXPR", args.expr, "give either EXPR or --num/--den, not both")
    if args.expr is not None:
        return parse_transfer_function(args.expr)
    if args.num is None or args.den is None:
        raise ParameterError("EXPR", None, "give a transfer function as EXPR or both --num and "
                             "--den", show_value=False)
    return parse_float_list("--num", args.num), parse_float_list("--den", args.den)


def _clean(z: complex, scale: float) -> list[float]:
    re = float(z.real) if abs(z.real) > 1e-13 * scale else 0.0
    im = float(z.imag) if abs(z.imag) > 1e-13 * scale else 0.0
    return [re, im]


def summary(data: Any) -> dict[str, Any]:
    """The JSON summary of a :class:`flexctl.rlocus.RootLocusData` (keys as in issue 2)."""
    feats = np.concatenate([data.open_loop_poles, data.open_loop_zeros])
    scale = max(1.0, float(np.max(np.abs(feats)))) if feats.size else 1.0

    def srt(v: Any) -> list[complex]:
        return sorted((complex(x) for x in v), key=lambda z: (round(z.real, 12), z.imag))

    asy = data.asymptotes
    return {
        "open_loop_poles": [_clean(z, scale) for z in srt(data.open_loop_poles)],
        "open_loop_zeros": [_clean(z, scale) for z in srt(data.open_loop_zeros)],
        "asymptotes": {
            "centroid": None if asy.centroid is None else float(asy.centroid),
            "angles_deg": [float(a) for a in asy.angles_deg],
        },
        "breakaway_points": [
            {"s": _clean(p.s, scale), "gain": float(p.gain)} for p in data.breakaway_points
        ],
        "imaginary_axis_crossings": [
            {"omega": float(c.omega), "gain": float(c.gain)} for c in data.crossings
        ],
        "departure_angles_deg": [
            {"pole": _clean(p, scale), "angle_deg": float(a)}
            for p, a in sorted(data.departure_angles_deg.items(), key=lambda t: t[0].imag)
        ],
        "arrival_angles_deg": [
            {"zero": _clean(z, scale), "angle_deg": float(a)}
            for z, a in sorted(data.arrival_angles_deg.items(), key=lambda t: t[0].imag)
        ],
    }


def _fmt(z: list[float]) -> str:
    re, im = z
    if im == 0:
        return f"{re:.6g}"
    return f"{re:.6g} {'+' if im > 0 else '-'} {abs(im):.6g}j"


def _print_text(s: dict[str, Any], negative: bool) -> None:
    print("root locus" + (" (complementary, K <= 0)" if negative else " (K >= 0)"))
    print("  open-loop poles:", ", ".join(_fmt(z) for z in s["open_loop_poles"]) or "none")
    print("  open-loop zeros:", ", ".join(_fmt(z) for z in s["open_loop_zeros"]) or "none")
    a = s["asymptotes"]
    if a["centroid"] is None:
        print("  asymptotes: none (every branch ends at a zero)")
    else:
        angs = ", ".join(f"{x:.6g}" for x in a["angles_deg"])
        print(f"  asymptotes: centroid {a['centroid']:.6g}, angles {angs} deg")
    for p in s["breakaway_points"]:
        print(f"  breakaway/break-in at s = {_fmt(p['s'])}, K = {p['gain']:.10g}")
    for c in s["imaginary_axis_crossings"]:
        print(f"  imaginary-axis crossing at w = {c['omega']:.10g} rad/s, K = {c['gain']:.10g}")
    for d in s["departure_angles_deg"]:
        print(f"  departure angle at {_fmt(d['pole'])}: {d['angle_deg']:.6g} deg")
    for d in s["arrival_angles_deg"]:
        print(f"  arrival angle at {_fmt(d['zero'])}: {d['angle_deg']:.6g} deg")


def run(args: argparse.Namespace) -> int:
    """Handler of ``flexctl rlocus``."""
    from flexctl.rlocus import root_locus_map

    num, den = _system(args)
    data = root_locus_map((num, den), negative=bool(args.negative))
    s = summary(data)
    if args.out:
        out = ensure_out_dir(args.out)
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from flexctl.rlocus.plot import root_locus_plot

        ax = root_locus_plot(data, title=args.expr or None)
        ax.figure.savefig(out / "rlocus.png", dpi=120, bbox_inches="tight")
        plt.close(ax.figure)
        (out / "rlocus.json").write_text(json.dumps(s, indent=2, allow_nan=False) + "\n")
    if args.json:
        dump_json(s)
    else:
        _print_text(s, bool(args.negative))
        if args.out:
            print(f"  wrote {args.out}/rlocus.png and {args.out}/rlocus.json")
    return 0
