"""Shared pytest fixtures."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, so every random test input is reproducible."""
    return np.random.default_rng(20261213)


@pytest.fixture(scope="session")
def test_output_dir() -> Path:
    """Folder for artefacts tests leave behind (screenshots, figures): ``test-output/``."""
    out = Path(__file__).resolve().parent.parent / "test-output"
    out.mkdir(exist_ok=True)
    return out
