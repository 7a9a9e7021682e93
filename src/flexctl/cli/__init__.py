"""Command-line interface: ``flexctl <group> <command> ...``.

Each command group lives in its own module with a ``register(subparsers)`` function that adds its
sub-commands; every command handler takes the parsed ``argparse.Namespace`` and returns an exit
code. Any :class:`flexctl.errors.FlexctlError` becomes a single line on standard error and exit
code 2; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from flexctl import __version__
from flexctl.cli import _groups
from flexctl.errors import FlexctlError

__all__ = ["main", "build_parser"]


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line (plus exit code 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """Build the full ``flexctl`` argument parser."""
    parser = _Parser(
        prog="flexctl",
        description="Attitude-control design and simulation for flexible and suspended platforms.",
    )
    parser.add_argument("--version", action="version", version=f"flexctl {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="group", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for register in _groups.REGISTRARS:
        register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI and return its exit code."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(args_list)
    debug = bool(getattr(args, "debug", False)) or "--debug" in args_list
    try:
        return int(args.handler(args) or 0)
    except FlexctlError as exc:
        if debug:
            raise
        print(f"flexctl: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("flexctl: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
