"""``flexctl campaign ...``: Monte Carlo and parameter campaigns.

* ``flexctl campaign example NAME`` prints a ready-to-run spec;
* ``flexctl campaign run SPEC [--runs N] [--out DIR] [--scheduler URL] [--workers N] [--resume]``;
* ``flexctl campaign replay DIR RUN_ID`` re-runs one run alone and checks it is bit-identical;
* ``flexctl campaign report DIR`` prints the statistics and writes ``DIR/report/index.html``.
"""

from __future__ import annotations

import argparse
import sys

from flexctl.campaign.examples import EXAMPLES, example_text
from flexctl.cli._common import add_common_flags, dump_json
from flexctl.errors import ParameterError

__all__ = ["register"]


def _example(args: argparse.Namespace) -> int:
    sys.stdout.write(example_text(args.name))
    return 0


def _run(args: argparse.Namespace) -> int:
    from flexctl.campaign.execution import run_campaign
    from flexctl.campaign.spec import load_spec

    spec, text = load_spec(args.spec)
    if args.runs is not None:
        spec = spec.with_runs(args.runs)
    if args.workers < 1:
        raise ParameterError("--workers", args.workers, "must be >= 1")
    if args.scheduler is not None and not args.scheduler.startswith(("tcp://", "tls://")):
        raise ParameterError("--scheduler", args.scheduler, "must look like tcp://HOST:PORT")
    out = args.out if args.out is not None else f"campaign-{spec.name}"
    result = run_campaign(
        spec,
        text,
        out,
        scheduler=args.scheduler,
        workers=args.workers,
        resume=args.resume,
        progress=not args.quiet,
    )
    print(
        f"{result.directory}: {result.runs_total} runs "
        f"({result.runs_executed} executed now) in {result.elapsed_s:.2f} s"
    )
    return 0


def _replay(args: argparse.Namespace) -> int:
    from flexctl.campaign.execution import replay_run

    res = replay_run(args.dir, args.run_id)
    if args.json:
        dump_json(
            {
                "run_id": res.run_id,
                "identical": res.identical,
                "differences": list(res.differences),
                "replayed_in": res.replayed_in,
                "alone_max_abs_diff": res.alone_max_abs_diff,
                "replayed": res.replayed,
            }
        )
    elif res.identical and res.replayed_in == "alone":
        print(f"run {res.run_id}: replayed alone, bit-identical to the stored row")
    elif res.identical:
        print(
            f"run {res.run_id}: replayed in its chunk (same batch), bit-identical to the stored "
            f"row; alone, metrics differ by at most {res.alone_max_abs_diff:.3g} (batch rounding)"
        )
    else:
        print(f"run {res.run_id}: replay DIFFERS from the stored row:")
        for line in res.differences:
            print(f"  {line}")
    return 0 if res.identical else 1


def _report(args: argparse.Namespace) -> int:
    import pandas as pd

    from flexctl.campaign.report import summarize, write_html_report

    summary = summarize(args.dir)
    spec = summary.spec
    print(f"campaign {spec.name} ({spec.kind}): {summary.runs_done} of {spec.runs} runs")
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(summary.table().to_string(index=False, float_format=lambda x: f"{x:.6g}"))
    for r in summary.requirements:
        q = r.requirement
        bounds = [
            f">= {q.min:g}" if q.min is not None else "",
            f"<= {q.max:g}" if q.max is not None else "",
        ]
        rule = " and ".join(b for b in bounds if b) or "true"
        print(f"requirement {q.metric} {rule}: {r.n_pass} pass, {r.n_fail} fail")
    if spec.requirements:
        print(f"{summary.n_all_pass} of {summary.runs_done} runs pass every requirement")
    if not args.no_html:
        path = write_html_report(args.dir, args.out)
        print(f"report: {path}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``campaign`` command group."""
    group = sub.add_parser("campaign", help="Monte Carlo and parameter campaigns (Dask)")
    cmds = group.add_subparsers(dest="command", metavar="COMMAND")
    cmds.required = True

    p = cmds.add_parser("example", help="print a ready-to-run campaign spec")
    p.add_argument("name", choices=EXAMPLES, help="which example")
    add_common_flags(p)
    p.set_defaults(handler=_example)

    p = cmds.add_parser("run", help="run (or resume) a campaign")
    p.add_argument("spec", help="campaign spec (TOML)")
    p.add_argument("--runs", type=int, default=None, help="override the number of runs")
    p.add_argument("--out", default=None, help="campaign folder (default campaign-<name>)")
    p.add_argument(
        "--scheduler",
        default=None,
        help="existing Dask scheduler, tcp://HOST:8786 (default: an embedded LocalCluster)",
    )
    p.add_argument("--workers", type=int, default=2, help="embedded cluster workers (default 2)")
    p.add_argument("--resume", action="store_true", help="continue the campaign in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_common_flags(p)
    p.set_defaults(handler=_run)

    p = cmds.add_parser("replay", help="re-run one run alone; check it is bit-identical")
    p.add_argument("dir", help="campaign folder")
    p.add_argument("run_id", type=int, help="run id")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    add_common_flags(p)
    p.set_defaults(handler=_replay)

    p = cmds.add_parser("report", help="statistics, requirements and an HTML report")
    p.add_argument("dir", help="campaign folder")
    p.add_argument("--out", default=None, help="report folder (default DIR/report)")
    p.add_argument("--no-html", action="store_true", help="print the statistics only")
    add_common_flags(p)
    p.set_defaults(handler=_report)
