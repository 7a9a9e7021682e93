"""ETS-VI closed-loop simulation: scenario, controller interface and PD baseline, the closed loop
on :func:`flexctl.sim.simulate`, telemetry and plots (``flexctl.ets6.plot``, imported on demand).

>>> from flexctl.ets6 import Scenario, make_setup, make_controller, make_integrator
>>> from flexctl.ets6 import run_closed_loop, summary
>>> setup = make_setup(Scenario())
>>> ctl = make_controller("pd", setup)
>>> tel = run_closed_loop(setup, ctl, make_integrator("exact", setup.scenario))
"""

from __future__ import annotations

from flexctl.ets6.closed_loop import (
    INTEGRATORS,
    Ets6Setup,
    make_integrator,
    make_setup,
    run_closed_loop,
)
from flexctl.ets6.controller import Commands, Controller, Measurements, PDController
from flexctl.ets6.modes import MODES, make_controller
from flexctl.ets6.plant import Ets6Plant, build_plant
from flexctl.ets6.scenario import (
    CommandSchedule,
    Disturbance,
    Scenario,
    default_schedule,
    load_scenario,
    parse_scenario,
)
from flexctl.ets6.telemetry import Telemetry, summary

__all__ = [
    "INTEGRATORS",
    "MODES",
    "Commands",
    "CommandSchedule",
    "Controller",
    "Disturbance",
    "Ets6Plant",
    "Ets6Setup",
    "Measurements",
    "PDController",
    "Scenario",
    "Telemetry",
    "build_plant",
    "default_schedule",
    "load_scenario",
    "make_controller",
    "make_integrator",
    "make_setup",
    "parse_scenario",
    "run_closed_loop",
    "summary",
]
