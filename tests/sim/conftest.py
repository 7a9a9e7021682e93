"""Synthetic hybrid (rigid body + flexible modes) models for the engine tests."""

from __future__ import annotations

import numpy as np
import pytest

from flexctl.sim import LinearPlant


def hybrid_mdk(rng: np.random.Generator, n_modes: int = 4, zeta: float = 0.005):
    """M, D, K of a rigid body (3 rotations) coupled to ``n_modes`` flexible modes (ETS-like)."""
    inertia = np.diag([16000.0, 5200.0, 15700.0]) + 50.0 * rng.standard_normal((3, 3))
    inertia = 0.5 * (inertia + inertia.T)
    delta = 20.0 * rng.standard_normal((3, n_modes))
    omega = 2 * np.pi * np.linspace(0.1, 2.5, n_modes)
    q = 3 + n_modes
    M = np.zeros((q, q))
    M[:3, :3] = inertia
    M[:3, 3:] = delta
    M[3:, :3] = delta.T
    M[3:, 3:] = np.eye(n_modes)
    D = np.zeros((q, q))
    K = np.zeros((q, q))
    D[3:, 3:] = np.diag(2 * zeta * omega)
    K[3:, 3:] = np.diag(omega**2)
    B = np.zeros((q, 3))
    B[:3, :3] = np.eye(3)  # body torques
    return M, D, K, B


@pytest.fixture
def hybrid_plant(rng: np.random.Generator) -> LinearPlant:
    M, D, K, B = hybrid_mdk(rng)
    return LinearPlant.second_order(M, D, K, B)
