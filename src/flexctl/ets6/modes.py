"""Controller modes for ``flexctl ets6 simulate --mode NAME``: a registry of explicit factories.

Each entry maps a mode name to a function ``factory(setup, dtype) -> Controller`` building the
controller for a validated :class:`flexctl.ets6.closed_loop.Ets6Setup` (the model at the initial
paddle angle is ``setup.plant0.model``). The control-design issue adds its modes (``lqg``,
``freqshape``, ``wheel``) by adding entries to :data:`MODES` here.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from flexctl.errors import ParameterError
from flexctl.ets6.closed_loop import Ets6Setup
from flexctl.ets6.controller import Controller, PDController

__all__ = ["MODES", "make_controller", "pd_thrusters", "pd_wheels"]


def pd_thrusters(setup: Ets6Setup, dtype: Any = np.float64) -> Controller:
    """PD baseline on the thrusters: rigid-body gains at 0.04 rad/s, damping 0.7, per axis."""
    inertia = np.diag(setup.plant0.model.inertia)
    return PDController.from_bandwidth(inertia, 0.04, 0.7, actuator="thrusters", dtype=dtype)


def pd_wheels(setup: Ets6Setup, dtype: Any = np.float64) -> Controller:
    """PD baseline on the reaction wheels (same gains as :func:`pd_thrusters`)."""
    inertia = np.diag(setup.plant0.model.inertia)
    return PDController.from_bandwidth(inertia, 0.04, 0.7, actuator="wheels", dtype=dtype)


def _control_mode(name: str) -> Callable[..., Controller]:
    """Factory of a :mod:`flexctl.control` mode (imported on use: it imports this package)."""

    def make(setup: Ets6Setup, dtype: Any = np.float64) -> Controller:
        from flexctl.control.controllers import MODE_FACTORIES

        return MODE_FACTORIES[name](setup, dtype)

    return make


MODES: dict[str, Callable[..., Controller]] = {
    "pd": pd_thrusters,
    "pd-wheel": pd_wheels,
    "lqg": _control_mode("lqg"),
    "freqshape": _control_mode("freqshape"),
    "wheel": _control_mode("wheel"),
}


def make_controller(mode: str, setup: Ets6Setup, dtype: Any = np.float64) -> Controller:
    """Build the controller registered as ``mode``."""
    factory = MODES.get(mode)
    if factory is None:
        raise ParameterError("--mode", mode, "must be one of " + ", ".join(sorted(MODES)))
    return factory(setup, dtype)
