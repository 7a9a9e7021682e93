"""Fixtures: the ETS-VI constants as raw TOML documents."""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import pytest

SPEC_CONSTANTS = Path(__file__).resolve().parents[3] / "shared" / "spec" / "ets6_constants.toml"


@pytest.fixture(scope="session")
def constants() -> dict[str, Any]:
    """The packaged ETS-VI preset (its actuator/sensor tables use the constants file's keys)."""
    text = resources.files("flexctl.spacecraft").joinpath("presets/ets6.toml").read_text("utf-8")
    return tomllib.loads(text)


@pytest.fixture(scope="session")
def spec_constants() -> dict[str, Any]:
    """The source constants file of the project spec (``../shared/spec``), when present."""
    if not SPEC_CONSTANTS.exists():
        pytest.skip(f"spec constants not found at {SPEC_CONSTANTS}")
    with SPEC_CONSTANTS.open("rb") as fh:
        return tomllib.load(fh)
