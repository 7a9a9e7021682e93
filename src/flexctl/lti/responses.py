"""Step and impulse responses from closed-loop roots and residues (source eqs. (23)-(24)).

A proper SISO transfer function is split into partial fractions,

    H(s) = d + sum_i A_i / (s - p_i)                                            (23)

so that its impulse and step responses are sums of residue exponentials,

    h(t) = sum_i A_i exp(p_i t)                  (the d delta(t) term is left out)
    y(t) = d + sum_i A_i (exp(p_i t) - 1) / p_i  (A_i t for a pole at p_i = 0)  (24)

Repeated or nearly repeated roots make the residues large and of alternating sign, and the sum
loses accuracy by cancellation. Clustering rule (documented threshold): two roots p_i, p_j are a
cluster when

    |p_i - p_j| <= cluster_rtol * max(|p_i|, |p_j|, 1e-6 * rho),   cluster_rtol = 1e-3 default,

with rho the largest root magnitude. With a relative gap delta the residues grow like 1/delta and
the root errors of a near-double root like eps/delta, so the residue sum keeps about
eps/delta^2 ~ 1e-10 relative accuracy at the threshold. Inside the threshold (or when the modal
matrix of a state-space input is ill-conditioned, condition number > 1e8) the responses are
computed instead from the matrix exponential of a state-space realisation. The same fallback
is taken when the residue terms cancel heavily even without a cluster: when the cancellation
ratio max_t sum_i |A_i term_i(t)| / max_t |y(t)| exceeds 100 (root and residue errors of order
1e-12 are then amplified beyond the 1e-10 level):

    y(t) = C [expm(t [[A, B], [0, 0]])]_{12} + D,     h(t) = C expm(t A) B.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import control
import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from flexctl._validate import finite_array, positive
from flexctl.errors import ParameterError

__all__ = [
    "PartialFractions",
    "TimeResponse",
    "partial_fractions",
    "residue_impulse",
    "residue_step",
    "step_response",
    "impulse_response",
    "DEFAULT_CLUSTER_RTOL",
]

#: Default relative gap below which two roots count as (nearly) repeated.
DEFAULT_CLUSTER_RTOL = 1e-3
_COND_LIMIT = 1e8
#: Largest accepted cancellation ratio max_t sum_i |term_i(t)| / max_t |y(t)|.
_CANCEL_LIMIT = 100.0

Method = Literal["residues", "expm"]


@dataclass(frozen=True)
class PartialFractions:
    """Partial-fraction form ``H(s) = direct + sum residues[i] / (s - poles[i])``.

    Attributes
    ----------
    poles : ndarray of complex, shape (n,)
        Roots of the denominator [rad/s].
    residues : ndarray of complex, shape (n,)
        Residue A_i at each pole (units of H times rad/s).
    direct : float
        Direct feed-through d = H(inf).
    clustered : bool
        True when some roots are (nearly) repeated by the clustering rule; the residues are then
        not computed (left at zero) and the responses use the matrix exponential.
    min_relative_gap : float
        Smallest pairwise gap |p_i - p_j| / max(|p_i|, |p_j|, 1e-6 rho) (inf for n < 2).
    """

    poles: NDArray[np.complex128]
    residues: NDArray[np.complex128]
    direct: float
    clustered: bool
    min_relative_gap: float


@dataclass(frozen=True)
class TimeResponse:
    """A SISO time response.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time [s].
    y : ndarray, shape (N,)
        Output (units of the system output per unit input, or per unit impulse area).
    method : {"residues", "expm"}
        How it was computed.
    poles : ndarray of complex
        Poles of the system [rad/s].
    """

    t: NDArray[np.float64]
    y: NDArray[np.float64]
    method: Method
    poles: NDArray[np.complex128]


def _relative_gaps(poles: NDArray[np.complex128]) -> float:
    n = poles.size
    if n < 2:
        return float("inf")
    rho = float(np.max(np.abs(poles)))
    floor = 1e-6 * rho if rho > 0 else 1.0
    diff = np.abs(poles[:, None] - poles[None, :])
    scale = np.maximum(np.maximum(np.abs(poles)[:, None], np.abs(poles)[None, :]), floor)
    rel = diff / scale
    rel[np.diag_indices(n)] = np.inf
    return float(np.min(rel))


def _polish_roots(
    den: NDArray[np.float64], roots: NDArray[np.complex128]
) -> NDArray[np.complex128]:
    """Two Newton steps on each simple root of ``den`` (highest power first)."""
    dden = np.polyder(den)
    out = roots.copy()
    for _ in range(2):
        f = np.polyval(den, out)
        fp = np.polyval(dden, out)
        ok = np.abs(fp) > 0
        step = np.zeros_like(out)
        step[ok] = f[ok] / fp[ok]
        # accept a step only if it reduces the residual
        trial = out - step
        better = np.abs(np.polyval(den, trial)) < np.abs(f)
        out = np.where(better, trial, out)
    return out


def partial_fractions(
    num: ArrayLike, den: ArrayLike, *, cluster_rtol: float = DEFAULT_CLUSTER_RTOL
) -> PartialFractions:
    """Partial fractions of ``num(s)/den(s)`` (coefficients highest power first).

    Parameters
    ----------
    num, den : array_like
        Real polynomial coefficients; ``deg num <= deg den`` (proper).
    cluster_rtol : float
        Relative gap below which roots count as repeated (see the module docstring).

    Raises
    ------
    ParameterError
        For non-finite coefficients, a zero denominator or an improper function.
    """
    n_ = np.trim_zeros(finite_array("num", num, ndim=1), "f")
    d_ = np.trim_zeros(finite_array("den", den, ndim=1), "f")
    positive("cluster_rtol", cluster_rtol)
    if d_.size == 0:
        raise ParameterError("den", list(np.asarray(den)), "must not be the zero polynomial")
    if n_.size == 0:
        n_ = np.zeros(1)
    if n_.size > d_.size:
        raise ParameterError("num", list(n_), "degree must not exceed the denominator's (proper)")
    lead = d_[0]
    n_, d_ = n_ / lead, d_ / lead
    direct = 0.0
    if n_.size == d_.size:
        direct = float(n_[0])
        n_ = (n_ - direct * d_)[1:]
        if n_.size == 0:
            n_ = np.zeros(1)
    poles = np.roots(d_).astype(complex)
    gap = _relative_gaps(poles)
    clustered = gap <= cluster_rtol
    residues = np.zeros(poles.size, dtype=complex)
    if poles.size and not clustered:
        poles = _polish_roots(d_, poles)
        # D'(p_i) = prod_{j != i} (p_i - p_j) for a monic D: no cancellation in Horner sums
        diff = poles[:, None] - poles[None, :]
        diff[np.diag_indices(poles.size)] = 1.0
        residues = np.polyval(n_, poles) / np.prod(diff, axis=1)
    return PartialFractions(
        poles=poles,
        residues=residues,
        direct=direct,
        clustered=bool(clustered),
        min_relative_gap=gap,
    )


def residue_impulse(
    t: NDArray[np.float64], poles: NDArray[np.complex128], residues: NDArray[np.complex128]
) -> NDArray[np.float64]:
    """Impulse response ``sum_i A_i exp(p_i t)`` (real part) at times ``t`` [s]."""
    e = np.exp(np.outer(t, poles))
    return np.real(e @ residues)


def residue_step(
    t: NDArray[np.float64],
    poles: NDArray[np.complex128],
    residues: NDArray[np.complex128],
    direct: float = 0.0,
) -> NDArray[np.float64]:
    """Step response ``d + sum_i A_i (exp(p_i t) - 1)/p_i`` (``A_i t`` where p_i = 0)."""
    return direct + np.real(_step_phi(t, poles) @ residues)


def _step_phi(t: NDArray[np.float64], poles: NDArray[np.complex128]) -> NDArray[Any]:
    """(exp(p t) - 1)/p for every (t, p), computed as t expm1(x)/x (stable for small x)."""
    tp = np.outer(t, poles)
    with np.errstate(invalid="ignore", divide="ignore"):
        phi = np.where(np.abs(tp) > 0, np.expm1(tp) / np.where(tp == 0, 1.0, tp), 1.0)
    return phi * t[:, None]


def _as_time(t: ArrayLike) -> NDArray[np.float64]:
    arr = finite_array("t", t, ndim=1)
    if arr.size == 0:
        raise ParameterError("t", [], "must contain at least one time")
    if np.any(arr < 0):
        raise ParameterError("t", float(np.min(arr)), "times must be >= 0")
    return arr


def _siso(sys: Any) -> control.LTI:
    if not isinstance(sys, control.TransferFunction | control.StateSpace):
        raise ParameterError("sys", type(sys).__name__, "must be a TransferFunction or StateSpace")
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise ParameterError("sys", (sys.noutputs, sys.ninputs), "must be SISO", show_value=False)
    if not sys.isctime():
        raise ParameterError("sys", sys.dt, "must be continuous-time")
    return sys


def _expm_response(sys: control.LTI, t: NDArray[np.float64], kind: str) -> NDArray[np.float64]:
    ss = control.ss(sys)
    A, B, C, D = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D))
    n = A.shape[0]
    if n == 0:
        return np.full(t.shape, float(D[0, 0]) if kind == "step" else 0.0)
    if kind == "impulse":
        Mx, z0 = A, B[:, 0]
    else:
        Mx = np.zeros((n + 1, n + 1))
        Mx[:n, :n] = A
        Mx[:n, n:] = B
        z0 = np.zeros(n + 1)
        z0[n] = 1.0
    Z = _expm_orbit(Mx, z0, t)
    y = Z[:, :n] @ C[0]
    return y if kind == "impulse" else y + float(D[0, 0])


def _expm_orbit(
    Mx: NDArray[np.float64], z0: NDArray[np.float64], t: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Rows expm(t_k Mx) z0. On a uniform grid: one expm per step, propagated (error grows
    like k eps); otherwise one expm per time."""
    dt = np.diff(t)
    if t.size > 2 and np.all(dt > 0) and np.max(np.abs(dt - dt[0])) <= 1e-12 * abs(dt[0]):
        Z = np.empty((t.size, z0.size))
        Z[0] = scipy.linalg.expm(t[0] * Mx) @ z0
        step = scipy.linalg.expm(dt[0] * Mx)
        for k in range(1, t.size):
            Z[k] = step @ Z[k - 1]
        return Z
    return np.array([scipy.linalg.expm(tk * Mx) @ z0 for tk in t])


