"""The ETS-VI simulation plant: the 20-DOF hybrid model with thruster and torque inputs.

States ``x = [z; z']`` (40) with ``z = [x_cg (3); theta (3); eta1 (7); eta2 (7)]`` as in
:class:`flexctl.spacecraft.HybridModel`. Inputs (9): the thrust of each of the six thrusters [N]
(column ``k`` is thruster ``k``'s generalised force per newton: force ``-e^k`` and torque
``d^k x (-e^k)`` through ``B_ft``, so every firing also pushes the satellite), then the body
torque [N m] (roll, pitch, yaw) from the wheels' reaction and external disturbances.

Optional thrust lag (``lag_s > 0``): six more states, the thrust levels ``l_k`` [N], and the
structure is driven by ``l`` instead of the commanded thrust. While thruster ``k`` is commanded
on (input ``u_k = f_k``), ``l' = (u_k - l) / lag_s`` (rise); while off, ``l' = -l / fall_s``
(fall; ``fall_s`` defaults to ``lag_s``). With equal constants the plant is linear
time-invariant (:class:`flexctl.sim.LinearPlant`: exact propagation and pulse superposition
unchanged). With different ones the diagonal of the lag rows switches at every edge: a
:class:`flexctl.sim.SwitchedLinearPlant`, still linear between edges, propagated exactly by
:class:`flexctl.sim.Exact` with one matrix exponential per on/off pattern and piece length (and
by the stepwise RK-Gill / adaptive integrators through its derivative).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flexctl._validate import nonnegative
from flexctl.actuators.thrusters import ThrusterParams, unit_force_matrix, unit_torque_matrix
from flexctl.errors import ParameterError
from flexctl.sensors.pacc import pacc_output_matrix
from flexctl.sim.plant import LinearPlant, SwitchedLinearPlant
from flexctl.spacecraft import HybridModel

__all__ = ["Ets6Plant", "build_plant", "THRUST_COLS", "TORQUE_COLS", "N_INPUTS"]

THRUST_COLS = np.arange(6)
TORQUE_COLS = np.arange(6, 9)
N_INPUTS = 9


@dataclass(frozen=True, eq=False)
class Ets6Plant:
    """Linear plant of the ETS-VI at one paddle angle plus the maps the loop needs.

    Attributes
    ----------
    model : HybridModel
    plant : LinearPlant or SwitchedLinearPlant
        ``x' = A x + B u`` (40 states, 9 inputs, see the module docstring); switched when the
        thrust lag has different rise and fall time constants.
    pacc : ndarray, shape (6, n_dof)
        PACC outputs ``a = pacc @ z''`` [m/s^2].
    momentum_rows : ndarray, shape (3, n_dof)
        Angular momentum of body and paddles ``h = momentum_rows @ z'`` [N m s] (rows of M).
    n_dof : int
        Number of generalised coordinates (20); ``x[:, :n_dof]`` is z, ``x[:, n_dof:2 n_dof]``
        is z', and with a lag ``x[:, 2 n_dof:]`` the six thrust levels [N].
    lag_s : float
        Thrust lag (rise) time constant [s] (0: ideal edges, no lag states).
    fall_s : float or None
        Fall time constant [s] (None: equal to ``lag_s``).
    pacc_from_x, pacc_from_u : ndarray, shapes (2 n_dof, 6) and (9, 6)
        The PACC outputs as ``x @ pacc_from_x + u @ pacc_from_u`` (``pacc @ z''`` folded with
        ``z'' = A[n:] x + B[n:] u``), precomputed for the per-cycle sampling.
    """

    model: HybridModel
    plant: LinearPlant | SwitchedLinearPlant
    pacc: NDArray[np.float64]
    momentum_rows: NDArray[np.float64]
    n_dof: int
    pacc_from_x: NDArray[np.float64]
    pacc_from_u: NDArray[np.float64]
    lag_s: float = 0.0
    fall_s: float | None = None

    def accelerations(self, x: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
        """``z''`` (N, n_dof) for states (N, n_states) and inputs (N, 9)."""
        n = self.n_dof
        A, B = self.plant.A, self.plant.B
        return np.asarray(x @ A[n: 2 * n].T + u @ B[n: 2 * n].T)


def build_plant(model: HybridModel, thrusters: ThrusterParams, lag_s: float = 0.0,
                fall_s: float | None = None) -> Ets6Plant:
    """Assemble the simulation plant from a hybrid model and the thruster geometry.

    Parameters
    ----------
    model : HybridModel
    thrusters : ThrusterParams
    lag_s : float
        Thrust lag (rise) time constant [s], >= 0 (0 = ideal on/off edges).
    fall_s : float, optional
        Fall time constant [s] (default: ``lag_s``); > 0 when ``lag_s > 0``, 0 when it is 0.
    """
    lag = nonnegative("thrusters.lag_s", lag_s)
    fall = lag if fall_s is None else nonnegative("thrusters.fall_s", fall_s)
    if (lag > 0.0) != (fall > 0.0):
        raise ParameterError("thrusters.fall_delay_s", fall,
                             f"must be > 0 exactly when the rise lag is (rise {lag:g} s): a "
                             "lag state needs both time constants")
    w = np.zeros((6, N_INPUTS))
    w[:3, THRUST_COLS] = unit_force_matrix(thrusters)
    w[3:, THRUST_COLS] = unit_torque_matrix(thrusters)
    w[3:, TORQUE_COLS] = np.eye(3)
    plant: LinearPlant | SwitchedLinearPlant = LinearPlant.second_order(
        model.M, model.D, model.K, model.B_ft @ w)
    if lag > 0.0:
        ns = plant.n_states
        A = np.zeros((ns + 6, ns + 6))
        A[:ns, :ns] = plant.A
        A[:ns, ns:] = plant.B[:, THRUST_COLS]
        A[ns:, ns:] = -np.eye(6) / lag
        B = np.zeros((ns + 6, N_INPUTS))
        B[:ns, TORQUE_COLS] = plant.B[:, TORQUE_COLS]
        B[ns:, THRUST_COLS] = np.eye(6) / lag
        if fall == lag:
            plant = LinearPlant(A, B)
        else:  # lag row k: -1/rise while thruster k is on, -1/fall while it is off
            plant = SwitchedLinearPlant(A, B, ns + np.arange(6), THRUST_COLS,
                                        np.full(6, -1.0 / fall))
    n = model.n_dof
    pacc = pacc_output_matrix(model)
    return Ets6Plant(model, plant, pacc, np.array(model.M[3:6, :]), n,
                     np.ascontiguousarray((pacc @ plant.A[n: 2 * n]).T),
                     np.ascontiguousarray((pacc @ plant.B[n: 2 * n]).T), lag,
                     None if fall_s is None else fall)
