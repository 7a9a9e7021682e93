"""Paddle accelerometers (PACC): the six outputs from the model's accelerations, eq. (107).

A thin, batched layer over the spacecraft model's output map
(:meth:`flexctl.spacecraft.HybridModel.pacc_map` /
:func:`flexctl.spacecraft.pacc_acceleration_map`), which gives ``a = H z''`` with, for unit ``n``
on appendage ``i``:

.. code-block:: text

    a^n = s^nT [ C_i x'' + C_i (theta'' x (R_i + C_i^T (r_i + p^n))) + phi^{i n} eta_i'' ]

This module adds what the simulator needs per control cycle: the generalised accelerations
``z'' = M^-1 (G - D z' - K z)`` of a batch of runs (:func:`generalized_accelerations`) and the
outputs ``a = H z''`` (:func:`pacc_outputs`), vectorised over the leading run axis. The map is
checked against an independent implementation of (107) from the raw constants in
``tests/sensors/test_pacc.py``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexctl.errors import ParameterError

__all__ = ["pacc_output_matrix", "generalized_accelerations", "pacc_outputs"]


def pacc_output_matrix(model: Any) -> NDArray[np.float64]:
    """The PACC output map ``H`` of an assembled model, shape (n_acc, n_dof) [m/s^2 per z''].

    Parameters
    ----------
    model : flexctl.spacecraft.HybridModel
        Assembled at the current paddle angle (anything with a ``pacc_map()`` method).
    """
    h = np.asarray(model.pacc_map(), dtype=float)
    if h.ndim != 2 or h.shape[0] == 0:
        raise ParameterError("accelerometers", h.shape, "the model has no accelerometers")
    return h


def generalized_accelerations(
    M: ArrayLike, D: ArrayLike, K: ArrayLike, z: ArrayLike, zdot: ArrayLike, g: ArrayLike
) -> NDArray[np.float64]:
    """``z'' = M^-1 (G - D z' - K z)`` for a batch of runs (41).

    Parameters
    ----------
    M, D, K : array_like, shape (n, n) or (N, n, n)
        Mass, damping and stiffness matrices (per run when gamma differs).
    z, zdot : array_like, shape (N, n)
        Generalised coordinates and velocities.
    g : array_like, shape (N, n)
        Generalised force ``G = B_ft [F; T]``.

    Returns
    -------
    ndarray, shape (N, n)
    """
    mm = np.asarray(M, dtype=float)
    rhs = (np.asarray(g, dtype=float) - _apply(D, zdot) - _apply(K, z))
    if mm.ndim == 2:
        return np.asarray(np.linalg.solve(mm, rhs.T).T)
    return np.asarray(np.linalg.solve(mm, rhs[..., None])[..., 0])


def _apply(mat: ArrayLike, vec: ArrayLike) -> NDArray[np.float64]:
    a = np.asarray(mat, dtype=float)
    x = np.asarray(vec, dtype=float)
    if a.ndim == 2:
        return np.asarray(x @ a.T)
    return np.asarray(np.einsum("nij,nj->ni", a, x))


def pacc_outputs(matrix: ArrayLike, accelerations: ArrayLike) -> NDArray[np.float64]:
    """PACC outputs ``a = H z''`` [m/s^2].

    Parameters
    ----------
    matrix : array_like, shape (S, n) or (N, S, n)
        From :func:`pacc_output_matrix` (stacked per run when gamma differs between runs).
    accelerations : array_like, shape (N, n)
        Generalised accelerations ``z''`` of each run.

    Returns
    -------
    ndarray, shape (N, S)
    """
    p = np.asarray(matrix, dtype=float)
    zdd = np.asarray(accelerations, dtype=float)
    if p.ndim == 2:
        return np.asarray(zdd @ p.T)
    return np.asarray(np.einsum("nsk,nk->ns", p, zdd))
