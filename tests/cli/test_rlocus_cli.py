"""``flexctl rlocus``: JSON keys and values, text output, figures, bad input (exit 2)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from flexctl.cli import main

KEYS = {
    "open_loop_poles",
    "open_loop_zeros",
    "asymptotes",
    "breakaway_points",
    "imaginary_axis_crossings",
    "departure_angles_deg",
    "arrival_angles_deg",
}


def _json(capsys: pytest.CaptureFixture[str], argv: list[str]) -> dict:
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_json_for_the_textbook_cubic(capsys: pytest.CaptureFixture[str]) -> None:
    out = _json(capsys, ["rlocus", "1/(s*(s+1)*(s+2))", "--json"])
    assert set(out) == KEYS
    assert out["open_loop_poles"] == [[-2.0, 0.0], [-1.0, 0.0], [0.0, 0.0]]
    assert out["open_loop_zeros"] == []
    assert out["asymptotes"]["centroid"] == pytest.approx(-1.0)
    assert out["asymptotes"]["angles_deg"] == pytest.approx([60.0, 180.0, 300.0])
    (b,) = out["breakaway_points"]
    assert b["s"][0] == pytest.approx(-1 + 1 / math.sqrt(3), abs=1e-12) and b["s"][1] == 0.0
    assert b["gain"] == pytest.approx(2 / (3 * math.sqrt(3)), rel=1e-12)
    (c,) = out["imaginary_axis_crossings"]
    assert c["omega"] == pytest.approx(math.sqrt(2), rel=1e-12)
    assert c["gain"] == pytest.approx(6.0, rel=1e-12)


def test_num_den_flags_and_angles(capsys: pytest.CaptureFixture[str]) -> None:
    out = _json(capsys, ["rlocus", "--num", "1,2", "--den", "1,2,2", "--json"])
    deps = {tuple(round(x, 12) for x in d["pole"]): d["angle_deg"]
            for d in out["departure_angles_deg"]}
    assert deps[(-1.0, 1.0)] == pytest.approx(135.0)
    assert deps[(-1.0, -1.0)] == pytest.approx(-135.0)
    out = _json(capsys, ["rlocus", "(s^2+2s+2)/(s^2*(s+3))", "--json"])
    arr = {tuple(round(x, 12) for x in d["zero"]): d["angle_deg"]
           for d in out["arrival_angles_deg"]}
    assert arr[(-1.0, 1.0)] == pytest.approx(math.degrees(math.atan(0.5)))


def test_negative_locus_flag(capsys: pytest.CaptureFixture[str]) -> None:
    out = _json(capsys, ["rlocus", "1/(s*(s+1)*(s+2))", "--negative", "--json"])
    assert out["asymptotes"]["angles_deg"] == pytest.approx([0.0, 120.0, 240.0], abs=1e-9)
    assert out["breakaway_points"][0]["gain"] < 0


def test_text_output_and_out_dir(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main(["rlocus", "(s+2)/(s*(s^2+2*s+5))", "--out", str(tmp_path / "o")]) == 0
    text = capsys.readouterr().out
    assert "departure angle at -1 + 2j: 36.8699 deg" in text
    png = tmp_path / "o" / "rlocus.png"
    assert png.stat().st_size > 5000 and png.read_bytes()[:4] == b"\x89PNG"
    saved = json.loads((tmp_path / "o" / "rlocus.json").read_text())
    assert set(saved) == KEYS


@pytest.mark.parametrize(
    "argv, msg",
    [
        (["rlocus", "(s+2"], "expression: missing ')'"),
        (["rlocus", "s^3/(s+1)"], "must be proper"),
        (["rlocus", "s-s"], "identically zero"),
        (["rlocus", "--num", "0", "--den", "1,2"], "zero transfer function"),
        (["rlocus", "--num", "nan", "--den", "1,2"], "--num: must contain only finite numbers"),
        (["rlocus", "--num", "1", "--den", "1,inf"], "--den: must contain only finite numbers"),
        (["rlocus", "--num", "1"], "EXPR: give a transfer function"),
        (["rlocus", "1/s", "--num", "1", "--den", "1,0"], "EXPR: give either EXPR"),
        (["rlocus", "1/x"], "unknown name 'x'"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    capsys: pytest.CaptureFixture[str], argv: list[str], msg: str
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("flexctl: error: ") and err.count("\n") == 1
    assert msg in err
