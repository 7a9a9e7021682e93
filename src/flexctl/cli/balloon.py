"""``flexctl balloon ...``: the balloon-borne telescope elevation loop."""

from __future__ import annotations

import argparse

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``balloon`` command group."""
    group = sub.add_parser("balloon", help="balloon-borne telescope elevation control")
    cmds = group.add_subparsers(dest="command", metavar="COMMAND")
    cmds.required = True
