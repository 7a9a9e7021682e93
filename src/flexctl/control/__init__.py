"""ETS-VI control modes: LQG, frequency-shaped LQ and LAC/HAC wheel mode, with design records.

>>> from flexctl.control import lqg, Requirements
>>> from flexctl.spacecraft import ets6_description
>>> ctl, rec = lqg.design(ets6_description(), Requirements(), loci=False)  # doctest: +SKIP
>>> rec.stable, rec.spectral_radius                                          # doctest: +SKIP

Modules: :mod:`~flexctl.control.requirements`, :mod:`~flexctl.control.loop` (linear discrete
loop with the full plant), :mod:`~flexctl.control.observer` (design models, observer-based
controllers with the one-period delay), :mod:`~flexctl.control.lqg`,
:mod:`~flexctl.control.freqshape`, :mod:`~flexctl.control.lac_hac`,
:mod:`~flexctl.control.record`, :mod:`~flexctl.control.controllers` (runtime controllers and
the mode factories), :mod:`~flexctl.control.evaluate`; figures in :mod:`flexctl.control.plot`
(imported on demand).
"""

from __future__ import annotations

from flexctl.control import freqshape, lac_hac, lqg
from flexctl.control.loop import DiscreteController, LoopModel, Perturbation, loop_model
from flexctl.control.record import DesignRecord, RobustnessResult
from flexctl.control.requirements import Requirements

__all__ = [
    "Requirements",
    "DiscreteController",
    "LoopModel",
    "Perturbation",
    "loop_model",
    "DesignRecord",
    "RobustnessResult",
    "lqg",
    "freqshape",
    "lac_hac",
]
