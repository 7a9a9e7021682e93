"""Thruster selection: a 3-axis torque command -> per-thruster PWM on-times, for any layout.

A selection rule turns the controller's body torque command ``T`` [N m], held over one control
period ``P``, into whole-count on-times of the ``n`` thrusters, with the PWM rules of
:class:`flexctl.actuators.thrusters.PwmParams`. Every rule has one interface
(:class:`ThrusterSelection`)::

    state = rule.initial_state(n_runs)                  # the rule's residue, zeros
    counts, state, info = rule.step(state, torque_cmd)  # (N, 3) [N m] -> (N, n) int64 counts
    one = rule.step_one(state_row, torque_row)          # the same for one run, plain Python

The state is passed in and out (nothing is kept on the rule); batch rows are bit-identical to
single runs (``step`` on one row uses the plain-Python path, several rows the NumPy path, and
both do the same floating-point operations in the same order).

Rules
-----
:class:`AxisPairSelection`
    ETS-VI's rule: one positive and one negative unit per axis, the torque converted to signed
    fractional counts by ``torque_at_max_counts``, the five PWM rules per **axis** with a signed
    residue (exactly :func:`flexctl.actuators.thrusters.pwm_step`, for any thruster order).
:class:`MinFuelSelection`
    Any layout: the minimum-fuel non-negative on-times (a linear program, solved by a
    precomputed table of its optimal bases), optionally with zero net force, then the PWM rules
    per **thruster** with a non-negative residue per thruster.

The minimum-fuel linear program
-------------------------------
With ``x_k = f_k t_k`` the impulse [N s] of thruster ``k`` (force ``f_k`` [N], on-time ``t_k``
[s]), ``u_k`` its torque per newton [N m / N] and ``-e_k`` its force direction::

    minimise  sum_k x_k   subject to  sum_k x_k u_k = T P,   [ sum_k x_k (-e_k) = 0 ],   x >= 0.

Write it ``min 1'x, A x = b(T), x >= 0`` (``A`` = 3 x n, or 6 x n with zero net force, reduced to
its ``r`` independent rows; ``b = H T P``). For a basis ``B`` (``r`` columns, non-singular) the
basic solution is ``x_B = B^-1 b``; ``B`` is optimal for ``b`` if and only if it is primal
feasible, ``B^-1 b >= 0``, and **dual feasible**, ``1' - 1_B' B^-1 A >= 0`` (weak duality:
``y = B^-T 1_B`` is then feasible for the dual ``max b'y, A'y <= 1`` with the same objective).
Dual feasibility does not involve ``T``. The LP is bounded (cost >= 0), and feasible for every
``T`` when it is feasible for the six axis directions (``T = sum |T_i| (+-e_i)``: checked when the
rule is built, the error names the axis). Then for every ``T`` the simplex method (with an
anti-cycling rule) ends at a basis that is both primal and dual feasible; so the finite set ``D``
of dual-feasible bases, enumerated over **all** ``C(n, r)`` column subsets, contains an optimal
basis for every ``T``: the cones ``{T : G_B T >= 0}`` (``G_B = B^-1 H``) of ``B`` in ``D`` cover
the torque space, and the minimum fuel is convex and piecewise linear in ``T`` (one piece per
dual vertex ``y_B``).

Run-time lookup (no LP solve): the torque direction's cube-map cell (6 faces x ``grid`` x
``grid``, the cell of ``T / max|T_i|``) lists its candidate bases. A basis is left out of a cell
only when one component of ``G_B T`` is negative at all four corner rays; the cell is the conic
hull of its corners and ``G_B T`` is linear, so that component is negative on the whole cell and
``B`` cannot be optimal there: the list keeps every basis that is optimal somewhere in the cell.
A basis whose ``G_B T >= 0`` at all four corners is optimal on the whole cell; such a cell stores
that one basis (the one deepest inside) and the on-times are one ``r x 3`` product. Other cells
test their candidates in order and take the first with ``G_B T >= -1e-12 max(G_B T)``. Components
within rounding of 0 (cell edges on region boundaries) are set to 0.

PWM per thruster (choices, the ETS-VI rules where they carry over)
------------------------------------------------------------------
Per run and thruster, with ``c_k = t_k / count_s`` the fractional counts of the LP and ``r_k >= 0``
the thruster's residue, ``w_k = r_k + c_k``:

* **saturation**: if ``max_k w_k > max_counts``, all ``w_k`` of the run are multiplied by one
  factor ``s = max_counts / max_k w_k`` (reported in ``info.scale`` / ``info.saturated``; the
  longest becomes exactly ``max_counts``). The requested torque impulse keeps its direction; its
  excess ``(1 - s) w`` is dropped, not carried (rule 5: "the excess is not carried over").
* ``n_k`` = the even count at or below ``w_k`` (``floor`` if ``even_counts_only`` is false);
* ``n_k >= min_counts``: fire ``n_k``; the remainder ``w_k - n_k`` in ``[0, 2)`` is carried in
  ``r_k`` (``carry_rounding``, default) or dropped;
* otherwise nothing fires and ``r_k = w_k`` (a short share accumulates until it reaches the
  minimum pulse).

Each thruster therefore delivers, over time, the impulse the LP gave it (up to saturation). Unlike
ETS-VI's signed per-axis residue, residues of opposite torques do not cancel: each is owed to its
own thruster.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexctl import _validate as v
from flexctl.actuators.thrusters import (
    _ETS6_MINUS,
    _ETS6_PLUS,
    ETS6_AXES,
    PwmParams,
    ThrusterParams,
    _axis_pair_pwm,
    unit_force_matrix,
    unit_torque_matrix,
)
from flexctl.errors import ParameterError

__all__ = [
    "AXIS_LABELS",
    "SelectionInfo",
    "SelectionStep",
    "ScalarStep",
    "ThrusterSelection",
    "AxisPairSelection",
    "MinFuelSelection",
    "axis_pair_selection",
    "min_fuel_selection",
    "linprog_on_times",
]

#: signed body axes (roll, pitch, yaw = body x, y, z), in the order the errors are checked
AXIS_LABELS = ETS6_AXES

#: largest number of column subsets :class:`MinFuelSelection` enumerates
MAX_BASES = 2_000_000

_BUILD_TOL = 1e-12  # corner test of the cube map (cosines)
_RUN_TOL = 1e-12  # candidate acceptance: min(G_B T) >= -_RUN_TOL * max(G_B T)
_DUAL_TOL = 1e-9  # reduced costs (cost 1 per N s) counted as >= 0


class SelectionInfo(NamedTuple):
    """What a selection step did besides the counts.

    Attributes
    ----------
    saturated : ndarray of bool, shape (N,)
        The run hit ``max_counts`` this cycle.
    scale : ndarray of float, shape (N,)
        Common factor applied to the run's requested on-times (1 where not saturated;
        :class:`AxisPairSelection` cuts per axis instead, ETS-VI's rule 5, and reports 1).
    cut : ndarray of bool, shape (N, n)
        Thrusters fired at ``max_counts`` because of the limit.
    """

    saturated: NDArray[np.bool_]
    scale: NDArray[np.float64]
    cut: NDArray[np.bool_]


class SelectionStep(NamedTuple):
    """Result of :meth:`ThrusterSelection.step` (unpacks as ``counts, state, info``).

    Attributes
    ----------
    counts : ndarray of int64, shape (N, n)
        On-time of each thruster this cycle [counts of ``pwm.count_s``]; thruster ``k`` is on over
        ``[0, counts[:, k]) * count_s`` from the cycle start (feed to ``thruster_segments``).
    state : ndarray of float
        The rule's new residue (shape ``rule.initial_state(N).shape``), for the next cycle.
    info : SelectionInfo
    """

    counts: NDArray[np.int64]
    state: NDArray[np.float64]
    info: SelectionInfo


#: a NamedTuple built without the call of its Python ``__new__`` (the per-cycle results)
_tuple_new = tuple.__new__


class ScalarStep(NamedTuple):
    """Result of :meth:`ThrusterSelection.step_one` (one run, plain Python numbers).

    Attributes
    ----------
    counts : list of int, length n
    state : list of float
        The new residue (one row of the batch state).
    saturated : bool
    scale : float
    cut : list of bool, length n
    """

    counts: list[int]
    state: list[float]
    saturated: bool
    scale: float
    cut: list[bool]


@runtime_checkable
class ThrusterSelection(Protocol):
    """The interface every selection rule implements (see the module docstring)."""

    pwm: PwmParams

    @property
    def n_thrusters(self) -> int:
        """Number of thrusters ``n`` the counts cover."""
        ...

    def initial_state(self, n_runs: int) -> NDArray[np.float64]:
        """Zero residue for ``n_runs`` runs."""
        ...

    def step(self, state: ArrayLike, torque_cmd: ArrayLike) -> SelectionStep:
        """One control cycle for ``N`` runs: state (N, ...) and torque command (N, 3) [N m]."""
        ...

    def step_one(self, state: Sequence[float], torque_cmd: Sequence[float]) -> ScalarStep:
        """One control cycle of one run (plain Python; same numbers as a row of :meth:`step`)."""
        ...


def _check_step_inputs(state: ArrayLike, torque_cmd: ArrayLike, width: int
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    tq = np.asarray(torque_cmd, dtype=float)
    res = np.asarray(state, dtype=float)
    if tq.ndim != 2 or tq.shape[1] != 3:
        raise ParameterError("torque_cmd", tq.shape, f"expected N x 3, got {tq.shape}",
                             show_value=False)
    if res.shape != (tq.shape[0], width):
        raise ParameterError("selection.state", res.shape,
                             f"expected {tq.shape[0]} x {width}, got {res.shape}",
                             show_value=False)
    if tq.shape[0] == 1:
        return res, tq  # one run: step_one checks the values
    if not (np.isfinite(tq).all() and np.isfinite(res).all()):
        for name, arr in (("torque_cmd", tq), ("selection.state", res)):
            if not np.all(np.isfinite(arr)):
                raise ParameterError(name, arr[~np.isfinite(arr)].flat[0], "must be finite")
    return res, tq


def _check_one(state: Sequence[float], torque_cmd: Sequence[float], width: int
               ) -> tuple[Sequence[float], tuple[float, float, float]]:
    try:
        t0, t1, t2 = torque_cmd
    except (TypeError, ValueError):
        raise ParameterError("torque_cmd", torque_cmd, "must have 3 components") from None
    if len(state) != width:
        raise ParameterError("selection.state", len(state), f"must have {width} components")
    try:
        finite = math.isfinite(t0 + t1 + t2 + sum(state))
    except TypeError:
        raise ParameterError("torque_cmd", torque_cmd, "must be real numbers") from None
    if not finite:
        for name, vals in (("torque_cmd", (t0, t1, t2)), ("selection.state", state)):
            bad = [x for x in vals if not math.isfinite(x)]
            if bad:
                raise ParameterError(name, bad[0], "must be finite")
    return state, (t0, t1, t2)


def _axis_indices(n: int, plus: Any, minus: Any, fld: str) -> tuple[tuple[int, ...], ...]:
    out = []
    for name, idx in (("plus", plus), ("minus", minus)):
        try:
            t = tuple(int(i) for i in idx)
        except (TypeError, ValueError):
            raise ParameterError(f"{fld}.{name}", idx, "must be 3 thruster indices") from None
        if len(t) != 3 or any(i < 0 or i >= n for i in t):
            raise ParameterError(f"{fld}.{name}", idx, f"must be 3 thruster indices in [0, {n})")
        out.append(t)
    if len(set(out[0] + out[1])) != 6:
        raise ParameterError(fld, (out[0], out[1]), "a thruster can serve only one signed axis")
    return tuple(out)


# ------------------------------------------------------------------------------------ axis pairs
@dataclass(frozen=True, eq=False)
class AxisPairSelection:
    """ETS-VI's selection: one positive and one negative unit per axis, PWM per axis.

    Parameters
    ----------
    pwm : PwmParams
        The rules; ``torque_at_max_counts`` converts torque to counts per axis (rule 4).
    plus, minus : sequence of 3 int
        Thruster index of the positive / negative torque about roll, pitch, yaw. Default ETS-VI's
        order (0, 2, 4) / (1, 3, 5).
    n_thrusters : int
        Number of thrusters the counts cover (>= 6; thrusters not in ``plus``/``minus`` never
        fire). Default 6.

    Notes
    -----
    ``step`` gives exactly the counts and residues of
    :func:`flexctl.actuators.thrusters.pwm_step` (the same implementation) placed on the mapped
    thrusters. State: the signed residue per axis, shape (N, 3) [counts].
    """

    pwm: PwmParams
    _: dataclasses.KW_ONLY
    plus: tuple[int, ...] = _ETS6_PLUS
    minus: tuple[int, ...] = _ETS6_MINUS
    n_thrusters: int = 6

    def __post_init__(self) -> None:
        if not isinstance(self.pwm, PwmParams):
            raise ParameterError("thrusters.pwm", self.pwm, "must be a PwmParams")
        n = self.n_thrusters
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 6:
            raise ParameterError("thrusters.count", n, "the axis-pair rule needs >= 6 thrusters")
        plus, minus = _axis_indices(int(n), self.plus, self.minus, "thrusters.axis_of")
        object.__setattr__(self, "n_thrusters", int(n))
        object.__setattr__(self, "plus", plus)
        object.__setattr__(self, "minus", minus)
        object.__setattr__(self, "_cpn", tuple(self.pwm.counts_per_nm.tolist()))

    @classmethod
    def from_axis_map(cls, axis_of: Sequence[str | None], pwm: PwmParams, *,
                      field: str = "thrusters") -> AxisPairSelection:
        """Build from one label per thruster (``"+roll"``, ``"-roll"``, ..., ``"-yaw"``, or
        ``None`` / ``""`` for a thruster this rule does not use), each signed axis exactly once.

        Errors name ``{field}[k].axis`` (a bad label or a repeated one) or ``{field}`` (an axis
        without a thruster).
        """
        if isinstance(axis_of, str) or not isinstance(axis_of, Sequence):
            raise ParameterError(f"{field}.axis_of", axis_of, "must be a list of axis labels")
        where: dict[str, int] = {}
        for k, label in enumerate(axis_of):
            if label is None or label == "":
                continue
            if label not in AXIS_LABELS:
                raise ParameterError(f"{field}[{k}].axis", label,
                                     "must be one of " + ", ".join(AXIS_LABELS))
            if label in where:
                raise ParameterError(f"{field}[{k}].axis", label,
                                     f"is already served by thruster {where[label]}")
            where[label] = k
        for label in AXIS_LABELS:
            if label not in where:
                raise ParameterError(field, list(axis_of),
                                     f"no thruster serves {label} (the axis-pair rule needs one "
                                     "per signed axis)", show_value=False)
        return cls(pwm=pwm, plus=tuple(where[a] for a in AXIS_LABELS[0::2]),
                   minus=tuple(where[a] for a in AXIS_LABELS[1::2]), n_thrusters=len(axis_of))

    def initial_state(self, n_runs: int) -> NDArray[np.float64]:
        """Zero signed residue per axis, shape (n_runs, 3) [counts]."""
        return np.zeros((int(n_runs), 3))

    def step(self, state: ArrayLike, torque_cmd: ArrayLike) -> SelectionStep:
        """One cycle: ``w = residue + torque_cmd * counts_per_nm`` and the five rules per axis.

        Parameters
        ----------
        state : array_like, shape (N, 3)
            Signed residue per axis [counts].
        torque_cmd : array_like, shape (N, 3)
            Body torque command about roll, pitch, yaw [N m].

        Returns
        -------
        SelectionStep
            ``counts`` (N, n_thrusters), the new residue (N, 3), ``info.cut`` on the fired unit of
            each cut axis.
        """
        res, tq = _check_step_inputs(state, torque_cmd, 3)
        if tq.shape[0] == 1:
            return _one_as_batch(self.step_one(res[0].tolist(), tq[0].tolist()))
        counts, new_res, cut, _ = _axis_pair_pwm(res, np.multiply(tq, self.pwm.counts_per_nm),
                                                 self.pwm, self.plus, self.minus,
                                                 self.n_thrusters)
        cut_thr = np.zeros(counts.shape, dtype=bool)
        fired_cut = cut & (counts[:, list(self.plus)] > 0)
        cut_thr[:, list(self.plus)] = fired_cut
        cut_thr[:, list(self.minus)] = cut & ~fired_cut
        info = SelectionInfo(saturated=np.asarray(cut.any(axis=1)), scale=np.ones(counts.shape[0]),
                             cut=cut_thr)
        return SelectionStep(counts=counts, state=new_res, info=info)

    def step_one(self, state: Sequence[float], torque_cmd: Sequence[float]) -> ScalarStep:
        """:meth:`step` for one run in plain Python (state: 3 floats; torque: 3 floats [N m])."""
        res, tq = _check_one(state, torque_cmd, 3)
        pwm = self.pwm
        cpn = self._cpn  # type: ignore[attr-defined]
        w = [res[0] + tq[0] * cpn[0], res[1] + tq[1] * cpn[1], res[2] + tq[2] * cpn[2]]
        min_c = float(max(pwm.min_counts, 1))
        counts = [0] * self.n_thrusters
        cuts = [False] * self.n_thrusters
        if max(abs(w[0]), abs(w[1]), abs(w[2])) < min_c:
            return ScalarStep(counts, w, False, 1.0, cuts)  # rule 3 everywhere
        max_c = float(pwm.max_counts)
        new = [0.0, 0.0, 0.0]
        saturated = False
        for a in range(3):
            wa = w[a]
            mag = abs(wa)
            cut = mag > max_c
            n = float(math.floor(mag * 0.5)) * 2.0 if pwm.even_counts_only else float(
                math.floor(mag))
            fire_or_cut = n >= min_c
            if cut:
                new[a] = 0.0
            elif fire_or_cut:
                new[a] = math.copysign(mag - n, wa) if pwm.carry_rounding else 0.0
            else:
                new[a] = wa
            if fire_or_cut:
                k = self.plus[a] if wa > 0.0 else self.minus[a]
                counts[k] = int(min(n, max_c))
                if cut:
                    cuts[k] = saturated = True
        return ScalarStep(counts, new, saturated, 1.0, cuts)


def _one_as_batch(one: ScalarStep) -> SelectionStep:
    return SelectionStep(
        counts=np.array([one.counts], dtype=np.int64),
        state=np.array([one.state]),
        info=SelectionInfo(saturated=np.array([one.saturated]), scale=np.array([one.scale]),
                           cut=np.array([one.cut], dtype=bool)),
    )


def axis_pair_selection(axis_of: Sequence[str | None], pwm: PwmParams, *,
                        field: str = "thrusters") -> AxisPairSelection:
    """ETS-VI's pair-per-axis rule for an axis map (see :meth:`AxisPairSelection.from_axis_map`).
    """
    return AxisPairSelection.from_axis_map(axis_of, pwm, field=field)


# ------------------------------------------------------------------------------ minimum fuel
def _lp_rows(unit_torque: NDArray[np.float64], unit_force: NDArray[np.float64],
             zero_net_force: bool
             ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Equality rows of the LP in impulse variables, the map ``H`` of torque to right side, and
    the conditions the dropped rows put on the torque.

    Torque rows first, then (with zero net force) the force rows, each kept when it is
    independent of the rows kept so far (Gram-Schmidt, relative tolerance 1e-10): ``A`` (r x n)
    has full row rank and ``b = H T`` (``H``: the kept rows of ``[I3; 0]``). A dropped row
    ``a_d = lam' A`` gives ``a_d x = lam' H T``, which must equal its own right side ``h_d T``:
    the returned ``C`` (d x 3) holds ``h_d - lam' H``; a torque with ``C T != 0`` has no solution
    (e.g. a force component proportional to the roll torque: no roll torque with zero force).
    """
    full = np.vstack([unit_torque, unit_force]) if zero_net_force else unit_torque
    rhs = np.vstack([np.eye(3), np.zeros((3, 3))]) if zero_net_force else np.eye(3)
    kept: list[int] = []
    dropped: list[int] = []
    basis: list[NDArray[np.float64]] = []
    for i, row in enumerate(full):
        resid = row.copy()
        for q in basis:
            resid -= (q @ resid) * q
        norm = float(np.linalg.norm(resid))
        if norm > 1e-10 * max(float(np.linalg.norm(row)), 1e-300):
            kept.append(i)
            basis.append(resid / norm)
        else:
            dropped.append(i)
    a_eq, h = full[kept], rhs[kept]
    cond = np.zeros((len(dropped), 3))
    for d, i in enumerate(dropped):
        lam = np.linalg.lstsq(a_eq.T, full[i], rcond=None)[0]
        cond[d] = rhs[i] - lam @ h
    cond[np.abs(cond) <= 1e-9 * (1.0 + np.abs(cond).max(initial=0.0))] = 0.0
    return a_eq, h, cond


