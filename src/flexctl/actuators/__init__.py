"""Actuators of the ETS-VI simulator: thrusters (:mod:`.thrusters`) and reaction wheels
(:mod:`.wheels`). Pure kernels with a leading batch axis; parameters in frozen dataclasses.
"""

from __future__ import annotations

from flexctl.actuators.thrusters import (
    PwmParams,
    PwmResult,
    ThrusterParams,
    ThrusterSegments,
    pwm_step,
    thruster_segments,
    torque_to_counts,
)
from flexctl.actuators.wheels import (
    TachoResult,
    WheelControlResult,
    WheelParams,
    WheelSegment,
    tacho_step,
    wheel_control_step,
    wheel_segment,
)

__all__ = [
    "PwmParams",
    "PwmResult",
    "ThrusterParams",
    "ThrusterSegments",
    "pwm_step",
    "thruster_segments",
    "torque_to_counts",
    "TachoResult",
    "WheelControlResult",
    "WheelParams",
    "WheelSegment",
    "tacho_step",
    "wheel_control_step",
    "wheel_segment",
]
