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