def _feasibility(a_eq: NDArray[np.float64], h: NDArray[np.float64], cond: NDArray[np.float64],
                 n: int, zero_net_force: bool, fld: str) -> None:
    """Every signed axis torque must be reachable (then every torque is: conic combination)."""
    from scipy.optimize import linprog

    how = " with zero net force" if zero_net_force else ""
    for i, label in enumerate(AXIS_LABELS):
        t = np.zeros(3)
        t[i // 2] = 1.0 if i % 2 == 0 else -1.0
        if np.any(cond @ t != 0.0):
            status = 2
        else:
            res = linprog(np.ones(n), A_eq=a_eq, b_eq=h @ t, bounds=(0, None), method="highs")
            status = res.status
            if status not in (0, 2):  # pragma: no cover - HiGHS on a 3- to 6-row LP
                raise RuntimeError(f"linprog failed on the {label} feasibility check: "
                                   f"{res.message}")
        if status == 2:
            raise ParameterError(
                fld, n, f"cannot produce a torque about {label}{how} (no non-negative "
                f"combination of the {n} thrusters gives it)", show_value=False)


def _dual_feasible_bases(a_eq: NDArray[np.float64], h: NDArray[np.float64], fld: str
                         ) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """All dual-feasible bases: (K, r) column indices, ``G_B = B^-1 H`` (K, r, 3), duals (K, r)."""
    r, n = a_eq.shape
    total = math.comb(n, r)
    if total > MAX_BASES:
        raise ParameterError(fld, n, f"too many thrusters for the vertex table: C({n}, {r}) = "
                             f"{total} bases to enumerate (limit {MAX_BASES})", show_value=False)
    out_b, out_g, out_y = [], [], []
    combos_iter = itertools.combinations(range(n), r)
    chunk = 20000
    while True:
        block = np.array(list(itertools.islice(combos_iter, chunk)), dtype=np.int64)
        if block.size == 0:
            break
        mats = a_eq[:, block].transpose(1, 0, 2)  # (M, r, r): column j = A[:, block[m, j]]
        sv = np.linalg.svd(mats, compute_uv=False)
        ok = sv[:, -1] > 1e-9 * sv[:, 0]
        if not np.any(ok):
            continue
        block, inv = block[ok], np.linalg.inv(mats[ok])
        y = inv.sum(axis=1)  # B^-T 1 (cost 1 per N s)
        reduced = 1.0 - y @ a_eq
        keep = reduced.min(axis=1) >= -_DUAL_TOL
        out_b.append(block[keep])
        out_g.append(inv[keep] @ h)
        out_y.append(y[keep])
    if not out_b or sum(len(b) for b in out_b) == 0:  # pragma: no cover - feasibility checked
        raise RuntimeError("no dual-feasible basis found")
    return np.concatenate(out_b), np.concatenate(out_g), np.concatenate(out_y)


def _face_rays(grid: int) -> NDArray[np.float64]:
    """Corner rays of the cube map, shape (6, grid + 1, grid + 1, 3): face f = (axis f // 2,
    sign + for even f), ``ray[f, i, j]`` has ``sign`` on the axis and ``-1 + 2 i / grid``,
    ``-1 + 2 j / grid`` on the other two axes (in increasing order)."""
    g = -1.0 + 2.0 * np.arange(grid + 1) / grid
    rays = np.empty((6, grid + 1, grid + 1, 3))
    for f in range(6):
        a = f // 2
        o1, o2 = (i for i in range(3) if i != a)
        rays[f, :, :, a] = 1.0 if f % 2 == 0 else -1.0
        rays[f, :, :, o1] = g[:, None]
        rays[f, :, :, o2] = g[None, :]
    return rays


def _cube_map(gmat: NDArray[np.float64], grid: int) -> list[tuple[int, ...]]:
    """Candidate bases of every cell (see the module docstring), best first."""
    norms = np.linalg.norm(gmat, axis=2, keepdims=True)
    gn = np.divide(gmat, norms, out=np.zeros_like(gmat), where=norms > 0)
    rays = _face_rays(grid)
    rays /= np.linalg.norm(rays, axis=3, keepdims=True)
    cells: list[tuple[int, ...]] = []
    for f in range(6):
        vals = np.einsum("krc,ijc->krij", gn, rays[f])  # (K, r, G+1, G+1) cosines
        corners = np.stack([vals[:, :, :-1, :-1], vals[:, :, 1:, :-1], vals[:, :, :-1, 1:],
                            vals[:, :, 1:, 1:]])
        cmin, cmax = corners.min(axis=0), corners.max(axis=0)  # (K, r, G, G)
        margin = cmin.min(axis=1).reshape(len(gmat), -1)  # (K, G*G)
        sure = margin >= -_BUILD_TOL
        excluded = (cmax < -_BUILD_TOL).any(axis=1).reshape(len(gmat), -1)
        best_sure = np.argmax(np.where(sure, margin, -np.inf), axis=0)  # first of the deepest
        for c in range(grid * grid):
            if sure[best_sure[c], c]:
                cells.append((int(best_sure[c]),))
                continue
            cand = np.flatnonzero(~excluded[:, c])
            if cand.size == 0:  # pragma: no cover - the cones cover every direction
                raise RuntimeError(f"no candidate basis for cube-map cell {f}, {c}")
            order = cand[np.argsort(-margin[cand, c], kind="stable")]
            cells.append(tuple(int(k) for k in order))
    return cells


@dataclass(frozen=True, eq=False)
class MinFuelSelection:
    """Minimum-fuel selection for any thruster layout, PWM per thruster (module docstring).

    Built once per layout (the table of optimal bases is computed in the constructor); each step
    then costs a cube-map lookup and one ``r x 3`` product per run, no LP solve.

    Parameters
    ----------
    unit_torque : array_like, shape (3, n)
        Torque on the body per newton of each thruster [N m / N] (``unit_torque_matrix``).
    unit_force : array_like, shape (3, n)
        Force on the body per newton [-] (``unit_force_matrix``, column ``-e_k``); used only with
        ``zero_net_force``.
    forces : array_like, shape (n,)
        Thrust the selection assumes for each thruster [N] (the nominal ones, > 0).
    pwm : PwmParams
        The PWM rules and the control period (``cycle_counts * count_s``) over which the torque is
        held. ``torque_at_max_counts`` is not used.
    zero_net_force : bool
        Also require ``sum_k x_k (-e_k) = 0`` (pure torque, no net force). Default False.
    grid : int
        Cells per cube-map face edge (>= 1, default 32); only the speed depends on it.
    field : str
        Key prefix of the errors (``thrusters``; per thruster ``thrusters[k].force``).

    Attributes
    ----------
    rank : int
        Number ``r`` of independent equality rows (3, or up to 6 with zero net force).
    bases : ndarray of int64, shape (K, r)
        The dual-feasible bases (thruster indices).
    gains : ndarray, shape (K, r, 3)
        Fractional counts per newton-metre of each basis thruster [counts / (N m)].

    Raises
    ------
    ParameterError
        ``thrusters: cannot produce a torque about -pitch ...`` when some signed axis torque (and
        so some torque) has no non-negative solution; ``thrusters[k].force`` for a bad force.
    """

    unit_torque: NDArray[np.float64]
    unit_force: NDArray[np.float64]
    forces: NDArray[np.float64]
    pwm: PwmParams
    _: dataclasses.KW_ONLY
    zero_net_force: bool = False
    grid: int = 32
    field: str = "thrusters"
    rank: int = dataclasses.field(init=False)
    bases: NDArray[np.int64] = dataclasses.field(init=False, repr=False)
    gains: NDArray[np.float64] = dataclasses.field(init=False, repr=False)
    _table: _VertexTable = dataclasses.field(init=False, repr=False)
    _consts: tuple[float, float, bool, bool] = dataclasses.field(init=False, repr=False)

    def __post_init__(self) -> None:
        fld = self.field
        if not isinstance(fld, str) or not fld:
            raise ParameterError("field", fld, "must be a non-empty string")
        ut = v.finite_array(f"{fld}.unit_torque", self.unit_torque, ndim=2)
        if ut.shape[0] != 3 or ut.shape[1] < 1:
            raise ParameterError(f"{fld}.unit_torque", ut.shape,
                                 f"expected 3 x n with n >= 1, got {ut.shape}", show_value=False)
        n = int(ut.shape[1])
        uf = v.matrix_shape(f"{fld}.unit_force", self.unit_force, (3, n))
        fr = v.finite_array(f"{fld}.force", self.forces)
        if fr.shape != (n,):
            raise ParameterError(f"{fld}.force", fr.shape, f"expected {n} forces, got {fr.shape}",
                                 show_value=False)
        for k, f in enumerate(fr.tolist()):
            if not f > 0.0:
                raise ParameterError(f"{fld}[{k}].force", f, "must be > 0")
        if not isinstance(self.pwm, PwmParams):
            raise ParameterError(f"{fld}.pwm", self.pwm, "must be a PwmParams")
        if not isinstance(self.zero_net_force, bool):
            raise ParameterError(f"{fld}.zero_net_force", self.zero_net_force,
                                 "must be true or false")
        g = self.grid
        if isinstance(g, bool) or not isinstance(g, int | np.integer) or not 1 <= g <= 256:
            raise ParameterError(f"{fld}.grid", g, "must be an integer in [1, 256]")
        for name, arr in (("unit_torque", ut), ("unit_force", uf), ("forces", fr)):
            arr = arr.copy()
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "grid", int(g))

        a_eq, h, cond = _lp_rows(ut, uf, self.zero_net_force)
        _feasibility(a_eq, h, cond, n, self.zero_net_force, fld)
        bases, gmat, _ = _dual_feasible_bases(a_eq, h, fld)
        # counts = x / (f count_s) with x = G T P  ->  G T cycle_counts / f
        gains = gmat * (float(self.pwm.cycle_counts) / fr[bases])[:, :, None]
        cells = _cube_map(gmat, int(g))
        bases.flags.writeable = False
        gains.flags.writeable = False
        object.__setattr__(self, "rank", int(a_eq.shape[0]))
        object.__setattr__(self, "bases", bases)
        object.__setattr__(self, "gains", gains)
        object.__setattr__(self, "_table", _VertexTable(bases, gains, cells, int(g), n))
        pwm = self.pwm
        object.__setattr__(self, "_consts", (float(max(pwm.min_counts, 1)), float(pwm.max_counts),
                                             pwm.even_counts_only, pwm.carry_rounding))

    # -------------------------------------------------------------------------- construction
    @classmethod
    def from_params(cls, params: ThrusterParams, pwm: PwmParams, *, zero_net_force: bool = False,
                    grid: int = 32, field: str = "thrusters") -> MinFuelSelection:
        """Build from :class:`ThrusterParams` (geometry and nominal forces)."""
        return cls(unit_torque_matrix(params), unit_force_matrix(params), params.nominal_forces,
                   pwm, zero_net_force=zero_net_force, grid=grid, field=field)

    @property
    def n_thrusters(self) -> int:
        """Number of thrusters ``n``."""
        return int(self.forces.shape[0])

    def initial_state(self, n_runs: int) -> NDArray[np.float64]:
        """Zero residue per thruster, shape (n_runs, n) [counts]."""
        return np.zeros((int(n_runs), self.n_thrusters))

    # -------------------------------------------------------------------------- the LP lookup
    def fractional_counts(self, torque_cmd: ArrayLike) -> NDArray[np.float64]:
        """Minimum-fuel on-times of each thruster for a torque held over the control period.

        Parameters
        ----------
        torque_cmd : array_like, shape (N, 3)
            Body torque [N m], roll, pitch, yaw.

        Returns
        -------
        ndarray, shape (N, n)
            On-time per thruster in (fractional, >= 0) counts of ``pwm.count_s``: the LP optimum
            ``t_k / count_s``, before the PWM rules. ``sum_k c_k count_s forces_k unit_torque[:,
            k] = torque_cmd * period`` to rounding.
        """
        tq = np.asarray(torque_cmd, dtype=float)
        if tq.ndim != 2 or tq.shape[1] != 3:
            raise ParameterError("torque_cmd", tq.shape, f"expected N x 3, got {tq.shape}",
                                 show_value=False)
        if not np.all(np.isfinite(tq)):
            raise ParameterError("torque_cmd", tq[~np.isfinite(tq)].flat[0], "must be finite")
        return self._table.solve(tq)

    def authority(self) -> NDArray[np.float64]:
        """Largest pure torque about each signed axis that fits one control period.

        Returns
        -------
        ndarray, shape (6,)
            [N m], in the order of :data:`AXIS_LABELS`: the torque whose minimum-fuel on-times
            put ``max_counts`` on the longest one. A layout may reach an axis only through the
            small cross-coupling of other thrusters (then this is small: check it when you load
            a layout).
        """
        dirs = np.repeat(np.eye(3), 2, axis=0) * np.tile([1.0, -1.0], 3)[:, None]
        return np.asarray(self.pwm.max_counts / self._table.solve(dirs).max(axis=1))

    def fractional_counts_one(self, torque_cmd: Sequence[float]) -> list[float]:
        """:meth:`fractional_counts` of one torque (3 floats [N m]) in plain Python (the same
        numbers as a row of the batch)."""
        t0, t1, t2 = _check_one([], torque_cmd, 0)[1]
        return self._table.solve_one(t0, t1, t2)

    # -------------------------------------------------------------------------- PWM per thruster
    def step(self, state: ArrayLike, torque_cmd: ArrayLike) -> SelectionStep:
        """One control cycle: minimum-fuel on-times, then the PWM rules per thruster.

        Parameters
        ----------
        state : array_like, shape (N, n)
            Residue per thruster [counts], >= 0 (zeros at start: :meth:`initial_state`).
        torque_cmd : array_like, shape (N, 3)
            Body torque command [N m], held over the control period.

        Returns
        -------
        SelectionStep
            Whole counts (N, n), the new residue (N, n), and ``info`` (saturation scale factor per
            run, thrusters at ``max_counts``).
        """
        res, tq = _check_step_inputs(state, torque_cmd, self.n_thrusters)
        if tq.shape[0] == 1:
            return _one_as_batch(self.step_one(res[0].tolist(), tq[0].tolist()))
        return per_thruster_pwm(res + self._table.solve(tq), self.pwm)


    def step_one(self, state: Sequence[float], torque_cmd: Sequence[float]) -> ScalarStep:
        """:meth:`step` for one run in plain Python (state: n floats; torque: 3 floats [N m])."""
        res, (t0, t1, t2) = _check_one(state, torque_cmd, self.n_thrusters)
        return self.step_one_unchecked(res, t0, t1, t2)

    def step_one_unchecked(self, state: Sequence[float], t0: float, t1: float, t2: float
                           ) -> ScalarStep:
        """:meth:`step_one` without its checks of the inputs, for a caller that holds them
        valid (``state``: n finite floats >= 0, the residue of the last call; the torque
        ``(t0, t1, t2)`` [N m]: finite floats)."""
        w = list(state)
        self._table.add_one(w, t0, t1, t2)
        min_c, max_c, even, carry = self._consts
        n_thr = len(w)
        wmax = max(w)
        if wmax < min_c:  # nothing fires (rule 3 on every thruster): the residue is w
            return _tuple_new(ScalarStep, ([0] * n_thr, w, False, 1.0, [False] * n_thr))
        scale = 1.0
        saturated = wmax > max_c
        if saturated:
            scale = max_c / wmax
            cut = [x == wmax for x in w]
            w = [max_c if x == wmax else x * scale for x in w]
        else:
            cut = [False] * n_thr
        counts = [0] * n_thr
        floor = math.floor
        for k, x in enumerate(w):  # w[k] is rewritten (new residue) after it is read
            if x >= min_c:
                # x <= max_counts (+ 1 ulp after scaling) and max_counts is even when
                # even_counts_only: n never exceeds max_counts
                n = float(floor(x * 0.5)) * 2.0 if even else float(floor(x))
                if n >= min_c:
                    counts[k] = int(n)
                    w[k] = x - n if carry else 0.0
        return _tuple_new(ScalarStep, (counts, w, saturated, scale, cut))


