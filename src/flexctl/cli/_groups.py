"""The list of command groups. Each entry is a module's ``register(subparsers)`` function.

To add a command group, write ``flexctl/cli/<group>.py`` with a ``register`` function and add it
here. ``flexctl ets6 ...`` is split over several modules; ``flexctl/cli/ets6.py`` gathers them.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

from flexctl.cli import balloon, ets6
from flexctl.cli import campaign as campaign_cli
from flexctl.cli import designer as designer_cli
from flexctl.cli import rlocus as rlocus_cli

REGISTRARS: list[Callable[[argparse._SubParsersAction], None]] = [
    balloon.register,
    ets6.register,
    campaign_cli.register,
    rlocus_cli.register,
    designer_cli.register,
]
