from __future__ import annotations

import numpy as np
import pytest

from flexctl.sim.rowwise import matmul_rows


@pytest.mark.parametrize("shape", [(40, 40), (40, 6), (3, 4), (4, 3), (6, 40)])
def test_every_row_equals_its_one_row_product_whatever_the_batch(shape) -> None:
    rng = np.random.default_rng(7)
    k, m = shape
    mat = rng.standard_normal((m, k)).T  # a transposed view, as the engine passes Phi.T
    x = rng.standard_normal((100, k))
    alone = [x[i: i + 1] @ mat for i in range(100)]
    for n in (1, 3, 17, 100):
        out = matmul_rows(x[:n], mat)
        assert out.shape == (n, m)
        for i in range(n):
            assert np.array_equal(out[i], alone[i][0])
    # rows with other leading axes and other memory offsets give the same bits
    stacked = matmul_rows(np.stack([x[:17], x[17:34]]), mat)
    assert np.array_equal(stacked[1, 3], alone[20][0])
    buf = np.zeros(k + 3)
    buf[3:] = x[5]
    assert np.array_equal(matmul_rows(buf[3:], mat), alone[5][0])
    np.testing.assert_allclose(matmul_rows(x, mat), x @ mat, rtol=1e-12, atol=1e-12)