def per_thruster_pwm(w: NDArray[np.float64], pwm: PwmParams) -> SelectionStep:
    """The PWM rules per thruster on the pending counts ``w`` (N, n) [counts] (residue +
    request, >= 0): one saturation factor per run when the longest exceeds ``max_counts`` (the
    direction is kept), even or whole counts, the minimum width, the carried remainder. Used by
    :meth:`MinFuelSelection.step` and for a controller's direct per-thruster on-times."""
    max_c = float(pwm.max_counts)
    min_c = float(max(pwm.min_counts, 1))
    w = np.array(w, dtype=float)
    wmax = w.max(axis=1)
    sat = wmax > max_c
    scale = np.ones(w.shape[0])
    cut = np.zeros(w.shape, dtype=bool)
    if np.any(sat):
        scale[sat] = max_c / wmax[sat]
        top = w[sat] == wmax[sat, None]
        cut[sat] = top
        w[sat] = np.where(top, max_c, w[sat] * scale[sat, None])
    if pwm.even_counts_only:
        n = np.floor(w * 0.5) * 2.0
    else:
        n = np.floor(w)
    fire = n >= min_c
    width = np.where(fire, n, 0.0)  # n <= max_counts: see step_one
    if pwm.carry_rounding:
        new_res = np.where(fire, w - n, w)
    else:
        new_res = np.where(fire, 0.0, w)
    return SelectionStep(counts=width.astype(np.int64), state=new_res,
                         info=SelectionInfo(saturated=sat, scale=scale, cut=cut))


