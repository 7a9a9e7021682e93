"""Robust tuning of the swing compensator K1, K2, K3.

Problem. Given an uncertainty range of one plant parameter (the swing frequency, I_G, r or l),
sampled at ``samples`` points over ``nominal * [1 - spread, 1 + spread]``, choose the compensator
G_c(s) = (s^2 + K1 s + K2 (1 - K3)) / (s^2 + K1 s + K2) that maximises the **worst-case damping
ratio** of the closed elevation loop over the samples, subject to the **tracking-error
requirement** |thetaE/thetaS (j w1)| <= ``error_db_max`` dB at the long-period line-pendulum
frequency w1 = sqrt(g/l), also for every sample.

The damping counted is min(-Re p / |p|) over the closed-loop roots p, except (full form only) the
line-pendulum pair with natural frequency below 1.5 w1: the elevation loop cannot move it (it sits
on a near-exact pole-zero dipole of the loop), so no compensator changes it. That minimum is the
swing branch's damping whenever the swing branch is the least damped one, and it also keeps the
compensator from spoiling the other branches.

"swing_frequency" scales the gondola swing frequency sqrt(M g r / I_G) by a factor f through
I_G -> I_G / f^2 (the same convention as the designer's robustness overlay).

Method. Search variables (w_c = sqrt(K2) [rad/s], zeta_c = K1 / (2 w_c) [-], K3 [-]) inside
bounds around the nominal swing frequency; SciPy's differential evolution with a seeded
generator, the requirement as an exact penalty (1 damping unit per dB of violation), then a
Nelder-Mead polish. Closed-loop roots are eigenvalues of the companion matrices, batched over
the samples.

The trade-off: a wider straddle (larger K3) tolerates larger frequency errors but lowers the
loop gain at low frequency (G_c(0) = 1 - K3), which costs tracking at w1. :func:`tradeoff_sweep`
re-runs the tuner over a list of requirements and reports best worst-case damping against the
requirement (the Pareto front of the two goals).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from flexctl._validate import finite, in_open_interval, one_of, positive
from flexctl.balloon import model
from flexctl.balloon.compensator import Compensator
from flexctl.balloon.params import BalloonParams
from flexctl.errors import ParameterError

__all__ = [
    "UNCERTAIN_PARAMETERS",
    "DEFAULT_TUNING_CALL",
    "DEFAULT_TUNING_CALLS",
    "TuningResult",
    "TradeOffSweep",
    "uncertain_params",
    "robust_metrics",
    "tune_robust",
    "tradeoff_sweep",
]

UNCERTAIN_PARAMETERS: tuple[str, ...] = ("swing_frequency", "I_G", "r", "l")

#: The exact calls that produced the presets' default compensators
#: (:data:`flexctl.balloon.params.DEFAULT_COMPENSATORS`). The ground test (l = 8 m) puts the
#: line-pendulum frequency at 1.1 rad/s, where -20 dB is out of reach even without compensator
#: (-17.4 dB), so its requirement is -15 dB; it is tuned on the full model (the short line
#: moves the swing pair noticeably).
DEFAULT_TUNING_CALLS: dict[str, str] = {
    "30cm": (
        'tune_robust(preset("30cm"), spread=0.03, kc=5.0, form="simplified", '
        'parameter="swing_frequency", samples=9, error_db_max=-20.0, seed=1)'
    ),
    "ground-test": (
        'tune_robust(preset("ground-test"), spread=0.03, kc=5.0, form="full", '
        'parameter="swing_frequency", samples=9, error_db_max=-15.0, seed=1)'
    ),
}
DEFAULT_TUNING_CALL = DEFAULT_TUNING_CALLS["30cm"]


def uncertain_params(
    p: BalloonParams, parameter: str, spread: float, samples: int
) -> tuple[NDArray[np.float64], tuple[BalloonParams, ...]]:
    """Sampled parameter sets ``(factors, params)`` over ``1 -+ spread`` of ``parameter``."""
    one_of("tuning.parameter", parameter, UNCERTAIN_PARAMETERS)
    spread = in_open_interval("tuning.spread", spread, -1e-300, 1.0)
    if not isinstance(samples, int) or isinstance(samples, bool) or samples < 1:
        raise ParameterError("tuning.samples", samples, "must be an integer >= 1")
    factors = np.linspace(1.0 - spread, 1.0 + spread, samples) if samples > 1 else np.ones(1)
    out = []
    for f in factors:
        if parameter == "swing_frequency":
            out.append(p.replace(I_G=p.I_G / f**2))
        else:
            out.append(p.replace(**{parameter: getattr(p, parameter) * f}))
    return factors, tuple(out)


@dataclass(frozen=True)
class _Problem:
    nums: NDArray[np.float64]  # (S, m) plant-loop numerators at kc, padded
    dens: NDArray[np.float64]  # (S, n)
    w1: NDArray[np.float64]  # (S,)
    exclude_below: NDArray[np.float64]  # (S,) natural frequency below which roots are ignored


def _problem(params: Sequence[BalloonParams], kc: float, form: str) -> _Problem:
    nums, dens, w1, excl = [], [], [], []
    for q in params:
        num, den = model.loop_polynomials(q, kc, None, form)  # type: ignore[arg-type]
        num = np.concatenate([np.zeros(den.size - num.size), num]) / den[0]
        nums.append(num)
        dens.append(den / den[0])
        w1.append(q.w1)
        excl.append(1.5 * q.w1 if form == "full" else 0.0)
    return _Problem(np.array(nums), np.array(dens), np.array(w1), np.array(excl))


def _batched_roots(polys: NDArray[np.float64]) -> NDArray[Any]:
    """Roots of monic polynomials (rows, highest power first) as companion eigenvalues."""
    S, n1 = polys.shape
    n = n1 - 1
    comp = np.zeros((S, n, n))
    comp[:, 0, :] = -polys[:, 1:]
    comp[:, np.arange(1, n), np.arange(n - 1)] = 1.0
    return np.linalg.eigvals(comp)


def _mul_quadratic(a: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rows of ``a`` (polynomials, highest power first) times the quadratic ``q``."""
    S, n = a.shape
    out = np.zeros((S, n + 2))
    for k in range(3):
        out[:, k : k + n] += q[k] * a
    return out


