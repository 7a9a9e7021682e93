"""``flexctl campaign example | run | replay | report`` through the CLI dispatcher."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from flexctl.campaign.storage import load_runs
from flexctl.cli import main


def test_example_prints_a_spec_that_runs_with_runs_override(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["campaign", "example", "balloon-sweep"]) == 0
    spec = tmp_path / "s.toml"
    spec.write_text(capsys.readouterr().out)
    out = tmp_path / "out"
    # --runs must respect the 120-point grid
    assert main(["campaign", "run", str(spec), "--runs", "100", "--out", str(out)]) == 2
    assert "--runs: must be a multiple of the 120 grid points" in capsys.readouterr().err
    assert not out.exists()
    code = main(["campaign", "run", str(spec), "--out", str(out), "--workers", "1", "--quiet"])
    assert code == 0
    assert "120 runs (120 executed now)" in capsys.readouterr().out
    assert len(load_runs(out)) == 120

    assert main(["campaign", "replay", str(out), "77"]) == 0
    assert "bit-identical" in capsys.readouterr().out

    assert main(["campaign", "report", str(out)]) == 0
    text = capsys.readouterr().out
    assert "requirement swing_damping >= 0.005:" in text and "runs pass every requirement" in text
    assert (out / "report" / "index.html").exists()


def test_run_with_progress_bar_on_stderr(
    tmp_path: Path, make_spec: Callable[..., str], capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "s.toml"
    spec.write_text(make_spec(runs=10, chunk=5))
    assert main(["campaign", "run", str(spec), "--out", str(tmp_path / "o"), "--workers", "1"]) == 0
    err = capsys.readouterr().err
    assert "10/10" in err and "run/s" in err  # tqdm: count, throughput (and ETA)


def test_bad_arguments_are_one_line_errors(
    tmp_path: Path, make_spec: Callable[..., str], capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "s.toml"
    spec.write_text(make_spec())
    assert main(["campaign", "run", str(spec), "--scheduler", "localhost:8786"]) == 2
    assert capsys.readouterr().err.startswith("flexctl: error: --scheduler:")
    assert main(["campaign", "run", str(tmp_path / "missing.toml")]) == 2
    assert "SPEC:" in capsys.readouterr().err
    assert main(["campaign", "replay", str(tmp_path), "0"]) == 2
    assert "holds no campaign" in capsys.readouterr().err
