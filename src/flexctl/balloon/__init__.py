"""Balloon-borne telescope elevation control (source: Yajima et al., ISAS 1980).

Sub-modules: :mod:`.params` (BalloonParams, presets), :mod:`.model` (transfer functions),
:mod:`.compensator`, :mod:`.tuning` (robust tuner), :mod:`.nonlinear` (Lagrangian simulation),
:mod:`.analysis`, :mod:`.design` (design files), :mod:`.report` (figures, HTML).
"""

from __future__ import annotations

from flexctl.balloon import model
from flexctl.balloon.compensator import Compensator
from flexctl.balloon.params import PRESET_NAMES, BalloonParams, preset

__all__ = ["BalloonParams", "Compensator", "PRESET_NAMES", "model", "preset"]
