"""``flexctl ets6 ...``: the ETS-VI flexible satellite.

The group's commands are spread over several modules (model, simulation, control design); each
has a ``register(commands)`` that adds its sub-commands to the group. Add new ones to
``_COMMAND_MODULES``.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

from flexctl.cli import ets6_control, ets6_model, ets6_sim

__all__ = ["register"]

_COMMAND_MODULES: list[Callable[[argparse._SubParsersAction], None]] = [
    ets6_model.register,
    ets6_sim.register,
    ets6_control.register,
]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``ets6`` command group."""
    group = sub.add_parser("ets6", help="ETS-VI flexible satellite: model, simulation, control")
    cmds = group.add_subparsers(dest="command", metavar="COMMAND")
    cmds.required = True
    for reg in _COMMAND_MODULES:
        reg(cmds)