#: one basis for the plain-Python path: per basis thruster (index k, counts per N m of roll,
#: pitch, yaw torque)
_Basis = tuple[tuple[int, float, float, float], ...]


class _VertexTable:
    """Run-time tables of :class:`MinFuelSelection` (built once; never modified).

    ``solve`` (NumPy, N rows) and ``solve_one`` (plain Python) do the same floating-point
    operations in the same order, so their results are bit-identical.
    """

    __slots__ = ("bases", "gains", "grid", "hg", "n", "cand", "dense", "weights", "py_cells",
                 "limit")

    def __init__(self, bases: NDArray[np.int64], gains: NDArray[np.float64],
                 cells: list[tuple[int, ...]], grid: int, n: int) -> None:
        self.bases, self.gains, self.grid, self.hg, self.n = bases, gains, grid, 0.5 * grid, n
        k_bases = bases.shape[0]
        # candidates per cell, -1 padded; one more row (cell -1, the zero torque) holding the
        # all-zero basis k_bases
        width = max(len(c) for c in cells)
        cand = np.full((len(cells) + 1, width), -1, dtype=np.int64)
        for i, c in enumerate(cells):
            cand[i, :len(c)] = c
        cand[-1, 0] = k_bases
        # each basis as a dense (n, 3) gain matrix (zero rows off the basis), plus the zero one
        dense = np.zeros((k_bases + 1, n, 3))
        dense[np.arange(k_bases)[:, None], bases] = gains
        # cell = (f g + i) g + j = f g^2 + sum_c weights[axis, c] idx_c (see cells)
        weights = np.array([[0, grid, 1], [grid, 0, 1], [grid, 1, 0]], dtype=np.int64)
        for arr in (cand, dense, weights):
            arr.flags.writeable = False
        self.cand, self.dense, self.weights = cand, dense, weights
        py_bases: list[_Basis] = [
            tuple((int(k), r[0], r[1], r[2]) for k, r in zip(b, gn.tolist(), strict=True))
            for b, gn in zip(bases, gains, strict=True)]
        self.py_cells = tuple(tuple(py_bases[k] for k in c) for c in cells)
        # largest |torque component| [N m] whose counts cannot overflow (each of the 3 products
        # of a gain and a component stays below 1e300 / 3); above it a command is refused
        self.limit = 1e300 / (3.0 * max(float(np.abs(gains).max()), 1.0))

    def add_one(self, w: list[float], t0: float, t1: float, t2: float) -> None:
        """Add the fractional counts of one torque [N m] to ``w`` (n,), in place.

        The cube-map cell of the direction, then its basis (see the module docstring); the zero
        torque adds nothing.
        """
        a0 = t0 if t0 >= 0.0 else -t0
        a1 = t1 if t1 >= 0.0 else -t1
        a2 = t2 if t2 >= 0.0 else -t2
        if a0 >= a1 and a0 >= a2:
            if a0 == 0.0:
                return
            if a0 > self.limit:
                _overflow((t0, t1, t2))
            f, u, v = (0 if t0 > 0.0 else 1), t1 / a0, t2 / a0
        elif a1 >= a2:
            if a1 > self.limit:
                _overflow((t0, t1, t2))
            f, u, v = (2 if t1 > 0.0 else 3), t0 / a1, t2 / a1
        else:
            if a2 > self.limit:
                _overflow((t0, t1, t2))
            f, u, v = (4 if t2 > 0.0 else 5), t0 / a2, t1 / a2
        g, hg = self.grid, self.hg
        # |u|, |v| <= 1 (no overflow, even for subnormal torques): u hg + hg in [0, grid];
        # int() truncates toward 0 (the batch too)
        i = int(u * hg + hg)
        j = int(v * hg + hg)
        cands = self.py_cells[(f * g + (i if i < g else g - 1)) * g + (j if j < g else g - 1)]
        basis = cands[0] if len(cands) == 1 else _first_feasible(cands, t0, t1, t2)
        for k, g0, g1, g2 in basis:
            c = g0 * t0 + g1 * t1 + g2 * t2
            if c > 0.0:  # the batch adds where(c > 0, c, 0): the same number
                w[k] += c

    def solve_one(self, t0: float, t1: float, t2: float) -> list[float]:
        """Fractional counts (n,) of one torque (see :meth:`MinFuelSelection.fractional_counts`)."""
        out = [0.0] * self.n
        self.add_one(out, t0, t1, t2)
        return out

    def cells(self, tq: NDArray[np.float64]) -> NDArray[np.int64]:
        """The cube-map cell of every row of ``tq`` (N, 3), as :meth:`add_one` finds it; the zero
        torque gets the last cell (its basis is all zeros)."""
        mag = np.abs(tq)
        ax = np.argmax(mag, axis=1)  # first maximum: the tie order of add_one
        major = mag.max(axis=1)
        if major.size and float(major.max()) > self.limit:
            _overflow(tq[int(np.argmax(major))])
        zero = major == 0.0
        q = np.divide(tq, np.where(zero, 1.0, major)[:, None])
        g = self.grid
        # int(q_c hg + hg) of every component, q = t / max|t_c| (truncation toward 0, as int())
        # the major one has weight 0
        idx = np.minimum((q * self.hg + self.hg).astype(np.int64), g - 1)
        neg = np.take_along_axis(tq, ax[:, None], axis=1)[:, 0] <= 0.0
        cell = (2 * ax + neg) * (g * g) + (idx * self.weights[ax]).sum(axis=1)
        return np.where(zero, self.cand.shape[0] - 1, cell)

    def solve(self, tq: NDArray[np.float64]) -> NDArray[np.float64]:
        """Fractional counts (N, n) of every row of ``tq`` (N, 3) [N m]."""
        cand = self.cand[self.cells(tq)]  # (N, L); column 0 is always a basis
        t = tq[:, None, :]
        g = self.dense[cand[:, 0]]  # (N, n, 3)
        vals = g[..., 0] * t[..., 0] + g[..., 1] * t[..., 1] + g[..., 2] * t[..., 2]
        if cand.shape[1] > 1:
            # cells with several candidates whose first fails the test of _first_feasible
            # (entries off the basis are 0 and do not change its outcome): the plain-Python
            # search, row by row (a few per cent of the rows; the same numbers by construction)
            todo = np.flatnonzero(cand[:, 1] >= 0)
            todo = todo[~_feasible(vals[todo])]
            for row in todo.tolist():
                t0, t1, t2 = tq[row].tolist()
                vals[row] = self.solve_one(t0, t1, t2)
        return np.where(vals > 0.0, vals, 0.0)


