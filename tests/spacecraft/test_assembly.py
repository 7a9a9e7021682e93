"""Full and rotational model assembly, checked against the spec's equations and closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla

from flexctl.spacecraft import (
    assemble,
    inertia_from_parts,
    mass_matrix,
    parse_description,
    rotational_model,
)

from .test_description import spec_c1, spec_c2

GAMMAS = np.radians(np.arange(0.0, 360.0, 15.0))


@pytest.mark.parametrize("g", GAMMAS)
def test_mass_matrix_spd_and_cheap_function_agrees(ets6, g):
    s = assemble(ets6, g)
    assert s.M.shape == (20, 20) and s.D.shape == (20, 20) and s.K.shape == (20, 20)
    np.testing.assert_array_equal(s.M, s.M.T)
    assert np.linalg.eigvalsh(s.M).min() > 0.0
    np.testing.assert_array_equal(mass_matrix(ets6, g), s.M)


@pytest.mark.parametrize("g", GAMMAS)
def test_couplings_from_definitions(ets6, g):
    """(35)-(36) evaluated independently with the spec's DCMs and np.cross."""
    s = assemble(ets6, g)
    for k, (app, cref) in enumerate(zip(ets6.appendages, (spec_c1, spec_c2), strict=True)):
        c = cref(g)
        d0 = app.modes.translational_coupling
        d1 = app.modes.rotational_coupling
        eps = c.T @ d0
        delta = np.column_stack([np.cross(app.interface_point, eps[:, j]) for j in range(7)])
        delta += c.T @ d1
        np.testing.assert_allclose(s.eps[k], eps, atol=1e-13)
        np.testing.assert_allclose(s.delta[k], delta, atol=1e-12)
        sl = s.slices()[app.name]
        np.testing.assert_allclose(s.M[0:3, sl], eps, atol=1e-13)
        np.testing.assert_allclose(s.M[3:6, sl], delta, atol=1e-12)
        np.testing.assert_array_equal(s.M[sl, sl], np.eye(7))
        om = 2 * math.pi * app.modes.frequency_hz
        np.testing.assert_allclose(np.diag(s.K)[sl], om**2)
        np.testing.assert_allclose(np.diag(s.D)[sl], 2 * 0.005 * om)
    np.testing.assert_array_equal(s.M[:3, :3], 1810.6 * np.eye(3))
    np.testing.assert_array_equal(s.M[:3, 3:6], np.zeros((3, 3)))
    np.testing.assert_array_equal(s.K[:6], 0.0)
    np.testing.assert_array_equal(s.D[:6], 0.0)


def test_inertia_from_parts_matches_tabulated(ets6):
    """(18) at 180 deg vs the source's tabulated total inertia (within 0.1 %, per provenance)."""
    parts = inertia_from_parts(ets6, math.pi)
    table = np.array([[16190.0, -266.0, 5.0], [-266.0, 5190.0, 288.0], [5.0, 288.0, 15670.0]])
    np.testing.assert_allclose(np.diag(parts), np.diag(table), rtol=1e-3)
    assert np.max(np.abs(parts - table)) < 1e-3 * np.max(np.abs(table)) * 5  # products: few kg m^2
    # the model uses the table at 180 deg
    np.testing.assert_allclose(assemble(ets6, math.pi).inertia, table, atol=1e-9)
    np.testing.assert_allclose(assemble(ets6, math.pi, use_inertia_table=False).inertia, parts)


def test_inertia_parallel_axis_by_hand(ets6):
    """(18) with the parallel-axis theorem written out at gamma = 90 deg."""
    g = math.pi / 2
    ref = np.array(ets6.body.inertia)
    for app, cref in zip(ets6.appendages, (spec_c1, spec_c2), strict=True):
        c = cref(g)
        q = app.interface_point + c.T @ app.cg_offset
        ref = ref + c.T @ app.inertia @ c + app.mass * (np.dot(q, q) * np.eye(3) - np.outer(q, q))
    np.testing.assert_allclose(inertia_from_parts(ets6, g), ref, rtol=1e-13)


@pytest.mark.parametrize("g", [0.0, 1.0, math.pi, 4.0])
def test_six_rigid_modes(ets6, g):
    s = assemble(ets6, g)
    w2 = sla.eigh(s.K, s.M, eigvals_only=True)
    small = np.abs(w2) < 1e-8 * np.max(np.abs(w2))
    assert small.sum() == 6
    lam = np.linalg.eigvals(s.A)
    zero = np.abs(lam) < 1e-8 * np.max(np.abs(lam))
    assert zero.sum() == 12  # six rigid modes, each a double zero of A (position and rate)


def test_system_matrix_definition(ets6):
    s = assemble(ets6, math.pi)
    minv = np.linalg.inv(s.M)
    a = np.block([[np.zeros((20, 20)), np.eye(20)], [-minv @ s.K, -minv @ s.D]])
    np.testing.assert_allclose(s.A, a, atol=1e-10)
    np.testing.assert_array_equal(s.B_ft[:6], np.eye(6))
    np.testing.assert_array_equal(s.B_ft[6:], 0.0)


def test_rotational_model_is_full_model_without_translation(ets6):
    full = assemble(ets6, 2.0)
    rot = rotational_model(ets6, 2.0)
    np.testing.assert_array_equal(rot.M, full.M[3:, 3:])
    np.testing.assert_array_equal(rot.K, full.K[3:, 3:])
    np.testing.assert_array_equal(rot.D, full.D[3:, 3:])


