"""Step / pointing / impulse metrics against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from flexctl.control.evaluate import (
    first_step_metrics,
    impulse_metrics,
    limit_cycle,
    pointing_stability,
    step_metrics,
)
from flexctl.errors import ParameterError


def _second_order(t, zeta, wn):
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    return 1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta**2)


def test_step_metrics_second_order_closed_form():
    zeta, wn = 0.4, 0.2
    t = np.arange(0, 300, 0.01)
    y = 0.1 * _second_order(t, zeta, wn)
    m = step_metrics(t, y, 0.0, 0.1, 0.0, 300.0, 0.01)
    expected = 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert m.overshoot_pct == pytest.approx(expected, rel=1e-4)
    # settling: last exit from the 10 % band lies on the envelope bound exp(-zeta wn t) <= ...
    env = -math.log(0.1 * math.sqrt(1 - zeta**2)) / (zeta * wn)
    assert m.settling_time_s <= env
    assert abs(m.steady_error_deg) < 1e-6


def test_first_step_metrics_on_a_frame_and_bad_input():
    t = np.arange(0, 600, 0.25)
    cmd = np.where(t < 300, 0.1, -0.1)
    y = np.where(t < 300, 0.1 * (1 - np.exp(-t / 20)), 0.1)
    fr = pd.DataFrame({"t_s": t})
    for ax in ("roll", "pitch", "yaw"):
        fr[f"{ax}_deg"] = y
        fr[f"{ax}_cmd_deg"] = cmd
    out = first_step_metrics(fr)
    # first-order: 10-90 % rise = tau ln 9, settling into 10 % = tau ln 10 (to a sample)
    assert out["roll"]["rise_time_s"] == pytest.approx(20 * math.log(9), abs=0.26)
    assert out["roll"]["settling_time_s"] == pytest.approx(20 * math.log(10), abs=0.26)
    assert out["roll"]["overshoot_pct"] == 0.0
    with pytest.raises(ParameterError, match="target_deg"):
        step_metrics(t, y, 0.1, 0.1, 0.0, 10.0, 0.01)


def test_pointing_stability_of_a_sine_is_its_rms():
    t = np.arange(0, 600, 0.25)
    fr = pd.DataFrame({"t_s": t})
    for ax in ("roll", "pitch", "yaw"):
        fr[f"{ax}_cmd_deg"] = 0.0
        fr[f"{ax}_deg"] = 0.002 * np.sin(2 * np.pi * t / 10.0)
    ps = pointing_stability(fr, settle_s=100.0, window_s=50.0)
    assert ps["roll"]["worst_rms_deg"] == pytest.approx(0.002 / math.sqrt(2), rel=1e-3)
    assert ps["roll"]["n_windows"] == 10


def test_impulse_metrics_damped_decay():
    t = np.arange(0, 400, 0.25)
    e = np.where(t >= 50, 0.01 * np.exp(-(t - 50) / 30) * np.sin((t - 50) / 5.0), 0.0)
    fr = pd.DataFrame({"t_s": t, "roll_deg": e, "roll_cmd_deg": 0.0})
    im = impulse_metrics(fr, 50.0, "roll")
    assert 0.005 < im["peak_deg"] < 0.01
    assert im["recovery_time_s"] is not None and im["recovery_time_s"] < 30 * math.log(10) + 10


def test_limit_cycle_of_a_sine():
    t = np.arange(0, 2000, 0.25)
    fr = pd.DataFrame({"t_s": t, "pitch_deg": 0.003 * np.sin(2 * np.pi * t / 40.0) + 0.1,
                       "pitch_cmd_deg": 0.1})
    lc = limit_cycle(fr, "pitch", 100.0)
    assert lc["amplitude_deg"] == pytest.approx(0.003, rel=1e-3)
    assert lc["period_s"] == pytest.approx(40.0, rel=1e-2)
    assert lc["fft_period_s"] == pytest.approx(40.0, rel=0.05)


def test_gamma_sweep_at_the_design_angle_equals_the_record():
    from flexctl.control import freqshape
    from flexctl.control.evaluate import gamma_sweep
    from flexctl.spacecraft import ets6_description

    _, rec = freqshape.design(ets6_description(), loci=False)
    out = gamma_sweep("freqshape", [180.0, 90.0])
    assert out[0]["spectral_radius"] == pytest.approx(rec.spectral_radius, abs=1e-12)
    assert out[1]["gamma_deg"] == 90.0 and out[1]["spectral_radius"] < 1.0


def test_float32_controller_close_to_float64():
    from flexctl.control.evaluate import precision_comparison

    out = precision_comparison("wheel", duration_s=120.0)
    for ax in ("roll", "pitch", "yaw"):
        assert 0.0 <= out[f"max_attitude_diff_deg_{ax}"] < 1e-3