def _feasible(vals: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Row test of :func:`_first_feasible`: ``min >= -_RUN_TOL * max``."""
    return np.asarray(vals.min(axis=1) >= -_RUN_TOL * vals.max(axis=1))


def _overflow(torque: Any) -> None:
    raise ParameterError("torque_cmd", [float(x) for x in torque],
                         "is too large (above 1e300 / 3 / the largest counts per N m)")


def _first_feasible(cands: Sequence[_Basis], t0: float, t1: float, t2: float) -> _Basis:
    for cand in cands:
        vals = [g0 * t0 + g1 * t1 + g2 * t2 for _, g0, g1, g2 in cand]
        if min(vals) >= -_RUN_TOL * max(vals):
            return cand
    raise RuntimeError(  # pragma: no cover - the candidate lists cover every direction
        f"no feasible basis among {len(cands)} candidates for torque {(t0, t1, t2)}")


def min_fuel_selection(unit_torque: ArrayLike, unit_force: ArrayLike, forces: ArrayLike,
                       pwm: PwmParams, *, zero_net_force: bool = False, grid: int = 32,
                       field: str = "thrusters") -> MinFuelSelection:
    """Build the minimum-fuel rule from simple inputs (see :class:`MinFuelSelection`).

    Parameters
    ----------
    unit_torque : array_like, shape (3, n)
        Torque per newton of each thruster [N m / N].
    unit_force : array_like, shape (3, n)
        Force on the body per newton [-] (``-exhaust``).
    forces : array_like, shape (n,)
        Nominal thrust [N].
    pwm : PwmParams
        PWM rules; the control period is ``pwm.cycle_counts * pwm.count_s``.
    zero_net_force : bool, optional
    grid : int, optional
    field : str, optional
        Error key prefix, default ``thrusters``.
    """
    return MinFuelSelection(np.asarray(unit_torque, dtype=float),
                            np.asarray(unit_force, dtype=float), np.asarray(forces, dtype=float),
                            pwm, zero_net_force=zero_net_force, grid=grid, field=field)


def linprog_on_times(unit_torque: ArrayLike, unit_force: ArrayLike, forces: ArrayLike,
                     torque_cmd: ArrayLike, period_s: float, *,
                     zero_net_force: bool = False) -> NDArray[np.float64]:
    """Reference: the minimum-fuel on-times of one command, solved by ``scipy.optimize.linprog``.

    Minimises ``sum_k f_k t_k`` subject to ``sum_k t_k f_k u_k = T P``, ``t >= 0`` and, with
    ``zero_net_force``, ``sum_k t_k f_k (-e_k) = 0`` (HiGHS, in the impulses ``f_k t_k`` on the
    independent equality rows).

    Parameters
    ----------
    unit_torque, unit_force : array_like, shape (3, n)
        [N m / N] and [-] per newton.
    forces : array_like, shape (n,)
        [N].
    torque_cmd : array_like, shape (3,)
        [N m].
    period_s : float
        Period ``P`` over which the torque is held [s].

    Returns
    -------
    ndarray, shape (n,)
        On-times [s] (not limited to the period).

    Raises
    ------
    ParameterError
        ``torque_cmd`` if no non-negative solution exists.
    """
    from scipy.optimize import linprog

    f = np.asarray(forces, dtype=float)
    # in impulses x = f t (cost sum x), on the independent rows (redundant equality rows, as a
    # zero-net-force layout whose forces span a plane has, can make HiGHS report infeasible)
    a_eq, h, cond = _lp_rows(np.asarray(unit_torque, dtype=float),
                             np.asarray(unit_force, dtype=float), zero_net_force)
    tp = np.asarray(torque_cmd, dtype=float) * float(period_s)
    res = linprog(np.ones(f.shape[0]), A_eq=a_eq, b_eq=h @ tp, bounds=(0, None), method="highs")
    if np.abs(cond @ tp).max(initial=0.0) > 1e-9 * np.abs(tp).max():
        raise ParameterError("torque_cmd", np.asarray(torque_cmd).tolist(),
                             "has no thruster solution with zero net force")
    if res.status != 0:
        raise ParameterError("torque_cmd", np.asarray(torque_cmd).tolist(),
                             f"has no non-negative thruster solution ({res.message})")
    return np.asarray(res.x, dtype=float) / f
