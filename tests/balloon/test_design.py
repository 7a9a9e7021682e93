"""Design files: round trip and validation."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from flexctl.balloon import Compensator
from flexctl.balloon.design import Design, design_from_dict, load_design, save_design
from flexctl.errors import ParameterError


def test_round_trip(tmp_path: Path) -> None:
    d = Design(
        preset="ground-test",
        kc=3.0,
        compensator=Compensator(0.1, 17.0, 0.2),
        model="full",
        params={"I_T": 12.0},
    )
    path = save_design(d, tmp_path / "d.json")
    back = load_design(path)
    assert back == d
    assert back.balloon_params().I_T == 12.0 and back.balloon_params().l == 8.0
    obj = json.loads(path.read_text())
    assert set(obj) == {"preset", "kc", "compensator", "model", "params"}


def test_null_compensator_and_defaults() -> None:
    d = design_from_dict({"preset": "30cm", "kc": 1.0, "compensator": None, "model": "simplified"})
    assert d.compensator is None and d.params == {}


@pytest.mark.parametrize(
    "obj,field",
    [
        ({"preset": "x"}, "design.preset"),
        ({"kc": -1}, "design.kc"),
        ({"kc": "5"}, "design.kc"),
        ({"model": "exact"}, "design.model"),
        ({"compensator": {"K1": 1, "K2": 2}}, "design.compensator"),
        ({"compensator": {"K1": 1, "K2": 2, "K3": 1.0}}, "compensator.K3"),
        ({"params": {"M": -300}}, "balloon.M"),
        ({"params": {"mass": 300}}, "balloon.mass"),
        ({"colour": "red"}, "design.colour"),
        ([1, 2], "design"),
    ],
)
def test_bad_designs(obj: object, field: str) -> None:
    with pytest.raises(ParameterError, match=field.replace(".", r"\.")):
        design_from_dict(obj)


def test_nan_literal_and_bad_json(tmp_path: Path) -> None:
    f = tmp_path / "bad.json"
    f.write_text('{"kc": NaN}')
    with pytest.raises(ParameterError, match="NaN"):
        load_design(f)
    f.write_text("{not json")
    with pytest.raises(ParameterError, match="not valid JSON"):
        load_design(f)
    with pytest.raises(ParameterError, match="cannot be read"):
        load_design(tmp_path / "missing.json")
