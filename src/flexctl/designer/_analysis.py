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

from flexctl.rlocus import RootLocusData, root_locus_map

__all__ = [
    "LocusLines",
    "LocusPick",
    "locus",
    "gain_scale",
    "overlay_locus",
    "pick",
    "closed_loop_poles",
    "overlay_poles",
    "step",
    "loop_frequency",
    "margins",
]

Poly = tuple[float, ...]

#: Largest relative root move between locus samples drawn by the designer (engine default 0.02).
DISPLAY_STEP = 0.05
#: The same for the faint robustness-overlay loci.
OVERLAY_STEP = 0.1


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


@lru_cache(maxsize=32)
def _locus_data(num: Poly, den: Poly) -> RootLocusData:
    """The :class:`flexctl.rlocus.RootLocusData` of ``num/den`` (cached on the coefficients).

    Sampled with :data:`DISPLAY_STEP` (largest root move between samples, relative to its local
    scale) instead of the engine's 2 % default: the drawing does not need more, and the gain
    read-out (``at(s)``) and the closed-loop poles (``roots_at``) are exact at any sampling.
    """
    return root_locus_map((np.asarray(num), np.asarray(den)), max_rel_step=DISPLAY_STEP)


@lru_cache(maxsize=64)
def _overlay_data(num: Poly, den: Poly) -> RootLocusData:
    """A coarser locus (:data:`OVERLAY_STEP`) for the faint robustness overlay."""
    return root_locus_map((np.asarray(num), np.asarray(den)), max_rel_step=OVERLAY_STEP)


def overlay_locus(num: Poly, den: Poly) -> LocusLines:
    """Root locus of ``num/den`` sampled more coarsely, for drawing the overlay."""
    return _lines(_overlay_data(num, den))


def gain_scale(num: Poly, den: Poly) -> float:
    """The loop's characteristic gain ``1/|L(j w_c)|`` (``RootLocusData.gain_scale``)."""
    return float(_locus_data(num, den).gain_scale)


def locus(num: Poly, den: Poly) -> LocusLines:
    """Root locus of ``num/den`` for ``K >= 0``."""
    return _lines(_locus_data(num, den))


def _lines(data: RootLocusData) -> LocusLines:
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


def overlay_poles(num: Poly, den: Poly, gain: float) -> NDArray[np.complex128]:
    """Closed-loop poles at ``gain`` from the overlay's locus object (same polished roots)."""
    return _sorted(_overlay_data(num, den).roots_at(float(gain)))


def step(num_cl: Poly, den_cl: Poly, t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit-step response of the closed loop ``num_cl/den_cl`` at times ``t`` (s)."""
    from flexctl.lti.responses import step_response

    return np.asarray(step_response(_sys(num_cl, den_cl), t).y, dtype=float)


def loop_frequency(
    num: Poly, den: Poly, w: NDArray[np.float64]
) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    """Output/input ``N/(D+N)`` and error/input ``D/(D+N)`` of the loop ``L = num/den`` at ``w``.

    Evaluated as closed-loop transfer functions (not from ``L(jw)``), so that they stay finite
    at open-loop poles on the imaginary axis.
    """
    from flexctl.lti.frequency import frequency_response

    cl_den = tuple(float(x) for x in np.polyadd(np.asarray(den), np.asarray(num)))
    out = frequency_response(_sys(num, cl_den), w).response
    err = frequency_response(_sys(den, cl_den), w).response
    return out, err


def margins(num: Poly, den: Poly) -> Any:
    """Stability margins (:class:`flexctl.lti.frequency.Margins`) of the open loop ``num/den``."""
    from flexctl.lti.frequency import stability_margins

    return stability_margins(_sys(num, den))
