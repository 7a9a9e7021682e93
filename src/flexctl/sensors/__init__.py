"""Sensors and estimation of the ETS-VI simulator: pitch Earth sensor + RIGA and the IRU
(:mod:`.pitch`), the pitch filter (108)-(111) (:mod:`.pitch_filter`), the paddle accelerometers
(:mod:`.pacc`). Pure kernels with a leading batch axis; parameters in frozen dataclasses.
"""

from __future__ import annotations

from flexctl.sensors.pacc import generalized_accelerations, pacc_output_matrix, pacc_outputs
from flexctl.sensors.pitch import (
    IruMeasurement,
    PitchMeasurement,
    PitchSensorParams,
    draw_iru_noise,
    draw_pitch_noise,
    measure_iru,
    measure_pitch,
)
from flexctl.sensors.pitch_filter import (
    PitchFilterParams,
    PitchFilterState,
    pitch_filter_init,
    pitch_filter_step,
    pitch_filter_transfer,
)

__all__ = [
    "generalized_accelerations",
    "pacc_output_matrix",
    "pacc_outputs",
    "IruMeasurement",
    "PitchMeasurement",
    "PitchSensorParams",
    "draw_iru_noise",
    "draw_pitch_noise",
    "measure_iru",
    "measure_pitch",
    "PitchFilterParams",
    "PitchFilterState",
    "pitch_filter_init",
    "pitch_filter_step",
    "pitch_filter_transfer",
]