def _horner(a: NDArray[np.float64], s: NDArray[Any]) -> NDArray[Any]:
    """Row-wise polynomial values ``a[i](s[i])``."""
    out = np.zeros(a.shape[0], dtype=complex)
    for k in range(a.shape[1]):
        out = out * s + a[:, k]
    return out


def _metrics(
    prob: _Problem, K1: float, K2: float, K3: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per-sample (worst damping ratio, error dB at w1)."""
    cn = np.array([1.0, K1, K2 * (1.0 - K3)])
    cd = np.array([1.0, K1, K2])
    char = _mul_quadratic(prob.dens, cd) + _mul_quadratic(prob.nums, cn)
    roots = _batched_roots(char)
    wn = np.abs(roots)
    zeta = np.where(wn > 0, -roots.real / np.where(wn > 0, wn, 1.0), 0.0)
    zeta = np.where(wn < prob.exclude_below[:, None], np.inf, zeta)
    worst = np.min(zeta, axis=1)
    s = 1j * prob.w1
    L = _horner(prob.nums, s) * np.polyval(cn, s) / (_horner(prob.dens, s) * np.polyval(cd, s))
    err_db = 20.0 * np.log10(np.abs(1.0 / (1.0 + L)))
    return worst, err_db


def robust_metrics(
    p: BalloonParams,
    compensator: Compensator | None,
    *,
    kc: float = 5.0,
    form: str = "simplified",
    parameter: str = "swing_frequency",
    spread: float = 0.2,
    samples: int = 9,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``(factors, worst damping per sample, error dB at w1 per sample)`` of a compensator."""
    factors, params = uncertain_params(p, parameter, spread, samples)
    prob = _problem(params, kc, one_of("model.form", form, model.FORMS))
    c = compensator.as_tuple() if compensator is not None else (1.0, 1.0, 0.0)
    # G_c = 1 when K3 = 0 (numerator equals denominator)
    worst, err = _metrics(prob, *c)
    return factors, worst, err


@dataclass(frozen=True)
class TuningResult:
    """Result of :func:`tune_robust`.

    Attributes
    ----------
    compensator : Compensator
        Tuned K1 [rad/s], K2 [rad^2/s^2], K3 [-].
    worst_damping : float
        Worst-case closed-loop damping ratio over the samples [-] (negative: some sample unstable).
    error_db : float
        Worst-case tracking error |thetaE/thetaS| at w1 over the samples [dB].
    error_db_max : float
        The requirement [dB].
    feasible : bool
        Requirement met (within 1e-3 dB) and every sample stable (worst damping > 0).
    requirement_active : bool
        The requirement binds (error within 0.05 dB of it): robustness is limited by tracking.
    factors : ndarray
        Sampled parameter factors.
    damping_per_sample, error_db_per_sample : ndarray
        Per-sample worst damping [-] and error [dB].
    parameter : str
    spread : float
    kc : float
    form : str
    uncompensated_worst_damping : float
        The same worst case without compensator, for comparison.
    """

    compensator: Compensator
    worst_damping: float
    error_db: float
    error_db_max: float
    feasible: bool
    requirement_active: bool
    factors: NDArray[np.float64]
    damping_per_sample: NDArray[np.float64]
    error_db_per_sample: NDArray[np.float64]
    parameter: str
    spread: float
    kc: float
    form: str
    uncompensated_worst_damping: float


def tune_robust(
    p: BalloonParams,
    *,
    spread: float = 0.2,
    kc: float = 5.0,
    form: str = "simplified",
    parameter: str = "swing_frequency",
    samples: int = 9,
    error_db_max: float = -20.0,
    seed: int = 1,
    maxiter: int = 200,
) -> TuningResult:
    """Choose K1, K2, K3 maximising worst-case damping subject to the tracking requirement.

    Parameters
    ----------
    p : BalloonParams
        Nominal plant.
    spread : float
        Relative half-width of the uncertainty range, in [0, 1).
    kc : float
        Loop gain K_c [-].
    form : {"simplified", "full"}
        Loop model.
    parameter : {"swing_frequency", "I_G", "r", "l"}
        Uncertain parameter.
    samples : int
        Number of samples over the range (endpoints included).
    error_db_max : float
        Requirement on |thetaE/thetaS| at w1 = sqrt(g/l) [dB], for every sample.
    seed : int
        Seed of the differential-evolution generator (reproducible result).
    maxiter : int
        Differential-evolution generations.
    """
    kc = positive("kc", kc)
    req = finite("tuning.error_db_max", error_db_max)
    form = one_of("model.form", form, model.FORMS)
    factors, params = uncertain_params(p, parameter, spread, samples)
    prob = _problem(params, kc, form)
    w_s = 2.0 * np.pi / model.swing_periods(p).short_exact
    bounds = [(0.5 * w_s, 2.5 * w_s), (0.01, 1.0), (1e-3, 0.95)]

    def unpack(x: NDArray[np.float64]) -> tuple[float, float, float]:
        wc, zc, k3 = float(x[0]), float(x[1]), float(x[2])
        return 2.0 * zc * wc, wc * wc, k3

    def cost(x: NDArray[np.float64]) -> float:
        lo = np.array([b[0] for b in bounds])
        hi = np.array([b[1] for b in bounds])
        if np.any(x < lo) or np.any(x > hi):
            return 1e3
        worst, err = _metrics(prob, *unpack(x))
        return float(-np.min(worst) + max(0.0, float(np.max(err)) - req))

    de = scipy.optimize.differential_evolution(
        cost,
        bounds,
        rng=np.random.default_rng(seed),
        maxiter=maxiter,
        tol=1e-10,
        polish=False,
        popsize=20,
    )
    nm = scipy.optimize.minimize(
        cost, de.x, method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 4000}
    )
    x = nm.x if nm.fun <= de.fun else de.x
    K1, K2, K3 = unpack(x)
    comp = Compensator(K1, K2, K3)
    worst, err = _metrics(prob, K1, K2, K3)
    w0, _e0 = _metrics(prob, 1.0, 1.0, 0.0)
    wd, ed = float(np.min(worst)), float(np.max(err))
    return TuningResult(
        compensator=comp,
        worst_damping=wd,
        error_db=ed,
        error_db_max=req,
        feasible=bool(ed <= req + 1e-3 and wd > 0.0),
        requirement_active=bool(abs(ed - req) <= 0.05),
        factors=factors,
        damping_per_sample=worst,
        error_db_per_sample=err,
        parameter=parameter,
        spread=float(spread),
        kc=kc,
        form=form,
        uncompensated_worst_damping=float(np.min(w0)),
    )