def _modal(sys: control.StateSpace) -> tuple[PartialFractions, float]:
    A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    lam, V = np.linalg.eig(A)
    cond = float(np.linalg.cond(V)) if lam.size else 1.0
    if lam.size == 0 or not np.isfinite(cond) or cond > _COND_LIMIT:
        return (
            PartialFractions(
                lam.astype(complex),
                np.zeros_like(lam, dtype=complex),
                float(D[0, 0]),
                True,
                _relative_gaps(lam.astype(complex)),
            ),
            cond,
        )
    W = np.linalg.solve(V, B)
    res = (C @ V).ravel() * W.ravel()
    return (
        PartialFractions(
            lam.astype(complex),
            res.astype(complex),
            float(D[0, 0]),
            False,
            _relative_gaps(lam.astype(complex)),
        ),
        cond,
    )


def _response(sys: Any, t: ArrayLike, kind: str, cluster_rtol: float) -> TimeResponse:
    sys = _siso(sys)
    tt = _as_time(t)
    positive("cluster_rtol", cluster_rtol)
    if isinstance(sys, control.TransferFunction):
        pf = partial_fractions(sys.num[0][0], sys.den[0][0], cluster_rtol=cluster_rtol)
        clustered = pf.clustered
    else:
        pf, _cond = _modal(sys)
        clustered = pf.clustered or pf.min_relative_gap <= cluster_rtol
    if clustered:
        y = _expm_response(sys, tt, kind)
        return TimeResponse(t=tt, y=y, method="expm", poles=pf.poles)
    if kind == "impulse":
        y = residue_impulse(tt, pf.poles, pf.residues)
        bound = np.abs(np.exp(np.outer(tt, pf.poles))) @ np.abs(pf.residues)
    else:
        y = residue_step(tt, pf.poles, pf.residues, pf.direct)
        bound = abs(pf.direct) + np.abs(_step_phi(tt, pf.poles)) @ np.abs(pf.residues)
    # cancellation ratio: how much larger the individual terms are than the response
    peak = float(np.max(np.abs(y)))
    ratio = float(np.max(bound)) / peak if peak > 0 else (np.inf if np.max(bound) > 0 else 1.0)
    if ratio > _CANCEL_LIMIT:
        y = _expm_response(sys, tt, kind)
        return TimeResponse(t=tt, y=y, method="expm", poles=pf.poles)
    return TimeResponse(t=tt, y=y, method="residues", poles=pf.poles)


def step_response(
    sys: control.TransferFunction | control.StateSpace,
    t: ArrayLike,
    *,
    cluster_rtol: float = DEFAULT_CLUSTER_RTOL,
) -> TimeResponse:
    """Unit-step response of a SISO continuous-time system from its roots and residues.

    Parameters
    ----------
    sys : control.TransferFunction or control.StateSpace
        Proper SISO system.
    t : array_like
        Times [s], >= 0, any spacing.
    cluster_rtol : float
        Clustering threshold for the matrix-exponential fallback (module docstring).
    """
    return _response(sys, t, "step", cluster_rtol)


def impulse_response(
    sys: control.TransferFunction | control.StateSpace,
    t: ArrayLike,
    *,
    cluster_rtol: float = DEFAULT_CLUSTER_RTOL,
) -> TimeResponse:
    """Unit-impulse response (without the direct term's delta) from roots and residues.

    Parameters as in :func:`step_response`.
    """
    return _response(sys, t, "impulse", cluster_rtol)