def _toy(delta0_z: float, delta1_z: float, r_int: float = 0.0) -> dict:
    """A body with one appendage carrying one cantilever mode, as a TOML mapping."""
    return {
        "meta": {"name": "toy"},
        "body": {"mass": 100.0, "inertia": [[50.0, 0, 0], [0, 60.0, 0], [0, 0, 70.0]]},
        "arm": {
            "mass": 4.0,
            "inertia": [[1e-3, 0, 0], [0, 1e-3, 0], [0, 0, 1e-3]],
            "cg_offset": [0.0, 0.0, 0.0],
            "modes": {
                "names": ["bending 1"],
                "frequency_hz": [1.0],
                "damping": [0.0],
                "translational_coupling": [[0.0], [0.0], [delta0_z]],
                "rotational_coupling": [[0.0], [0.0], [delta1_z]],
            },
        },
        "mounts": [{"name": "a", "type": "arm", "interface_point": [0.0, r_int, 0.0],
                    "rotation": {"axis": 3}}],
    }


def test_closed_form_translational_oscillator():
    """Point mass m1 on a spring at the body origin: omega = omega_c sqrt(m / m0)."""
    m1 = 4.0
    d = parse_description(_toy(math.sqrt(m1), 0.0))
    s = assemble(d, 0.0)
    w2 = sla.eigh(s.K, s.M, eigvals_only=True)
    wc = 2 * math.pi
    expected = wc * math.sqrt(104.0 / 100.0)
    assert math.sqrt(w2[-1]) == pytest.approx(expected, rel=1e-12)


def test_closed_form_rotational_oscillator():
    """[[I, d], [d, 1]] with K = diag(0, wc^2): omega^2 = wc^2 I / (I - d^2)."""
    d1 = 3.0
    d = parse_description(_toy(0.0, d1))
    s = rotational_model(d, 0.0)
    inertia = 70.0 + 1e-3
    w2 = sla.eigh(s.K, s.M, eigvals_only=True)
    assert math.sqrt(w2[-1]) == pytest.approx(2 * math.pi * math.sqrt(inertia / (inertia - d1**2)),
                                              rel=1e-12)


def test_free_motion_conserves_momentum(ets6):
    """With G = 0, d/dt of the linear and angular momentum rows of M z' vanish: M[:6] z'' = 0."""
    s = assemble(ets6, math.pi)
    rng = np.random.default_rng(3)
    z, zd = rng.normal(size=20), rng.normal(size=20)
    zdd = np.linalg.solve(s.M, -s.K @ z - s.D @ zd)
    np.testing.assert_allclose(s.M[:6] @ zdd, 0.0, atol=1e-9)


def test_pacc_map_matches_equation_107(ets6, rng):
    g = 2.5
    s = assemble(ets6, g)
    zdd = rng.normal(size=20)
    h = s.pacc_map()
    cs = (spec_c1(g), spec_c2(g))
    for n, acc in enumerate(ets6.accelerometers):
        k = 0 if acc.mount == "south" else 1
        app = ets6.appendages[k]
        c = cs[k]
        eta = zdd[6 + 7 * k : 13 + 7 * k]
        lever = app.interface_point + c.T @ (app.cg_offset + acc.position)
        a = acc.sensitive_axis @ (c @ zdd[:3] + c @ np.cross(zdd[3:6], lever)
                                  + acc.mode_shape @ eta)
        assert h[n] @ zdd == pytest.approx(a, rel=1e-12, abs=1e-12)


def test_mass_matrix_function_is_exact(ets6, rng):
    from flexctl.spacecraft import mass_matrix_function

    fn = mass_matrix_function(ets6)
    for g in rng.uniform(-10.0, 10.0, size=40):
        ref = mass_matrix(ets6, float(g))
        np.testing.assert_allclose(fn(float(g)), ref, rtol=0, atol=1e-12 * np.abs(ref).max())


def test_mass_matrix_derivative_second_order_convergence(ets6):
    from flexctl.spacecraft import mass_matrix_function

    fn = mass_matrix_function(ets6)
    g = 0.8
    exact = fn.derivative(g)
    errs = []
    for h in (1e-2, 5e-3):
        fd = (mass_matrix(ets6, g + h) - mass_matrix(ets6, g - h)) / (2 * h)
        errs.append(np.abs(fd - exact).max())
    # central differences: error ~ h^2 -> ratio ~ 4
    assert errs[0] / errs[1] == pytest.approx(4.0, rel=0.05)


def test_inertia_table_with_several_angles(preset_data):
    from flexctl.spacecraft import mass_matrix_function, total_inertia

    base = parse_description(preset_data)
    i90 = inertia_from_parts(base, math.pi / 2) + 10.0 * np.eye(3)
    i180 = inertia_from_parts(base, math.pi) - 10.0 * np.eye(3)
    preset_data["system"]["inertia_table"] = {"angles_deg": [90.0, 180.0],
                                              "inertia": [i90.tolist(), i180.tolist()]}
    d = parse_description(preset_data)
    np.testing.assert_allclose(total_inertia(d, math.pi / 2), i90, atol=1e-9)
    np.testing.assert_allclose(total_inertia(d, math.pi), i180, atol=1e-9)
    # halfway between the tabulated angles the correction is the mean (0), and it is periodic
    mid = total_inertia(d, math.radians(135.0)) - inertia_from_parts(d, math.radians(135.0))
    np.testing.assert_allclose(mid, 0.0, atol=1e-9)
    far = total_inertia(d, math.radians(315.0)) - inertia_from_parts(d, math.radians(315.0))
    np.testing.assert_allclose(far, 0.0, atol=1e-9)  # 180 -> 450: midpoint 315
    fn = mass_matrix_function(d)
    for g in (0.1, 1.7, 3.0, 5.5):
        np.testing.assert_allclose(fn(g), mass_matrix(d, g), atol=1e-8)