@dataclass(frozen=True)
class TradeOffSweep:
    """Best worst-case damping against the tracking requirement (Pareto-like front).

    Attributes
    ----------
    requirements_db : ndarray
        Requirements tried [dB].
    results : tuple of TuningResult
        One tuned result per requirement.
    """

    requirements_db: NDArray[np.float64]
    results: tuple[TuningResult, ...]

    @property
    def worst_damping(self) -> NDArray[np.float64]:
        """Best achievable worst-case damping per requirement [-]."""
        return np.array([r.worst_damping for r in self.results])

    @property
    def error_db(self) -> NDArray[np.float64]:
        """Achieved worst-case error per requirement [dB]."""
        return np.array([r.error_db for r in self.results])

    @property
    def conflict(self) -> bool:
        """True if a stricter requirement costs damping (the two goals conflict)."""
        d = self.worst_damping
        order = np.argsort(self.requirements_db)
        return bool(np.any(np.diff(d[order]) > 1e-4))


def tradeoff_sweep(
    p: BalloonParams,
    requirements_db: Sequence[float] = (-10.0, -14.0, -17.0, -20.0, -23.0, -26.0),
    **kwargs: object,
) -> TradeOffSweep:
    """Run :func:`tune_robust` for each requirement (other arguments passed through)."""
    reqs = np.array([finite("tuning.requirements_db", r) for r in requirements_db])
    if reqs.size == 0:
        raise ParameterError("tuning.requirements_db", [], "must not be empty")
    results = tuple(tune_robust(p, error_db_max=float(r), **kwargs) for r in reqs)  # type: ignore[arg-type]
    return TradeOffSweep(requirements_db=reqs, results=results)
