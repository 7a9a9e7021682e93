"""Modal table: cross-checks against plain eigen-solvers, closed forms and physical expectations."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla

from flexctl.spacecraft import (
    assemble,
    cantilever_table,
    modal_table,
    parse_description,
    reduced_model,
    rotational_model,
)

from .test_assembly import _toy


def _undamped_a(s):
    n = s.M.shape[0]
    minv = np.linalg.inv(s.M)
    return np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ s.K, np.zeros((n, n))]])


@pytest.mark.parametrize("gdeg", [180.0, 0.0, 75.0, 290.0])
def test_generalised_eigh_agrees_with_eig_of_a(ets6, gdeg):
    s = assemble(ets6, math.radians(gdeg))
    w = np.sqrt(sla.eigh(s.K, s.M, eigvals_only=True)[6:])
    lam = np.linalg.eigvals(_undamped_a(s))
    w_a = np.sort(lam.imag[lam.imag > 1e-6])
    np.testing.assert_allclose(np.sort(w), w_a, rtol=1e-9)
    # the modal table's undamped frequencies
    t = modal_table(s)
    f0 = np.array([m.undamped_frequency_hz for m in t.elastic])
    np.testing.assert_allclose(2 * math.pi * f0, np.sort(w), rtol=1e-9)


@pytest.mark.parametrize("kind", ["full", "rotational", "reduced"])
def test_damped_eigenvalues_agree_with_eig_of_a(ets6, kind):
    g = math.pi
    s = {"full": assemble, "rotational": rotational_model, "reduced": reduced_model}[kind](ets6, g)
    lam = np.linalg.eigvals(s.A)
    lam = lam[lam.imag > 1e-6]
    lam = lam[np.argsort(np.abs(lam))]
    t = modal_table(s)
    wn = 2 * math.pi * np.array([m.frequency_hz for m in t.elastic])
    zeta = np.array([m.damping for m in t.elastic])
    np.testing.assert_allclose(wn, np.abs(lam), rtol=1e-9)
    np.testing.assert_allclose(zeta, -lam.real / np.abs(lam), rtol=1e-7, atol=1e-12)
    assert all(m.frequency_hz == 0.0 for m in t.modes if m.rigid)
    assert sum(m.rigid for m in t.modes) == s.n_rigid


def test_shapes_are_mass_normalised(ets6):
    s = assemble(ets6, 1.3)
    t = modal_table(s)
    phi = t.shapes
    np.testing.assert_allclose(phi.T @ s.M @ phi, np.eye(20), atol=1e-10)
    np.testing.assert_allclose(phi.T @ s.K @ phi, np.diag(t.omega**2), atol=1e-8)
    m = t.modes[10]
    np.testing.assert_allclose(m.translation, phi[0:3, 10], rtol=1e-14)
    np.testing.assert_allclose(m.rotation, phi[3:6, 10], rtol=1e-14)


def test_table_order_and_indexes(ets6):
    t = modal_table(assemble(ets6, math.pi))
    assert [m.index for m in t.modes] == list(range(1, 21))
    assert [m.name for m in t.modes[:6]] == [
        "rigid translation x", "rigid translation y", "rigid translation z",
        "rigid rotation roll", "rigid rotation pitch", "rigid rotation yaw"]
    f = [m.frequency_hz for m in t.elastic]
    assert f == sorted(f)


def test_names_cover_every_cantilever_mode_twice(ets6):
    """Two identical paddles: each cantilever mode gives one symmetric and one antisymmetric."""
    names = [m.name for m in modal_table(assemble(ets6, math.pi)).elastic]
    families = ["out-of-plane 1", "in-plane 1", "torsion 1", "out-of-plane 2", "torsion 2",
                "out-of-plane 3", "in-plane 2"]
    expected = set()
    for fam in families:
        base, idx = fam.rsplit(" ", 1)
        expected |= {f"{base} symmetric {idx}", f"{base} antisymmetric {idx}"}
    assert set(names) == expected and len(names) == 14


def test_symmetry_classes_couple_as_expected(ets6):
    """Symmetric modes: translation, not attitude; antisymmetric: attitude, not translation."""
    t = modal_table(assemble(ets6, math.pi))
    for m in t.elastic:
        if m.symmetry == "symmetric":
            assert max(m.participation_rotation) < 5e-3, m.name
        else:
            assert max(m.participation_translation) < 1e-3, m.name


def test_attitude_coupled_modes_lie_above_their_cantilever_mode(ets6):
    """Physical check: coupling to a free body raises the frequency (interlacing)."""
    cant = {c.name: c.frequency_hz for c in cantilever_table(ets6)}
    for kind in (assemble, rotational_model):
        for m in modal_table(kind(ets6, math.pi)).elastic:
            assert m.frequency_hz >= cant[m.cantilever] * (1 - 1e-4), m.name
    # in the rotational model the symmetric modes stay (almost) at the cantilever frequency
    for m in modal_table(rotational_model(ets6, math.pi)).elastic:
        if m.symmetry == "symmetric":
            assert m.frequency_hz == pytest.approx(cant[m.cantilever], rel=2e-3)


def test_effective_mass_of_single_oscillator_is_attached_mass():
    m1 = 4.0
    d = parse_description(_toy(math.sqrt(m1), 0.0))
    t = modal_table(assemble(d, 0.0))
    el = t.elastic[0]
    assert el.effective_mass[2] == pytest.approx(m1, rel=1e-12)
    assert el.translation_axes == ("z",)
    # the rigid modes carry the total mass
    assert t.modes[2].effective_mass[2] == pytest.approx(104.0, rel=1e-12)


def test_effective_inertia_of_single_rotational_oscillator():
    d1 = 3.0
    d = parse_description(_toy(0.0, d1))
    t = modal_table(rotational_model(d, 0.0))
    # [[I, d], [d, 1]]: flexibly carried inertia I - (I - d^2) = d^2
    assert t.elastic[0].effective_inertia[2] == pytest.approx(d1**2, rel=1e-12)
    assert t.elastic[0].rotation_axes == ("yaw",)


def test_effective_masses_sum_to_flexible_mass(ets6):
    """Sum over elastic modes = m - 1/[M^-1]_xx (translation), for each axis."""
    s = assemble(ets6, math.pi)
    t = modal_table(s)
    minv = np.linalg.inv(s.M)
    for a in range(3):
        total = sum(m.effective_mass[a] for m in t.elastic)
        assert total == pytest.approx(s.mass - 1.0 / minv[a, a], rel=1e-9)
        iinv = np.linalg.inv(s.inertia)
        total_r = sum(m.effective_inertia[a] for m in t.elastic)
        assert total_r == pytest.approx(1 / iinv[a, a] - 1 / minv[3 + a, 3 + a], rel=1e-9)


def test_naming_is_defined_over_the_gamma_sweep(ets6):
    for gdeg in range(0, 360, 10):
        t = modal_table(assemble(ets6, math.radians(gdeg)))
        syms = [m.symmetry for m in t.elastic]
        assert syms.count("symmetric") == 7 and syms.count("antisymmetric") == 7, gdeg


def test_cantilever_table(ets6):
    c = cantilever_table(ets6)
    assert len(c) == 7 and c[0].name == "out-of-plane 1"
    assert c[1].effective_mass[0] == pytest.approx(7.127**2)
    assert c[1].effective_inertia[2] == pytest.approx(70.40**2)


def test_full_vs_rotational_difference_is_translational_recoil(ets6):
    """Antisymmetric modes: same in both models. Symmetric ones: the full model lifts them by the
    body's translational recoil, omega^2 ~ omega_c^2 m / (m - 2 |delta0_j|^2) (closed form for a
    single symmetric pair on a free mass; exact up to the coupling between modes through the
    shared translation, which the 12 % allowance on the shift covers; the two lowest are within
    0.2 %)."""
    g = math.pi
    full = {m.name: m for m in modal_table(assemble(ets6, g)).elastic}
    rot = {m.name: m for m in modal_table(rotational_model(ets6, g)).elastic}
    assert set(full) == set(rot)
    d0 = ets6.appendages[0].modes.translational_coupling
    names = list(ets6.appendages[0].modes.names)
    for name, mf in full.items():
        ratio = mf.frequency_hz / rot[name].frequency_hz
        if mf.symmetry == "antisymmetric":
            assert ratio == pytest.approx(1.0, abs=2e-4), name
        else:
            j = names.index(mf.cantilever)
            lift = 1.0 / math.sqrt(1.0 - 2.0 * float(d0[:, j] @ d0[:, j]) / 1810.6)
            assert ratio - 1.0 == pytest.approx(lift - 1.0, rel=0.12), name
            if mf.cantilever in ("out-of-plane 1", "in-plane 1"):
                assert ratio - 1.0 == pytest.approx(lift - 1.0, rel=2e-3), name
