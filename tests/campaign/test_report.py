"""Statistics and requirement counts against direct numpy/pandas computations; HTML report."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flexctl.campaign.report import check_requirement, metric_stats, summarize, write_html_report
from flexctl.campaign.spec import Requirement
from flexctl.campaign.storage import load_runs


def test_metric_stats_against_numpy(rng: np.random.Generator) -> None:
    v = rng.normal(3.0, 2.0, size=200)
    ids = np.arange(100, 300)
    s = metric_stats("x", "1", "higher", v, ids)
    assert s.mean == pytest.approx(np.mean(v)) and s.std == pytest.approx(np.std(v, ddof=1))
    assert s.p05 == pytest.approx(np.quantile(v, 0.05)) and s.p95 == pytest.approx(
        np.quantile(v, 0.95)
    )
    assert s.worst == v.min() and s.worst_run == 100 + int(np.argmin(v))
    s2 = metric_stats("x", "1", "lower", v, ids)
    assert s2.worst == v.max() and s2.worst_run == 100 + int(np.argmax(v))


def test_requirement_counts() -> None:
    v = np.array([0.1, -0.2, 0.5, np.nan, 0.3])
    r = check_requirement(Requirement("x", 0.0, 0.4), v, [0, 1, 2, 3, 4])
    assert (r.n_pass, r.n_fail, r.failed_runs) == (2, 3, (1, 2, 3))
    flags = check_requirement(Requirement("f", None, None), np.array([True, False]), [7, 8])
    assert (flags.n_pass, flags.failed_runs) == (1, (8,))


def test_summary_of_a_campaign(embedded_run: Path) -> None:
    df = load_runs(embedded_run)
    s = summarize(embedded_run)
    assert s.runs_done == 24
    by = {m.name: m for m in s.stats}
    x = df["m.swing_damping"]
    assert by["swing_damping"].mean == pytest.approx(x.mean())
    assert by["swing_damping"].worst_run == int(df.loc[x.idxmin(), "run_id"])
    (req,) = s.requirements
    assert req.n_pass == int((x >= 0.0).sum()) and req.n_pass + req.n_fail == 24


def test_html_report(embedded_run: Path, tmp_path: Path) -> None:
    path = write_html_report(embedded_run, tmp_path / "rep")
    text = path.read_text()
    assert text.count("data:image/png;base64,") == 2  # histograms, scatter (no series kept)
    assert "swing_damping" in text and (tmp_path / "rep" / "stats.csv").exists()


NL_SPEC = """\
[campaign]
name = "nl"
kind = "balloon-nonlinear"
runs = 6
seed = 5
chunk_size = 3
[base]
t_end = 20.0
n_samples = 401
[dispersions.initial_theta2]
distribution = "uniform"
low = 0.2
high = 1.0
unit = "deg"
[series]
channels = ["theta_e", "theta2"]
every = 4
"""


def test_envelopes_of_kept_series(tmp_path: Path) -> None:
    from flexctl.campaign.execution import run_campaign
    from flexctl.campaign.plot import envelope_table
    from flexctl.campaign.spec import parse_spec_text
    from flexctl.campaign.storage import load_series

    run_campaign(parse_spec_text(NL_SPEC), NL_SPEC, tmp_path / "c", workers=1, progress=False)
    series = load_series(tmp_path / "c")
    assert len(series) == 6 * len(range(0, 401, 4))
    env = envelope_table(series, "theta2")
    wide = series.pivot(index="t", columns="run_id", values="theta2").to_numpy()
    assert np.array_equal(env["max"].to_numpy(), wide.max(axis=1))
    assert np.allclose(env["p95"].to_numpy(), np.quantile(wide, 0.95, axis=1))
    # the drawn initial swing angle is stored in SI (deg -> rad)
    runs = load_runs(tmp_path / "c")
    assert runs["p.initial_theta2"].between(np.radians(0.2), np.radians(1.0)).all()
    first = series[series["t"] == 0.0].set_index("run_id")["theta2"]
    assert np.array_equal(first.to_numpy(), runs.set_index("run_id")["p.initial_theta2"].to_numpy())
    text = write_html_report(tmp_path / "c").read_text()
    assert text.count("data:image/png;base64,") == 3  # histograms, scatter, envelopes
