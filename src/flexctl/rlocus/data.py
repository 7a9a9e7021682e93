"""Data objects returned by the root-locus engine (no plotting, no I/O)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Asymptotes",
    "SpecialPoint",
    "Crossing",
    "LocusQuery",
    "RootLocusData",
    "ParameterLocusData",
]


@dataclass(frozen=True)
class Asymptotes:
    """Asymptotes of the branches that go to infinity.

    Attributes
    ----------
    centroid : float or None
        Real point where the asymptotes meet (rad/s); None when no branch goes to infinity.
    angles_deg : tuple of float
        Angles of the asymptotes (degrees, in [0, 360)).
    """

    centroid: float | None
    angles_deg: tuple[float, ...]


@dataclass(frozen=True)
class SpecialPoint:
    """A breakaway or break-in point: a multiple closed-loop root ``s`` (rad/s) at ``gain``."""

    s: complex
    gain: float


@dataclass(frozen=True)
class Crossing:
    """An imaginary-axis crossing: closed-loop roots ``+-j omega`` (rad/s, >= 0) at ``gain``."""

    omega: float
    gain: float


@dataclass(frozen=True)
class LocusQuery:
    """The answer of :meth:`RootLocusData.at` for a point ``s`` of the plane.

    Attributes
    ----------
    s : complex
        The queried point (rad/s).
    gain : float
        ``Re(-1 / L(s))``, the gain that puts a closed-loop root near ``s``.
    gain_imag_rel : float
        ``|Im(-1/L(s))| / |-1/L(s)|``: 0 on the locus, larger the farther ``s`` is from it.
    zeta : float
        Damping ratio of ``s``: ``-Re(s) / |s|`` (defined as 1 at ``s = 0``).
    wn : float
        Natural frequency ``|s|`` (rad/s).
    closed_loop_poles : ndarray of complex
        All closed-loop roots at ``gain`` (rad/s).
    """

    s: complex
    gain: float
    gain_imag_rel: float
    zeta: float
    wn: float
    closed_loop_poles: NDArray[np.complex128]


@dataclass(frozen=True, eq=False)
class RootLocusData:
    """A computed root locus.

    Attributes
    ----------
    gains : ndarray of float, shape (N,)
        Loop gains, increasing in ``|K|`` from 0 (K <= 0 for the negative locus).
    roots : ndarray of complex, shape (N, n)
        Closed-loop roots (rad/s); column ``j`` is branch ``j``, continuous in K.
    residuals : ndarray of float, shape (N,)
        Largest relative residual of the characteristic equation at each gain (see
        :mod:`flexctl.rlocus.chareq` for the definition).
    open_loop_poles, open_loop_zeros : ndarray of complex
    gain_scale : float
        Characteristic gain ``1 / |L(j w_c)|``, ``w_c`` the geometric mean of the nonzero pole and
        zero moduli (1 rad/s when there are none); a natural unit for gain sliders.
    negative : bool
        True for the complementary (K <= 0) locus.
    asymptotes : Asymptotes
    breakaway_points : tuple of SpecialPoint
    crossings : tuple of Crossing
    departure_angles_deg : dict complex -> float
        Departure angle (degrees, in (-180, 180]) at each complex open-loop pole.
    arrival_angles_deg : dict complex -> float
        Arrival angle (degrees, in (-180, 180]) at each complex open-loop zero.
    max_step_ratio : float
        Largest displacement of a root between neighbouring samples over its local scale.
    """

    gains: NDArray[np.float64]
    roots: NDArray[np.complex128]
    residuals: NDArray[np.float64]
    open_loop_poles: NDArray[np.complex128]
    open_loop_zeros: NDArray[np.complex128]
    gain_scale: float
    negative: bool
    asymptotes: Asymptotes
    breakaway_points: tuple[SpecialPoint, ...]
    crossings: tuple[Crossing, ...]
    departure_angles_deg: dict[complex, float]
    arrival_angles_deg: dict[complex, float]
    max_step_ratio: float
    _evaluate: Callable[[complex], complex] = field(repr=False)
    _roots_at: Callable[[float], NDArray[np.complex128]] = field(repr=False)

    @property
    def residual_max(self) -> float:
        """Largest relative residual over the whole locus."""
        return float(np.max(self.residuals))

    def roots_at(self, gain: float) -> NDArray[np.complex128]:
        """All closed-loop roots at ``gain`` (polished, unordered)."""
        return self._roots_at(float(gain))

    def at(self, s: complex) -> LocusQuery:
        """Query the point ``s`` (rad/s): gain there, damping, natural frequency, all poles."""
        s = complex(s)
        if not (math.isfinite(s.real) and math.isfinite(s.imag)):
            from flexctl.errors import ParameterError

            raise ParameterError("s", s, "must be a finite complex number")
        lval = complex(self._evaluate(s))
        if lval == 0 or not np.isfinite(lval):
            from flexctl.errors import ParameterError

            raise ParameterError("s", s, "must not be an open-loop zero or pole")
        kc = -1.0 / lval
        k = kc.real
        wn = abs(s)
        zeta = -s.real / wn if wn > 0 else 1.0
        return LocusQuery(
            s=s,
            gain=float(k),
            gain_imag_rel=float(abs(kc.imag) / abs(kc)),
            zeta=float(zeta),
            wn=float(wn),
            closed_loop_poles=self.roots_at(k),
        )


@dataclass(frozen=True, eq=False)
class ParameterLocusData:
    """Roots as a function of a scalar parameter.

    Attributes
    ----------
    params : ndarray of float, shape (N,)
        Parameter values, increasing.
    roots : ndarray of complex, shape (N, n)
        Roots (rad/s); column ``j`` is branch ``j``, continuous in the parameter.
    residuals : ndarray of float, shape (N,)
        Largest relative residual at each parameter value.
    """

    params: NDArray[np.float64]
    roots: NDArray[np.complex128]
    residuals: NDArray[np.float64]
