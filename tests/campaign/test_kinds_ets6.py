"""The ets6 kind: metrics against flexctl.ets6.summary, batching, replay in chunk and alone."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flexctl.campaign.execution import replay_run, run_campaign
from flexctl.campaign.kinds import KINDS, _sim_seed
from flexctl.campaign.sampling import run_seed
from flexctl.campaign.spec import parse_spec_text
from flexctl.campaign.storage import load_runs, load_series

KIND = KINDS["ets6"]

SPEC = """\
[campaign]
name = "ets6-small"
kind = "ets6"
runs = 4
seed = 99
chunk_size = 2
[base]
mode = "{mode}"
duration_s = 40.0
settle_s = 20.0
[sweep]
method = "grid"
[sweep.parameters.thruster_force_sigma]
values = [5.0, 10.0]
unit = "%"
[series]
channels = ["pitch_error", "roll_rate"]
every = 8
"""


@pytest.mark.parametrize("mode", ["pd", "pd-wheel"])
def test_metrics_agree_with_the_simulators_summary(mode: str) -> None:
    from flexctl.ets6 import make_controller, make_integrator, make_setup, run_closed_loop
    from flexctl.ets6.telemetry import summary

    cfg = dict(KIND.base_defaults)
    cfg.update(mode=mode, duration_s=60.0)
    seed = run_seed(4, 0)
    out = KIND.run_one(seed, cfg)
    # reference: the simulator's own summary of the same scenario and seed
    from flexctl.campaign.kinds import _ets6_scenario

    sc = _ets6_scenario(cfg)
    setup = make_setup(sc)
    tel = run_closed_loop(
        setup, make_controller(mode, setup), make_integrator("exact", sc), seeds=[_sim_seed(seed)]
    )
    ref = summary(tel, 0)
    for j, a in enumerate(("roll", "pitch", "yaw")):
        assert out.metrics[f"{a}_error_settled_max"] == pytest.approx(
            ref["max_abs_attitude_error_settled_deg"][j], rel=1e-12, abs=1e-15
        )
        assert out.metrics[f"{a}_error_rms"] == pytest.approx(
            ref["rms_attitude_error_deg"][j], rel=1e-12
        )
    assert out.metrics["thruster_on_time"] == pytest.approx(ref["thruster_on_time_s"], abs=1e-12)
    assert out.metrics["max_wheel_speed"] == pytest.approx(ref["max_wheel_speed_rpm"], rel=1e-12)
    if mode == "pd":
        assert out.metrics["thruster_on_time"] > 0 and out.metrics["max_wheel_speed"] == 0
    else:
        assert out.metrics["thruster_on_time"] == 0 and out.metrics["max_wheel_speed"] > 0


def test_small_ets6_campaign_and_replay(tmp_path: Path) -> None:
    text = SPEC.format(mode="pd")
    spec = parse_spec_text(text)
    run_campaign(spec, text, tmp_path / "c", workers=1, progress=False)
    df = load_runs(tmp_path / "c")
    assert df["run_id"].tolist() == [0, 1, 2, 3]
    assert df["p.thruster_force_sigma"].tolist() == [0.05, 0.10, 0.05, 0.10]
    series = load_series(tmp_path / "c")
    assert sorted(series.columns) == ["pitch_error", "roll_rate", "run_id", "t"]
    # 40 s at 4 Hz = 161 samples, every 8th kept
    assert (series.groupby("run_id").size() == len(range(0, 161, 8))).all()
    assert np.allclose(series["t"].unique(), np.arange(0, 161, 8) * 0.25)
    res = replay_run(tmp_path / "c", 3)
    assert res.identical, res.differences
    assert res.replayed_in == "alone"
    assert res.alone_max_abs_diff == 0.0


@pytest.mark.parametrize("mode", ["pd", "lqg", "pd-wheel"])
def test_chunk_runs_equal_the_runs_alone_bit_for_bit(mode: str) -> None:
    # the kind declares batch_invariant: run_chunk must return exactly run_one's output per run
    cfg = dict(KIND.base_defaults)
    cfg.update(mode=mode, duration_s=30.0)
    seeds = [run_seed(5, i) for i in range(5)]
    chunk = KIND.run_chunk(list(range(5)), seeds, [cfg] * 5)
    for i, out in enumerate(chunk):
        alone = KIND.run_one(seeds[i], cfg)
        assert out.metrics.keys() == alone.metrics.keys()
        for m, v in out.metrics.items():
            a = alone.metrics[m]
            assert np.array_equal(np.float64(v).view(np.int64), np.float64(a).view(np.int64)), m
        assert out.series.keys() == alone.series.keys()
        for c, arr in out.series.items():
            assert np.array_equal(arr, alone.series[c]), c
        if out.t is not None:
            assert alone.t is not None and np.array_equal(out.t, alone.t)
    assert chunk[0].metrics != chunk[1].metrics  # the runs differ (own seeds)


def test_structural_dispersion_reaches_the_assembled_model() -> None:
    # reference: the hybrid-coordinate model (41): K = blockdiag(0, 0, Omega^2), D = 2 zeta Omega,
    # so frequency factor f scales K's modal block by f^2 and D's by f * (damping factor)
    from flexctl.campaign.kinds import ets6_description_dispersed
    from flexctl.spacecraft import assemble, ets6_description

    cfg = dict(KIND.base_defaults)
    nom = assemble(ets6_description(), np.pi)
    cfg.update(modal_frequency_scale=1.1, modal_damping_scale=2.0, inertia_scale=1.05)
    disp = assemble(ets6_description_dispersed(cfg), np.pi)
    k_nom, k_disp = np.asarray(nom.K)[6:, 6:], np.asarray(disp.K)[6:, 6:]
    d_nom, d_disp = np.asarray(nom.D)[6:, 6:], np.asarray(disp.D)[6:, 6:]
    assert np.allclose(k_disp, 1.21 * k_nom, rtol=1e-12)
    assert np.allclose(d_disp, 2.2 * d_nom, rtol=1e-12)
    i0 = np.asarray(ets6_description().body.inertia)
    assert np.allclose(disp.inertia, nom.inertia + 0.05 * i0, rtol=1e-12)
    cfg.update(modal_frequency_scale=1.0, modal_damping_scale=1.0, inertia_scale=1.0)
    assert ets6_description_dispersed(cfg) is ets6_description()


def test_dispersed_inertia_changes_the_run() -> None:
    cfg = dict(KIND.base_defaults)
    cfg.update(duration_s=40.0, sensor_noise=False, thruster_force_sigma=0.0)
    a = KIND.run_one(run_seed(1, 0), cfg)
    cfg["inertia_scale"] = 1.3
    b = KIND.run_one(run_seed(1, 0), cfg)
    assert a.metrics["roll_error_rms"] != b.metrics["roll_error_rms"]
