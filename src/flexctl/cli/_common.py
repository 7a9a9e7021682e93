"""Helpers shared by the CLI command modules."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from flexctl.errors import ParameterError

__all__ = ["add_common_flags", "parse_float_list", "dump_json", "complex_pairs", "ensure_out_dir"]


def add_common_flags(parser: argparse.ArgumentParser) -> None:
    """Add the flags every command accepts (``--debug``)."""
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")


def parse_float_list(field: str, text: str) -> list[float]:
    """Parse ``"1, 2.5, 3e-2"`` into floats; every entry must be finite."""
    parts = [p.strip() for p in text.replace(";", ",").split(",")]
    if not parts or any(p == "" for p in parts):
        raise ParameterError(field, text, "must be a comma-separated list of numbers")
    out = []
    for p in parts:
        try:
            x = float(p)
        except ValueError:
            raise ParameterError(field, text, "must be a comma-separated list of numbers") from None
        if not math.isfinite(x):
            raise ParameterError(field, text, "must contain only finite numbers")
        out.append(x)
    return out


def complex_pairs(values: Any) -> list[list[float]]:
    """Convert complex numbers to JSON-friendly ``[re, im]`` pairs."""
    return [[float(np.real(z)), float(np.imag(z))] for z in np.atleast_1d(np.asarray(values))]


def _default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def dump_json(obj: Any) -> None:
    """Print ``obj`` as one JSON document on standard output (NaN is not allowed)."""
    json.dump(obj, sys.stdout, default=_default, allow_nan=False, indent=2)
    sys.stdout.write("\n")


def ensure_out_dir(path: str | Path) -> Path:
    """Create the output folder (and parents) and return it as a Path."""
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ParameterError("--out", str(path), f"cannot create folder ({exc.strerror})") from None
    return out
