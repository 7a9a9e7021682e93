"""Requirements record: the issue's defaults and validation."""

from __future__ import annotations

import pytest

from flexctl.control.requirements import Requirements
from flexctl.errors import ParameterError


def test_defaults_are_the_issue_requirements():
    r = Requirements()
    assert (r.max_radius, r.thruster_force_rel, r.modal_frequency_rel, r.modal_damping_rel,
            r.inertia_rel) == (0.9999, 0.10, 0.20, 0.50, 0.10)
    assert (r.step_deg, r.settle_band_deg, r.max_overshoot_pct) == (0.1, 0.01, 30.0)
    assert r.settle_time_s("thrusters") == 120.0
    assert r.settle_time_s("wheels") == 200.0
    assert r.pointing_window_s == 50.0


@pytest.mark.parametrize("kw, field", [({"max_radius": 1.5}, "max_radius"),
                                       ({"inertia_rel": -0.1}, "inertia_rel"),
                                       ({"pwm_gain_range": (1.0, 0.5)}, "pwm_gain_range"),
                                       ({"settle_band_deg": 0.2}, "settle_band_deg")])
def test_bad_values_name_the_field(kw, field):
    with pytest.raises(ParameterError, match=f"requirements.{field}"):
        Requirements(**kw)
