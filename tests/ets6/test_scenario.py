from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from flexctl.errors import ParameterError
from flexctl.ets6.scenario import Scenario, default_schedule, load_scenario, parse_scenario


def test_default_schedule_reading() -> None:
    s = default_schedule(2500.0)
    assert s.times_s[0] == (0.0, 300.0, 600.0, 900.0, 1200.0, 1500.0, 1800.0, 2100.0, 2400.0)
    assert s.values_deg[0] == (0.1, -0.1, 0.0, 0.1, -0.1, 0.0, 0.1, -0.1, 0.0)
    assert s.times_s[0] == s.times_s[1] == s.times_s[2]
    np.testing.assert_allclose(s.at(299.99), np.radians([0.1] * 3))
    np.testing.assert_allclose(s.at(300.0), np.radians([-0.1] * 3))
    once = default_schedule(2500.0, first_step_s=300.0, repeat=False)
    assert once.times_s[0] == (300.0, 600.0, 900.0)
    assert np.all(once.at(100.0) == 0.0)


def test_parse_full_scenario(tmp_path: Path) -> None:
    f = tmp_path / "s.toml"
    f.write_text(
        """
[scenario]
duration_s = 100.0
seed = 7
[commands.pitch]
times_s = [10.0]
values_deg = [0.05]
[initial]
rate_deg_s = [0.001, 0.0, 0.0]
[[disturbances]]
kind = "impulse"
t_s = 20.0
impulse_nms = [1.0, 0.0, 0.0]
[dispersions]
thruster_force = 0.0
sensor_noise = false
[paddle]
rate_deg_per_day = 360.0
"""
    )
    sc = load_scenario(f)
    assert sc.duration_s == 100.0 and sc.seed == 7 and sc.n_cycles == 400
    assert sc.commands.times_s[1] == (10.0,)
    assert sc.commands.times_s[0] == (0.0,)  # default schedule cut at the 100 s duration
    assert sc.disturbances[0].window() == (20.0, 20.01, pytest.approx(np.array([100.0, 0, 0])))
    assert sc.thruster_force_dispersion == 0.0 and sc.sensor_noise is False
    assert sc.paddle_angle_rad(86400.0) == pytest.approx(math.radians(180.0 + 360.0))


@pytest.mark.parametrize(
    "text, field",
    [
        ("[scenario]\nduraton_s = 10.0\n", "scenario.duraton_s"),
        ("[scenario]\nduration_s = 10.1\n", "scenario.duration_s"),
        ("[scenario]\nduration_s = -1.0\n", "scenario.duration_s"),
        ("[initial]\nattitude_deg = [0.0, 1.0]\n", "initial.attitude_deg"),
        ("[commands.roll]\ntimes_s = [0.0, 0.0]\nvalues_deg = [1.0, 2.0]\n",
         "commands.roll.times_s"),
        ("[[disturbances]]\nkind = \"kick\"\nt_s = 1.0\n", "disturbances[0].kind"),
        ("[dispersions]\nthruster_force = 0.7\n", "dispersions.thruster_force"),
        ("[paddle]\nangle = 3.0\n", "paddle.angle"),
        ("[scenario]\nseed = -3\n", "scenario.seed"),
        ("[actuators]\nthruster_lag_s = -1.0\n", "actuators.thruster_lag_s"),
        ("[actuators]\nlag = 1.0\n", "actuators.lag"),
    ],
)
def test_bad_scenarios_name_the_key(text: str, field: str) -> None:
    import tomllib

    with pytest.raises(ParameterError) as exc:
        parse_scenario(tomllib.loads(text))
    assert exc.value.field == field


def test_unreadable_and_invalid_files(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="--scenario: cannot be read"):
        load_scenario(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[scenario\n")
    with pytest.raises(ParameterError, match="is not valid TOML"):
        load_scenario(bad)


def test_scenario_rules() -> None:
    with pytest.raises(ParameterError, match="scenario.dynamics_step_s"):
        Scenario(dynamics_step_s=0.003)
    with pytest.raises(ParameterError, match="scenario.control_period_s"):
        Scenario(control_period_s=0.2500005, duration_s=0.2500005)
