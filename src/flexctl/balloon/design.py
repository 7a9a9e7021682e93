"""Design files: one JSON object describing a balloon elevation-loop design.

Format (the browser designer exports it; ``flexctl balloon analyze --design FILE`` reads it)::

    {
      "preset": "30cm",                      # a preset name (see flexctl.balloon.PRESET_NAMES)
      "kc": 5.0,                             # loop gain K_c [-], > 0
      "compensator": {"K1": 0.08, "K2": 16.1, "K3": 0.148},   # or null (G_c = 1)
      "model": "simplified",                 # "simplified" or "full"
      "params": {"l": 12.0}                  # optional BalloonParams overrides (SI units)
    }

Only these keys are accepted; unknown keys, wrong types, non-finite numbers and out-of-range
values give a one-line :class:`flexctl.errors.ParameterError` naming the field.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from flexctl._io import read_text
from flexctl._validate import finite, one_of, positive
from flexctl.balloon.compensator import Compensator
from flexctl.balloon.model import FORMS
from flexctl.balloon.params import PRESET_NAMES, BalloonParams, preset
from flexctl.errors import ParameterError

__all__ = ["Design", "load_design", "save_design", "design_from_dict"]

_KEYS = ("preset", "kc", "compensator", "model", "params")


@dataclass(frozen=True)
class Design:
    """A balloon design: preset, overrides, gain, compensator and model form.

    Attributes
    ----------
    preset : str
    kc : float
        Loop gain K_c [-].
    compensator : Compensator or None
    model : {"simplified", "full"}
    params : dict
        BalloonParams overrides (field name -> value, SI units).
    """

    preset: str = "30cm"
    kc: float = 5.0
    compensator: Compensator | None = None
    model: str = "simplified"
    params: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        one_of("design.preset", self.preset, PRESET_NAMES)
        object.__setattr__(self, "kc", positive("design.kc", self.kc))
        one_of("design.model", self.model, FORMS)
        self.balloon_params()  # validates the overrides

    def balloon_params(self) -> BalloonParams:
        """The preset with the overrides applied (validated)."""
        p = preset(self.preset)
        return p.replace(**self.params) if self.params else p

    def as_dict(self) -> dict[str, Any]:
        """The JSON object of this design."""
        comp = None
        if self.compensator is not None:
            c = self.compensator
            comp = {"K1": c.K1, "K2": c.K2, "K3": c.K3}
        return {
            "preset": self.preset,
            "kc": self.kc,
            "compensator": comp,
            "model": self.model,
            "params": dict(self.params),
        }


def _num(field_name: str, value: Any) -> float:
    """A JSON number (not a string or boolean), finite."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(field_name, value, "must be a number")
    return finite(field_name, value)


def design_from_dict(obj: Any) -> Design:
    """Build a :class:`Design` from a decoded JSON object (validated)."""
    if not isinstance(obj, dict):
        raise ParameterError("design", type(obj).__name__, "must be a JSON object")
    for key in obj:
        if key not in _KEYS:
            raise ParameterError(
                f"design.{key}", obj[key], "unknown key; known: " + ", ".join(_KEYS)
            )
    comp_obj = obj.get("compensator")
    comp = None
    if comp_obj is not None:
        if not isinstance(comp_obj, dict) or set(comp_obj) != {"K1", "K2", "K3"}:
            raise ParameterError(
                "design.compensator", comp_obj, 'must be null or {"K1": .., "K2": .., "K3": ..}'
            )
        comp = Compensator(
            _num("design.compensator.K1", comp_obj["K1"]),
            _num("design.compensator.K2", comp_obj["K2"]),
            _num("design.compensator.K3", comp_obj["K3"]),
        )
    params = obj.get("params", {}) or {}
    if not isinstance(params, dict):
        raise ParameterError("design.params", params, "must be a JSON object of overrides")
    clean = {}
    for k, v in params.items():
        x = _num(f"balloon.{k}", v)
        clean[str(k)] = x
    preset_name = obj.get("preset", "30cm")
    if not isinstance(preset_name, str):
        raise ParameterError("design.preset", preset_name, "must be a string")
    model_name = obj.get("model", "simplified")
    return Design(
        preset=preset_name,
        kc=_num("design.kc", obj.get("kc", 5.0)),
        compensator=comp,
        model=str(model_name)
        if isinstance(model_name, str)
        else one_of("design.model", model_name, FORMS),
        params=clean,
    )


def load_design(path: str | Path) -> Design:
    """Read a design file (JSON; NaN/Infinity literals are rejected)."""
    text = read_text(path, "--design")

    def bad_constant(name: str) -> float:
        raise ParameterError("design", name, "must not contain NaN or Infinity")

    try:
        obj = json.loads(text, parse_constant=bad_constant)
    except json.JSONDecodeError as exc:
        raise ParameterError(
            "--design", str(path), f"is not valid JSON (line {exc.lineno}: {exc.msg})"
        ) from None
    return design_from_dict(obj)


def save_design(design: Design, path: str | Path) -> Path:
    """Write ``design`` as JSON to ``path`` and return the path."""
    fpath = Path(path)
    data = design.as_dict()
    for k, v in data["params"].items():
        if not math.isfinite(v):
            raise ParameterError(f"design.params.{k}", v, "must be finite")
    fpath.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return fpath
