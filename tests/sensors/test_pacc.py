"""PACC outputs: the thin layer over the spacecraft model vs a direct implementation of (107)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexctl.errors import ParameterError
from flexctl.sensors import pacc
from flexctl.spacecraft import assemble, ets6_description


def spec_dcms(g):
    """C1, C2 exactly as printed (restored) in ets6.md section 2."""
    s, c = math.sin(g), math.cos(g)
    c1 = np.array([[-s, 0, -c], [0, 1, 0], [c, 0, -s]])
    c2 = np.array([[s, 0, c], [0, -1, 0], [c, 0, -s]])
    return c1, c2


def direct_pacc(constants, gamma, zdd):
    """(107) for one z'' vector, straight from the raw constants file (no flexctl code)."""
    acc = constants["accelerometers"]
    pad = constants["paddle"]
    r_int = [np.array(pad["interface_point_south"]), np.array(pad["interface_point_north"])]
    r_cg = np.array(pad["cg_offset"])
    cs = spec_dcms(gamma)
    x2, th2 = zdd[0:3], zdd[3:6]
    etas = [zdd[6:13], zdd[13:20]]
    out = []
    for n in range(6):
        i = 0 if n < 3 else 1
        c = cs[i]
        s = np.array(acc["sensitive_axes"][n], dtype=float)
        p = np.array(acc["positions"][n])
        phi = np.array(acc["mode_shapes"][n])
        rho = r_int[i] + c.T @ (r_cg + p)
        out.append(s @ (c @ x2 + c @ np.cross(th2, rho) + phi @ etas[i]))
    return np.array(out)


@pytest.mark.parametrize("gamma_deg", [180.0, 0.0, 37.0])
def test_matches_direct_equation_107(spec_constants, gamma_deg, rng):
    g = math.radians(gamma_deg)
    model = assemble(ets6_description(), g)
    h = pacc.pacc_output_matrix(model)
    assert h.shape == (6, 20)
    zdd = rng.normal(size=(8, 20))
    got = pacc.pacc_outputs(h, zdd)
    for n in range(8):
        np.testing.assert_allclose(got[n], direct_pacc(spec_constants, g, zdd[n]),
                                   rtol=1e-12, atol=1e-12)


def test_generalized_accelerations_batch(rng):
    model = assemble(ets6_description(), math.pi)
    n = model.n_dof
    z = rng.normal(size=(6, n))
    zd = rng.normal(size=(6, n))
    u = rng.normal(size=(6, 6))
    g = u @ model.B_ft.T
    zdd = pacc.generalized_accelerations(model.M, model.D, model.K, z, zd, g)
    np.testing.assert_allclose(model.M @ zdd.T + model.D @ zd.T + model.K @ z.T, g.T,
                               atol=1e-9)
    stacked = pacc.generalized_accelerations(
        np.broadcast_to(model.M, (6, n, n)), np.broadcast_to(model.D, (6, n, n)),
        np.broadcast_to(model.K, (6, n, n)), z, zd, g)
    np.testing.assert_allclose(stacked, zdd, rtol=1e-12, atol=1e-12)
    per_run = np.stack([pacc.pacc_outputs(model.pacc_map(), zdd[k:k + 1])[0] for k in range(6)])
    batch = pacc.pacc_outputs(np.broadcast_to(model.pacc_map(), (6, 6, n)), zdd)
    np.testing.assert_allclose(batch, per_run, rtol=1e-14, atol=1e-15)


def test_model_without_accelerometers_is_an_error():
    class NoPacc:
        def pacc_map(self):
            return np.zeros((0, 20))

    with pytest.raises(ParameterError, match="accelerometers"):
        pacc.pacc_output_matrix(NoPacc())
