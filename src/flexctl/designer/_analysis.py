"""Bridge from the designer to the analysis library (root locus, responses, frequency).

Every number the designer shows comes from here: the root locus and the ``at(s)`` query from
:mod:`flexctl.rlocus`, step responses from :mod:`flexctl.lti.responses`, frequency responses and
margins from :mod:`flexctl.lti.frequency`. The designer's drawing code never computes them itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "LocusLines",
    "LocusPick",
    "locus",
    "pick",
    "closed_loop_poles",
    "step",
    "loop_frequency",
    "margins",
]

Poly = tuple[float, ...]


@dataclass(frozen=True)
class LocusLines:
    """Root-locus branches of ``1 + K L(s) = 0`` for ``K >= 0``.

    Attributes
    ----------
    gains : ndarray, shape (N,)
        Loop gains, increasing from 0.
    roots : ndarray, shape (N, n), complex
        Column ``j`` is branch ``j`` (rad/s).
    open_loop_poles, open_loop_zeros : ndarray, complex
        Of ``L(s)`` (rad/s).
    """

    gains: NDArray[np.float64]
    roots: NDArray[np.complex128]
    open_loop_poles: NDArray[np.complex128]
    open_loop_zeros: NDArray[np.complex128]


@dataclass(frozen=True)
class LocusPick:
    """Result of a click on the s-plane: the gain there and the closed-loop poles at that gain.

    Attributes
    ----------
    s : complex
        The clicked point (rad/s).
    gain : float
        Loop gain ``K`` at the locus point nearest to ``s``.
    zeta : float
        Damping ratio of that point.
    wn : float
        Natural frequency of that point (rad/s).
    closed_loop_poles : tuple of complex
        All closed-loop poles at ``gain`` (rad/s).
    """

    s: complex
    gain: float
    zeta: float
    wn: float
    closed_loop_poles: tuple[complex, ...]


def _sys(num: Poly, den: Poly) -> Any:
    import control

    return control.tf(list(num), list(den))


@lru_cache(maxsize=256)
def _locus_data(num: Poly, den: Poly) -> Any:
    """The :class:`flexctl.rlocus.RootLocusData` of ``num/den`` (cached on the coefficients)."""
    try:
        from flexctl.rlocus import root_locus_map  # type: ignore[attr-defined]
    except ImportError:  # TEMPORARY until flexctl.rlocus lands
        return _TemporaryLocus(num, den)
    return root_locus_map((np.asarray(num), np.asarray(den)))


def locus(num: Poly, den: Poly) -> LocusLines:
    """Root locus of ``num/den`` for ``K >= 0``."""
    data = _locus_data(num, den)
    return LocusLines(
        gains=np.asarray(data.gains, dtype=float),
        roots=np.asarray(data.roots, dtype=complex),
        open_loop_poles=np.asarray(data.open_loop_poles, dtype=complex),
        open_loop_zeros=np.asarray(data.open_loop_zeros, dtype=complex),
    )


def pick(num: Poly, den: Poly, s: complex) -> LocusPick:
    """Gain, damping and natural frequency at ``s`` via the locus query ``at(s)``."""
    q = _locus_data(num, den).at(complex(s))
    return LocusPick(
        s=complex(s),
        gain=float(q.gain),
        zeta=float(q.zeta),
        wn=float(q.wn),
        closed_loop_poles=tuple(complex(p) for p in _sorted(q.closed_loop_poles)),
    )


def _sorted(poles: Any) -> NDArray[np.complex128]:
    arr = np.atleast_1d(np.asarray(poles, dtype=complex))
    return np.asarray(sorted(arr, key=lambda z: (round(z.real, 12), z.imag)), dtype=complex)


def closed_loop_poles(num: Poly, den: Poly, gain: float) -> NDArray[np.complex128]:
    """Closed-loop poles (rad/s) at ``gain`` from the locus engine, sorted by real part."""
    return _sorted(_locus_data(num, den).roots_at(float(gain)))


def step(num_cl: Poly, den_cl: Poly, t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit-step response of the closed loop ``num_cl/den_cl`` at times ``t`` (s)."""
    from flexctl.lti.responses import step_response

    return np.asarray(step_response(_sys(num_cl, den_cl), t).y, dtype=float)


def loop_frequency(
    num: Poly, den: Poly, w: NDArray[np.float64]
) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    """Output/input ``L/(1+L)`` and error/input ``1/(1+L)`` of the loop ``num/den`` at ``w``."""
    from flexctl.lti.frequency import loop_responses

    resp = loop_responses(_sys(num, den), w)
    return resp.output.response, resp.error.response


def margins(num: Poly, den: Poly) -> Any:
    """Stability margins (:class:`flexctl.lti.frequency.Margins`) of the open loop ``num/den``."""
    from flexctl.lti.frequency import stability_margins

    return stability_margins(_sys(num, den))


# ---- TEMPORARY stand-in, to be deleted once flexctl.rlocus is in the tree ----
class _TemporaryLocus:
    def __init__(self, num: Poly, den: Poly) -> None:
        from scipy.optimize import linear_sum_assignment

        self.n = np.asarray(num, float)
        self.d = np.asarray(den, float)
        gains = np.concatenate([[0.0], np.logspace(-6, 6, 400)]) / abs(self.n[0])
        rows: list[Any] = []
        for k in gains:
            r = np.roots(np.polyadd(self.d, k * self.n))
            if rows:
                i, j = linear_sum_assignment(np.abs(rows[-1][:, None] - r[None, :]))
                r = r[j[np.argsort(i)]]
            rows.append(r)
        self.gains = gains
        self.roots = np.array(rows)
        self.open_loop_poles = np.roots(self.d)
        self.open_loop_zeros = np.roots(self.n)

    def roots_at(self, k: float) -> Any:
        return np.roots(np.polyadd(self.d, k * self.n))

    def at(self, s: complex) -> Any:
        from types import SimpleNamespace

        k = float(np.real(-np.polyval(self.d, s) / np.polyval(self.n, s)))
        wn = abs(s)
        return SimpleNamespace(
            gain=k, zeta=-s.real / wn if wn else 1.0, wn=wn, closed_loop_poles=self.roots_at(k)
        )
