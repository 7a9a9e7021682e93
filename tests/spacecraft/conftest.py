"""Fixtures for the spacecraft tests."""

from __future__ import annotations

import copy
import tomllib
from importlib import resources
from typing import Any

import pytest

from flexctl.spacecraft import SpacecraftDescription, ets6_description


@pytest.fixture(scope="session")
def ets6() -> SpacecraftDescription:
    return ets6_description()


@pytest.fixture
def preset_data() -> dict[str, Any]:
    """The preset TOML as a fresh, mutable mapping."""
    text = resources.files("flexctl.spacecraft").joinpath("presets/ets6.toml").read_text()
    return copy.deepcopy(tomllib.loads(text))
