"""Deterministic cost of a root locus: instructions per locus under valgrind (callgrind).

Run: ``.venv/bin/python benchmarks/rlocus_instructions.py`` (needs ``valgrind``; about 2.5 minutes
per row). CPU times on a shared machine drift by +-15 % between runs; instruction counts do not,
so this is how small changes (and the ``SYMMETRIC_MIN_ORDER`` choice) are compared.

For each system and each engine variant (``symmetric=False`` / ``True``), two processes run
under callgrind: one computes 1 locus after a warm-up locus, the other 4; the difference of their
instruction totals over 3 is the cost of one locus without imports or first-call costs.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent

CHILD = """
import sys
sys.path.insert(0, {here!r})
import bench_rlocus as B
from flexctl.rlocus import root_locus_map
s = getattr(B, {system!r})()
root_locus_map(s, symmetric={sym})
for _ in range({count}):
    root_locus_map(s, symmetric={sym})
"""


def instructions(system: str, sym: bool, count: int) -> int:
    """Total instructions of a child process computing ``count`` loci after a warm-up."""
    code = CHILD.format(here=str(HERE), system=system, sym=sym, count=count)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "cg.out"
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
        res = subprocess.run(
            ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable,
             "-c", code],
            capture_output=True, text=True, env=env, check=True,
        )
    m = re.search(r"Collected : (\d+)", res.stderr)
    if m is None:
        raise RuntimeError(f"no instruction count in valgrind output:\n{res.stderr[-2000:]}")
    return int(m.group(1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--systems", nargs="+",
                    default=["flexible_10th", "satellite_pitch", "flexible_20th"],
                    help="system builders of bench_rlocus.py")
    args = ap.parse_args()
    if shutil.which("valgrind") is None:
        print("valgrind is not installed (apt-get install valgrind); nothing measured")
        return
    print(f"{'system':18s} | {'full M':>8s} {'symmetric M':>12s} {'sym/full':>8s}")
    for system in args.systems:
        per = {}
        for sym in (False, True):
            per[sym] = (instructions(system, sym, 4) - instructions(system, sym, 1)) / 3
        print(f"{system:18s} | {per[False] / 1e6:8.1f} {per[True] / 1e6:12.1f} "
              f"{per[True] / per[False]:8.2f}")
    print("M = million instructions per locus: (4 loci - 1 locus, each after a warm-up) / 3")


if __name__ == "__main__":
    main()
