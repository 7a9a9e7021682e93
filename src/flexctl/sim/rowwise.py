"""Matrix products whose every row is computed alone: results independent of the batch size.

A batched product ``x @ M`` with ``x`` of shape (N, k) goes to BLAS ``gemm``, whose kernels (and
so the rounding of each element) change with N: OpenBLAS uses ``gemv`` for one row, and for
several rows tiles them into micro-kernels of different shapes. A run of a batch then differs
from the same run alone by ~1e-15 per product. :func:`matmul_rows` computes the product as a
stack of one-row products ``x[i:i+1] @ M`` (one NumPy call: ``matmul`` on shape (N, 1, k) calls
``gemv`` once per row, with the same operands as the one-row product), so row ``i`` of the result
is bit-identical to ``x[i:i+1] @ M`` whatever N is and whatever the other rows hold. For N = 1 it
*is* the plain product (no overhead on single runs).

Measured (n = 40 states, one BLAS thread, timeit best of 5): 40 x 40 product, N = 100:
plain gemm 7.8 us, row-wise 16.7 us; N = 1: 0.9 us both.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["matmul_rows"]


def matmul_rows(a: NDArray[Any], b: NDArray[Any]) -> NDArray[Any]:
    """``a @ b`` with each row of ``a`` (over all leading axes) multiplied alone.

    Parameters
    ----------
    a : ndarray, shape (..., k)
        Rows (any number of leading axes; 1-D: one row).
    b : ndarray, shape (k, m)
        The matrix (same object / layout in every call whose results must agree).

    Returns
    -------
    ndarray, shape (..., m)
        Row ``r`` equals ``a_r[None, :] @ b`` bit for bit, independently of the other rows.
    """
    if a.ndim == 2 and a.shape[0] == 1:
        return a @ b
    if a.ndim == 1:
        return np.asarray(a[None, :] @ b)[0]
    lead = a.shape[:-1]
    rows = a.reshape(-1, 1, a.shape[-1])
    return np.matmul(rows, b).reshape(lead + (b.shape[-1],))
