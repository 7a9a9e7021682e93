"""The three designs: LQ/Kalman gains vs SciPy Riccati solutions, observer assembly vs closed
form, and the requirements checked from the design records (full 20-DOF discrete loop)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla

from flexctl.control import freqshape, lac_hac, lqg
from flexctl.control.observer import delay_augment, design_model, observer_controller
from flexctl.control.requirements import Requirements
from flexctl.spacecraft import ets6_description


@pytest.fixture(scope="module")
def desc():
    return ets6_description()


@pytest.fixture(scope="module")
def records(desc):
    return {m.__name__.split(".")[-1]: m.design(desc, loci=False)
            for m in (lqg, freqshape, lac_hac)}


def test_lq_gain_solves_the_discrete_riccati_equation(desc):
    w = lqg.LqgWeights()
    dm = design_model(desc, math.pi, w.n_modes, 0.25, lqg.thruster_torque_map(desc))
    k = lqg.lq_gain(dm, w)
    aa, ba = delay_augment(dm.A, dm.B)
    th0 = math.radians(w.attitude_deg)
    # Bryson scales per axis: roll and yaw common, pitch its own attitude and torque scales
    th_ax = np.radians([w.attitude_deg, w.pitch_attitude_deg, w.attitude_deg])
    wr = w.rate_bandwidth_rad_s
    tq_ax = np.array([w.torque_nm, w.pitch_torque_nm, w.torque_nm])
    n = dm.n_states
    q = np.zeros_like(aa)
    for i in range(3):
        q[:n, :n] += (np.outer(dm.C[i], dm.C[i]) / th_ax[i] ** 2
                      + np.outer(dm.C[3 + i], dm.C[3 + i]) / (th_ax[i] * wr) ** 2)
    nd = n // 2
    for j in range(nd + 3, n):  # modal-rate penalty, psi_0 = 200 theta_0
        q[j, j] += w.modal_weight / (200 * th0 * w.rate_bandwidth_rad_s) ** 2
    r = np.diag(1.0 / tq_ax**2)
    s = sla.solve_discrete_are(aa, ba, q, r)
    k_ref = np.linalg.solve(r + ba.T @ s @ ba, ba.T @ s @ aa)
    np.testing.assert_allclose(k, k_ref, rtol=1e-6, atol=1e-9 * np.abs(k_ref).max())


def test_kalman_gain_is_the_current_estimate_gain(desc):
    w = lqg.LqgWeights()
    dm = design_model(desc, math.pi, 2, 0.25)
    rows = np.arange(6)
    m = lqg.kalman_gain(dm, w, rows)
    rn = np.diag(np.concatenate([w.attitude_noise_rad, w.rate_noise_rad_s]) ** 2)
    qn = dm.B @ dm.B.T * w.disturbance_nm**2
    p = sla.solve_discrete_are(dm.A.T, dm.C.T, qn, rn)
    m_ref = p @ dm.C.T @ np.linalg.inv(dm.C @ p @ dm.C.T + rn)
    np.testing.assert_allclose(m, m_ref, rtol=1e-4, atol=1e-4 * np.abs(m_ref).max())


def test_observer_controller_matches_closed_form(desc):
    dm = design_model(desc, math.pi, 1, 0.25)
    blk, _ = lqg.lqg_block(dm, lqg.LqgWeights(n_modes=1))
    ctl = observer_controller([blk], 0.25, "thrusters", "x")
    n = dm.n_states
    imc = np.eye(n) - blk.M @ blk.C
    a_ref = np.block([[-blk.Ku, -blk.Kx @ imc], [dm.B, dm.A @ imc]])
    b_ref = np.vstack([-blk.Kx @ blk.M, dm.A @ blk.M])
    np.testing.assert_allclose(ctl.A, a_ref, atol=1e-12)
    np.testing.assert_allclose(ctl.B, b_ref, atol=1e-12)
    np.testing.assert_array_equal(ctl.C[:, :3], np.eye(3))
    np.testing.assert_array_equal(ctl.D, 0.0)


def test_freqshape_roll_yaw_feed_back_no_rate(records):
    ctl, _ = records["freqshape"]
    # rate inputs (columns 3 and 5: roll and yaw rate) enter only the pitch block's estimator,
    # and the roll/yaw command rows of the next-command map do not see them directly
    assert np.all(ctl.B[[0, 2]][:, 3:] == 0.0)


@pytest.mark.parametrize("mode", ["lqg", "freqshape", "wheel"])
def test_nominal_full_loop_inside_the_required_radius(records, mode):
    key = {"wheel": "lac_hac"}.get(mode, mode)
    _, rec = records[key]
    assert rec.eigenvalues is not None
    assert rec.spectral_radius < Requirements().max_radius
    assert rec.stable
    # thruster modes: stable over the whole PWM describing-function gain range
    assert all(r < 1.0 for _, r in rec.pwm_radius)


def test_wheel_mode_conserved_eigenvalues_are_momentum_and_null_space(records):
    """Eigenvalues at z = 1: total angular momentum (3) + wheel null space (1)."""
    _, rec = records["lac_hac"]
    assert rec.conserved == 4  # 3 total angular momentum + 1 wheel null-space direction


def test_freqshape_stable_over_the_robustness_grid(records):
    _, rec = records["freqshape"]
    assert rec.robustness is not None
    assert rec.robustness.worst_radius < 1.0
    assert len(rec.robustness.points) == 81


def test_lqg_stable_over_the_robustness_grid(records):
    _, rec = records["lqg"]
    assert rec.robustness.worst_radius < 1.0


def test_lqg_without_modal_weight_loses_the_grid_corner(desc):
    """The reason for the modal-rate penalty: without it the corner modal -20 % / inertia +10 %
    (first antisymmetric mode ~30 % below the design model) is unstable."""
    _, rec = lqg.design(desc, weights=lqg.LqgWeights(modal_weight=0.0), loci=False)
    assert rec.robustness.worst_radius > 1.0
    assert rec.robustness.worst.modal_frequency == pytest.approx(0.8)
    assert rec.robustness.worst.inertia == pytest.approx(1.1)


@pytest.mark.parametrize("key", ["lqg", "freqshape", "lac_hac"])
def test_linear_step_requirements_from_the_record(records, key):
    _, rec = records[key]
    req = Requirements()
    limit = req.settle_time_s(rec.controller.actuator)
    for m in rec.linear_steps["with_prefilter"].values():
        assert m["settling_time_s"] < limit
        assert m["overshoot_pct"] <= req.max_overshoot_pct


def test_freqshape_loop_slower_than_lqg(records):
    """Source finding: no rate feedback -> slightly worse (linear loops, no prefilter)."""
    fs = records["freqshape"][1].linear_steps["loop_only"]
    lq = records["lqg"][1].linear_steps["loop_only"]
    for ax in ("roll", "yaw"):
        assert fs[ax]["settling_time_s"] > lq[ax]["settling_time_s"]
        assert fs[ax]["overshoot_pct"] > lq[ax]["overshoot_pct"]


def test_wheel_stable_over_the_robustness_grid(records):
    _, rec = records["lac_hac"]
    assert rec.robustness.worst_radius < 1.0


def test_margins_positive_per_axis(records):
    for key in ("lqg", "freqshape", "lac_hac"):
        _, rec = records[key]
        for m in rec.margins.values():
            assert m.gain_margin > 1.0
            assert m.phase_margin_deg > 20.0


def test_wheel_inverse_cancels_the_speed_loop(desc):
    """W^-1 in series with the linear speed loop is the identity (impulse response)."""
    import control

    from flexctl.control.loop import wheel_loop_matrices

    gdt, a1, a0 = lac_hac.wheel_loop_inverse(desc, 0.25)
    a, b, c, d = wheel_loop_matrices(desc, 0.25)
    loop = control.ss(a, b, c, d, 0.25)
    inv = control.tf([1.0, a1, a0], [gdt, 0.0, 0.0], 0.25)
    pulse = np.zeros(40)
    pulse[0] = 1.0
    for ax in range(3):
        series = control.ss(inv) * loop[ax, ax]
        resp = control.forced_response(series, T=np.arange(40) * 0.25, U=pulse)
        np.testing.assert_allclose(np.ravel(resp.outputs), pulse, atol=1e-9)


def test_wheel_without_speed_loop_inverse_loses_the_grid(desc):
    w = lac_hac.LacHacWeights(invert_speed_loop=False, robust_frequency_scales=(1.0,),
                              robust_damping_scale=1.0)
    _, rec = lac_hac.design(desc, weights=w, loci=False)
    assert rec.robustness.worst_radius > 1.0
