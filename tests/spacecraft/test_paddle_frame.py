"""Paddle-frame model (70)-(76), symmetric split (77)-(84) and reduced model (85)-(89)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla

from flexctl.spacecraft import paddle_frame_model, reduced_model
from flexctl.spacecraft.paddle_frame import gamma_matrix


def _eig_modes(m, d, k):
    """Damped modes by plain eig of the first-order system (independent of flexctl.modal)."""
    n = m.shape[0]
    minv = np.linalg.inv(m)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ k, -minv @ d]])
    lam, vec = np.linalg.eig(a)
    keep = lam.imag > 1e-9
    return lam[keep], vec[:n, keep]


def test_ibar_equation_70(ets6):
    pf = paddle_frame_model(ets6)
    # (70) by hand: I^b + 2 I^p + 2 m (r + R)^2 diag(1, 0, 1)
    rr2 = (7.314 + 1.03) ** 2
    ref = np.array([3474.0 + 2 * 679.9 + 2 * 79.3 * rr2, 5081.0 + 2 * 48.0,
                    3474.0 + 2 * 727.9 + 2 * 79.3 * rr2])
    np.testing.assert_allclose(pf.inertia, ref, rtol=1e-14)
    printed = np.array([15874.9, 5177.0, 15971.9])
    # printed axes 2 and 3 agree with (70) to the printed digits; axis 1 is printed 1.0 low
    np.testing.assert_allclose(pf.inertia[1:], printed[1:], atol=0.01)
    assert pf.inertia[0] - printed[0] == pytest.approx(1.0, abs=0.01)


def test_coupling_equation_71_vs_printed(ets6):
    pf = paddle_frame_model(ets6, idealised=False)
    app = ets6.appendages[0]
    r_star = np.array([0.0, 1.03, 0.0])
    ref = np.column_stack([np.cross(r_star, app.modes.translational_coupling[:, j])
                           for j in range(7)]) + app.modes.rotational_coupling
    np.testing.assert_allclose(pf.coupling_south, ref, atol=1e-13)
    np.testing.assert_allclose(pf.coupling_north, np.diag([-1.0, -1.0, 1.0]) @ ref, atol=1e-13)
    printed = ets6.paddle_frame.printed_coupling_south
    diff = pf.coupling_south - printed
    # the printed table differs only by rounding, except the corrected entry (provenance note)
    assert diff[2, 6] == pytest.approx(-2.089, abs=1e-12)
    diff[2, 6] = 0.0
    assert np.max(np.abs(diff)) < 5e-4


def test_gamma_matrix_orthogonal_symmetric():
    g = gamma_matrix(7)
    np.testing.assert_allclose(g @ g, np.eye(17), atol=1e-15)
    np.testing.assert_array_equal(g, g.T)


def test_idealisation_drops_only_small_cross_terms(ets6):
    pf = paddle_frame_model(ets6)
    full = paddle_frame_model(ets6, idealised=False).coupling_south
    np.testing.assert_allclose(pf.coupling_south + pf.dropped_coupling, full, atol=1e-15)
    rel = np.abs(pf.dropped_coupling).max(axis=0) / np.linalg.norm(full, axis=0)
    assert rel.max() < 5e-3
    # in-plane modes (2 and 7) are the axial ones
    assert pf.axial.tolist() == [False, True, False, False, False, False, True]


def test_symmetric_modes_have_zero_attitude_coupling(ets6):
    """Modes of the 17-DOF paddle-frame model from plain eig: 7 with no attitude motion."""
    pf = paddle_frame_model(ets6)
    lam, vec = _eig_modes(pf.M, pf.D, pf.K)
    assert lam.size == 14
    att = np.abs(vec[:3]).max(axis=0) / np.abs(vec).max(axis=0)
    decoupled = att < 1e-12
    assert decoupled.sum() == 7
    # they are the cantilever modes, and their shape is eta1 = +-eta2 (symmetric combinations)
    np.testing.assert_allclose(np.sort(np.abs(lam[decoupled])), np.sort(pf.omega), rtol=1e-12)
    # every other mode moves the attitude visibly
    assert att[~decoupled].min() > 1e-4
    # structurally: in the symmetric form, the symmetric block has zero coupling
    m_psi, _, _ = pf.symmetric_form()
    assert np.max(np.abs(m_psi[:3, 3:10])) < 1e-12
    assert np.max(np.abs(m_psi[3:10, 10:])) < 1e-12


@pytest.mark.parametrize("gdeg", [180.0, 90.0, 33.0])
def test_reduced_model_modes_equal_coupled_modes(ets6, gdeg):
    pf = paddle_frame_model(ets6)
    lam, vec = _eig_modes(pf.M, pf.D, pf.K)
    att = np.abs(vec[:3]).max(axis=0) / np.abs(vec).max(axis=0)
    coupled = np.sort_complex(lam[att > 1e-12])
    red = reduced_model(ets6, math.radians(gdeg))
    assert red.M.shape == (10, 10)
    lam_r, _ = _eig_modes(red.M, red.D, red.K)
    lam_r = np.sort_complex(lam_r)
    assert lam_r.size == coupled.size == 7
    np.testing.assert_allclose(lam_r, coupled, rtol=1e-10)
    w_r = np.sqrt(sla.eigh(red.K, red.M, eigvals_only=True)[3:])
    w_c = np.sort(np.abs(coupled))
    np.testing.assert_allclose(np.sort(w_r), w_c, rtol=2e-3)  # undamped vs damped magnitude
    # the structure (85): M-hat = [[I-bar, sqrt2 delta-hat], [sqrt2 delta-hat^T, U]]
    np.testing.assert_allclose(red.M[:3, :3], np.diag(pf.inertia))
    np.testing.assert_allclose(red.M[:3, 3:], math.sqrt(2) * red.delta_hat)
    np.testing.assert_array_equal(red.M[3:, 3:], np.eye(7))
    np.testing.assert_allclose(red.B_t[:3], ets6.appendages[0].dcm(math.radians(gdeg)))


def test_reduced_model_equals_antisymmetric_block_of_gamma_transform(ets6):
    """Direct (85) vs Gamma^T M Gamma of the 17-DOF model restricted to the coupled coordinates."""
    pf = paddle_frame_model(ets6)
    m_psi, d_psi, k_psi = pf.symmetric_form()
    red = reduced_model(ets6, math.pi)
    keep = np.r_[0:3, 10:17]
    np.testing.assert_allclose(red.M, m_psi[np.ix_(keep, keep)], atol=1e-12)
    np.testing.assert_allclose(red.D, d_psi[np.ix_(keep, keep)], atol=1e-12)
    np.testing.assert_allclose(red.K, k_psi[np.ix_(keep, keep)], rtol=1e-12, atol=1e-12)
    # and with the source's fixed Gamma (77), psi_3 = (eta1 - eta2)/sqrt2 is the coupled one for
    # the transverse modes (out-of-plane, torsion)
    g = gamma_matrix(7)
    m_src = g @ pf.M @ g
    transverse = np.flatnonzero(~pf.axial)
    np.testing.assert_allclose(m_src[:3, 10 + transverse], red.M[:3, 3 + transverse], atol=1e-12)
    np.testing.assert_allclose(m_src[:3, 3 + transverse], 0.0, atol=1e-12)
