"""Wheel mode (reaction wheels): LAC/HAC.

* LAC (low-authority control) -- collocated body-rate feedback ``T = -K_r omega`` (IRU roll/yaw
  rate, pitch-filter rate) to the wheels, which act on the body where the rate is measured: it
  adds damping to the flexible modes coupled with attitude. ``K_r = beta I`` per axis; ``beta``
  [1/s] is chosen on the reduced design loop (design model + the wheels' speed loop as modelled
  + one-period delay + pitch filter) as the largest value on a log grid for which the smallest
  damping ratio of the flexible closed-loop poles (poles above ``flex_min_hz``) stays within
  ``damping_tolerance`` of its open-loop value. The speed loop (discrete pole at 0.7, about
  1.4 rad/s) and the delay add more than 90 deg of lag at the paddle modes above ~0.3 Hz, so
  rate feedback through the wheels is *not* passive there: the damping curve (kept in the
  record) falls once ``beta`` exceeds ~0.05 1/s; the LAC is as strong as it can be without
  destabilising a mode.
* HAC (high-authority control) -- a low-bandwidth attitude loop on top,
  ``T = -K_p (theta - theta_cmd) - K_i int (theta - theta_cmd) dt``. With the LAC rate gain,
  the rigid axis is ``I s^2 + K_r s + K_p``: ``K_p = I s_1 (beta - s_1)`` places its slow pole at
  ``s_1 = min(hac_bandwidth_rad_s, beta / 2)`` (no overshoot; critically damped at
  ``beta / 2``), the other at ``beta - s_1``. The
  integral is off by default (``ki_rel = 0``): with stiction at zero wheel speed an integrator
  only adds a slow stick-slip cycle.

The command of cycle ``k`` is applied in cycle ``k + 1`` (one-period delay, in the controller's
state, as in the thruster modes); it then goes through the wheels' momentum integrator and 4 Hz
speed loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flexctl import _validate as v
from flexctl.control.loop import DiscreteController, actuator_matrices, assemble_loop
from flexctl.control.observer import DesignModel, design_model
from flexctl.control.record import DesignRecord, analyse_design, design_inputs
from flexctl.control.requirements import Requirements
from flexctl.errors import ParameterError
from flexctl.spacecraft import HybridModel, SpacecraftDescription
from flexctl.spacecraft.statespace import zoh

__all__ = ["LacHacWeights", "design", "lac_hac_controller", "lac_damping_curve"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LacHacWeights:
    """Tuning of the wheel mode.

    Parameters
    ----------
    n_modes : int
        Antisymmetric modes of the reduced design loop.
    beta_range : (float, float)
        Search range of the LAC rate gain per unit inertia [1/s].
    n_beta : int
        Log-grid points of the search.
    flex_min_hz : float
        Poles above this frequency count as flexible [Hz].
    hac_bandwidth_rad_s : float
        s_1, slow rigid pole [rad/s].
    ki_rel : float
        Integral gain ``K_i = ki_rel * K_p * s_1`` [-] (0 = no integral).
    damping_tolerance : float
        Allowed relative loss of the smallest flexible damping ratio [-].
    lowpass_hz : float
        Corner of the second-order roll-off filter on the command [Hz] (0 = none).
    beta : float or None
        Fix the LAC gain instead of searching [1/s].
    """

    n_modes: int = 4
    beta_range: tuple[float, float] = (0.003, 1.0)
    n_beta: int = 25
    flex_min_hz: float = 0.08
    hac_bandwidth_rad_s: float = 0.03
    ki_rel: float = 0.0
    damping_tolerance: float = 0.1
    lowpass_hz: float = 0.0
    beta: float | None = None

    def __post_init__(self) -> None:
        if isinstance(self.n_modes, bool) or not isinstance(self.n_modes, int) or (
                self.n_modes < 0):
            raise ParameterError("wheel.n_modes", self.n_modes, "must be an integer >= 0")
        lo = v.positive("wheel.beta_range[0]", self.beta_range[0])
        hi = v.positive("wheel.beta_range[1]", self.beta_range[1])
        if lo >= hi:
            raise ParameterError("wheel.beta_range", self.beta_range, "must have low < high")
        if isinstance(self.n_beta, bool) or not isinstance(self.n_beta, int) or self.n_beta < 2:
            raise ParameterError("wheel.n_beta", self.n_beta, "must be an integer >= 2")
        v.positive("wheel.flex_min_hz", self.flex_min_hz)
        v.positive("wheel.hac_bandwidth_rad_s", self.hac_bandwidth_rad_s)
        v.nonnegative("wheel.ki_rel", self.ki_rel)
        v.in_open_interval("wheel.damping_tolerance", self.damping_tolerance, 0.0, 1.0)
        v.nonnegative("wheel.lowpass_hz", self.lowpass_hz)
        if self.beta is not None:
            v.positive("wheel.beta", self.beta)


def lac_hac_controller(kr: Array, kp: Array, ki: Array, dt: float,
                       lowpass_hz: float = 0.0) -> DiscreteController:
    """``v = F(z) [-K_r omega - K_p e - K_i (int e)]``, output the delayed ``u``.

    State ``[u (3)]``, then ``[int e (3)]`` when any ``K_i`` is non-zero, then two states per
    axis of the roll-off filter ``F = w_c^2 / (s^2 + 1.4 w_c s + w_c^2)`` (ZOH) when
    ``lowpass_hz > 0``.
    """
    kr, kp, ki = (np.diag(np.asarray(x, dtype=float)) for x in (kr, kp, ki))
    nint = 3 if np.any(ki != 0.0) else 0
    nf = 6 if lowpass_hz > 0 else 0
    n = 3 + nint + nf
    # raw command rows over [x (n); y (6)]
    raw = np.zeros((3, n + 6))
    raw[:, n:n + 3] = -kp
    raw[:, n + 3:] = -kr
    if nint:
        raw[:, 3:6] = -ki
    new = np.zeros((n, n + 6))
    if nf:
        wc = 2 * math.pi * lowpass_hz
        fa, fb = zoh(np.array([[0.0, 1.0], [-wc**2, -1.4 * wc]]), np.array([[0.0], [wc**2]]),
                     dt)
        o = 3 + nint
        for j in range(3):
            sl = slice(o + 2 * j, o + 2 * j + 2)
            new[sl, sl] = fa
            new[sl, :] += np.outer(fb[:, 0], raw[j])
            new[j, o + 2 * j] = 1.0  # u+ = filter output (first state)
    else:
        new[:3] = raw
    if nint:
        new[3:6, 3:6] = np.eye(3)
        new[3:6, n:n + 3] = dt * np.eye(3)
    c = np.zeros((3, n))
    c[:, :3] = np.eye(3)
    return DiscreteController(new[:, :n], new[:, n:], c, np.zeros((3, 6)), dt, "wheels",
                              "wheel")


def _flex_damping(ev: NDArray[np.complex128], dt: float, fmin_hz: float) -> float:
    s = np.log(ev.astype(complex)) / dt
    flex = np.abs(s.imag) > 2 * math.pi * fmin_hz
    if not np.any(flex):
        return float("nan")
    return float(np.min(-s[flex].real / np.abs(s[flex])))


def lac_damping_curve(dm: DesignModel, desc: SpacecraftDescription, inertia: Array,
                      w: LacHacWeights, pitch_gains: tuple[float, float]
                      ) -> tuple[Array, Array]:
    """Smallest flexible-pole damping ratio of the LAC-only design loop per ``beta`` [1/s]."""
    betas = np.logspace(math.log10(w.beta_range[0]), math.log10(w.beta_range[1]), w.n_beta)
    act = actuator_matrices(desc, "wheels", dm.dt)
    out = []
    for beta in betas:
        ctl = lac_hac_controller(beta * inertia, np.zeros(3), np.zeros(3), dm.dt, w.lowpass_hz)
        lm = assemble_loop(dm.A, dm.B, dm.C, act, ctl, pitch_gains)
        out.append(_flex_damping(lm.eigenvalues(), dm.dt, w.flex_min_hz))
    return betas, np.asarray(out)


def design(
    model_or_desc: HybridModel | SpacecraftDescription,
    requirements: Requirements | None = None,
    weights: LacHacWeights | None = None,
    *,
    analyse: bool = True,
    loci: bool = True,
) -> tuple[DiscreteController, DesignRecord]:
    """Design the wheel mode and its record (arguments as :func:`flexctl.control.lqg.design`)."""
    req = requirements or Requirements()
    w = weights or LacHacWeights()
    desc, full, gamma = design_inputs(model_or_desc, req)
    dt = req.control_period_s
    dm = design_model(desc, gamma, w.n_modes, dt)
    inertia = np.diag(_rigid_inertia(desc, gamma)).copy()  # body-axis inertias [kg m^2]
    pf = desc.pitch_filter
    if pf is None:
        raise ParameterError("pitch_filter", None, "section is missing", show_value=False)
    betas, damp = lac_damping_curve(dm, desc, inertia, w, (pf.K1, pf.K2))
    if w.beta is not None:
        beta = float(w.beta)
    else:
        ok = np.isfinite(damp) & (damp >= (1.0 - w.damping_tolerance) * damp[0])
        if not ok[0]:
            raise ParameterError("wheel.beta_range", w.beta_range, "no stabilising LAC gain")
        beta = float(betas[np.flatnonzero(ok)[-1]])
    s1 = min(w.hac_bandwidth_rad_s, beta / 2.0)
    kr = beta * inertia
    kp = inertia * s1 * (beta - s1)
    ki = w.ki_rel * kp * s1
    ctl = lac_hac_controller(kr, kp, ki, dt, w.lowpass_hz)
    gains = {"K_rate": kr, "K_p": kp, "K_i": ki}
    params = {"beta_1_s": beta, "lac_beta_grid": betas.tolist(),
              "lac_min_flex_damping": [None if not np.isfinite(x) else float(x) for x in damp],
              "hac_bandwidth_rad_s": s1, "lowpass_hz": w.lowpass_hz, "ki_rel": w.ki_rel,
              "n_modes": w.n_modes,
              "axis_inertia_kg_m2": inertia.tolist()}
    rec = analyse_design("wheel", ctl, full, req, gains, params, analyse=analyse, loci=loci)
    return ctl, rec


def _rigid_inertia(desc: SpacecraftDescription, gamma: float) -> Array:
    from flexctl.spacecraft import reduced_model

    red = reduced_model(desc, gamma)
    return np.asarray(red.C1.T @ np.diag(red.inertia) @ red.C1)
