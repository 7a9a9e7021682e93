"""``flexctl campaign example | run | replay | report`` through the CLI dispatcher."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from flexctl.campaign.storage import load_runs
from flexctl.cli import main


def test_example_spec_and_runs_override_checked_before_running(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["campaign", "example", "balloon-sweep"]) == 0
    spec = tmp_path / "s.toml"
    spec.write_text(capsys.readouterr().out)
    out = tmp_path / "out"
    # --runs must respect the example's 120-point grid
    assert main(["campaign", "run", str(spec), "--runs", "100", "--out", str(out)]) == 2
    assert "--runs: must be a multiple of the 120 grid points" in capsys.readouterr().err
    assert not out.exists()


def test_run_replay_report(
    tmp_path: Path, make_spec: Callable[..., str], capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "s.toml"
    spec.write_text(make_spec(runs=24, chunk=5))
    out = tmp_path / "o"
    assert (
        main(["campaign", "run", str(spec), "--runs", "10", "--out", str(out), "--workers", "1"])
        == 0
    )
    cap = capsys.readouterr()
    assert "10/10" in cap.err and "run/s" in cap.err  # tqdm on stderr: count, throughput, ETA
    assert "10 runs (10 executed now)" in cap.out
    assert load_runs(out)["run_id"].tolist() == list(range(10))

    assert main(["campaign", "replay", str(out), "7"]) == 0
    assert "replayed alone, bit-identical" in capsys.readouterr().out

    assert main(["campaign", "report", str(out)]) == 0
    text = capsys.readouterr().out
    assert "requirement swing_damping >= 0:" in text and "runs pass every requirement" in text
    assert (out / "report" / "index.html").exists()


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
