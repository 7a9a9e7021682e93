"""Nonlinear Lagrangian simulation: small-amplitude agreement with the linear model, energy
balance, and the ground-test switch-in."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.integrate

from flexctl.balloon import Compensator, model, preset
from flexctl.balloon.nonlinear import simulate_nonlinear, swing_envelope
from flexctl.balloon.params import DEFAULT_COMPENSATORS
from flexctl.errors import ParameterError


@pytest.mark.parametrize("comp", [None, Compensator(*DEFAULT_COMPENSATORS["30cm"])])
def test_small_step_agrees_with_linear_full_model(comp: Compensator | None) -> None:
    p = preset("30cm")
    amp = 1e-4
    kc = 1.0 if comp is None else 5.0
    sim = simulate_nonlinear(p, kc=kc, compensator=comp, theta_s=amp, t_end=20.0, n_samples=801)
    cl = model.closed_loop_state_space(p, kc, comp, "full")
    ref = control.step_response(cl, sim.t)  # python-control, expm-based
    th2 = amp * np.asarray(ref.outputs)[1, 0]
    th3 = amp * np.asarray(ref.outputs)[2, 0]
    # nonlinear terms are O(amp^2) relative
    assert np.max(np.abs(sim.theta3 - th3)) <= 1e-6 * amp
    assert np.max(np.abs(sim.theta2 - th2)) <= 1e-6 * np.max(np.abs(th2)) + 1e-12


def test_small_initial_swing_agrees_with_linear_model() -> None:
    p = preset("ground-test")
    comp = Compensator(*DEFAULT_COMPENSATORS["ground-test"])
    x0 = np.zeros(8)
    x0[1] = 1e-5  # th2(0)
    sim = simulate_nonlinear(
        p, kc=5.0, compensator=comp, initial_angles=(0.0, 1e-5, 0.0), t_end=30.0, n_samples=601
    )
    cl = model.closed_loop_state_space(p, 5.0, comp, "full")
    ref = control.initial_response(cl, sim.t, x0)
    out = np.asarray(ref.outputs)
    for k, ours in enumerate((sim.theta1, sim.theta2, sim.theta3)):
        assert np.max(np.abs(ours - out[k])) <= 1e-6 * 1e-5


def test_large_amplitude_departs_from_linear() -> None:
    """The nonlinear model is not secretly linear: at 0.5 rad the responses differ."""
    p = preset("30cm")
    a = 0.5
    sim = simulate_nonlinear(p, kc=1.0, initial_angles=(0.0, a, 0.0), t_end=10.0, n_samples=201)
    x0 = np.zeros(6)
    x0[1] = a
    ref = control.initial_response(model.closed_loop_state_space(p, 1.0, None, "full"), sim.t, x0)
    assert np.max(np.abs(sim.theta2 - np.asarray(ref.outputs)[1])) > 1e-3


def test_energy_balance_equals_motor_work() -> None:
    """E(t) - E(0) = int T_M (th3' - th2') dt: the motor is the only non-conservative force."""
    p = preset("30cm")
    sim = simulate_nonlinear(
        p, kc=2.0, initial_angles=(0.05, 0.2, 0.0), theta_s=0.1, t_end=10.0, n_samples=4001
    )
    power = sim.torque * (sim.rates[:, 2] - sim.rates[:, 1])
    work = scipy.integrate.cumulative_simpson(power, x=sim.t, initial=0.0)
    scale = float(np.max(np.abs(sim.energy - sim.energy[0])))
    assert scale > 1.0  # something happens
    assert np.max(np.abs(sim.energy - sim.energy[0] - work)) <= 1e-6 * scale


def test_ground_test_switch_in_swing_grows_then_decays() -> None:
    p = preset("ground-test")
    comp = Compensator(*DEFAULT_COMPENSATORS["ground-test"])
    sim = simulate_nonlinear(
        p,
        kc=5.0,
        compensator=comp,
        switch_time=60.0,
        initial_angles=(0.0, 0.01, 0.0),
        t_end=150.0,
        n_samples=3001,
    )
    _, env = swing_envelope(sim.t, sim.theta2, 10.0)
    # windows [0,10), ..., [140,150): growth before the switch, decay after
    assert np.all(np.diff(env[:6]) > 0)
    assert env[5] > 4.0 * env[0]
    assert env[-1] < 0.1 * np.max(env)
    assert np.all(np.diff(env[8:]) < 0)
    # without the switch the swing keeps growing
    never = simulate_nonlinear(
        p,
        kc=5.0,
        compensator=comp,
        switch_time=None,
        initial_angles=(0.0, 0.01, 0.0),
        t_end=90.0,
        n_samples=1801,
    )
    _, env2 = swing_envelope(never.t, never.theta2, 10.0)
    assert env2[-1] > env2[5]
    assert never.switch_time is None and sim.switch_time == 60.0


def test_voltage_saturation_is_respected() -> None:
    p = preset("30cm")
    sim = simulate_nonlinear(p, kc=5.0, theta_s=0.1, t_end=5.0, v_max=10.0, n_samples=501)
    assert np.max(np.abs(sim.voltage)) <= 10.0 + 1e-9


def test_bad_arguments() -> None:
    p = preset("30cm")
    with pytest.raises(ParameterError, match="kc"):
        simulate_nonlinear(p, kc=0.0)
    with pytest.raises(ParameterError, match="initial_angles"):
        simulate_nonlinear(p, initial_angles=(0.0, float("nan"), 0.0))
    with pytest.raises(ParameterError, match="switch_time"):
        simulate_nonlinear(p, compensator=Compensator(1, 1, 0.5), switch_time=-1.0)
    with pytest.raises(ParameterError, match="t_end"):
        simulate_nonlinear(p, t_end=float("inf"))
