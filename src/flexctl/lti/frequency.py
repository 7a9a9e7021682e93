"""Frequency responses (output/input and error/input) and stability margins.

Thin wrappers over python-control (:func:`control.frequency_response`,
:func:`control.stability_margins`) that return small data objects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexctl._validate import finite_array
from flexctl.errors import ParameterError

__all__ = [
    "FrequencyResponse",
    "LoopResponses",
    "Margins",
    "frequency_response",
    "loop_responses",
    "stability_margins",
]


@dataclass(frozen=True)
class FrequencyResponse:
    """Complex frequency response ``H(j omega)`` of a SISO system.

    Attributes
    ----------
    omega : ndarray, shape (N,)
        Angular frequency [rad/s], > 0.
    response : ndarray of complex, shape (N,)
        H(j omega).
    """

    omega: NDArray[np.float64]
    response: NDArray[np.complex128]

    @property
    def magnitude(self) -> NDArray[np.float64]:
        """|H(j omega)| [-]."""
        return np.abs(self.response)

    @property
    def magnitude_db(self) -> NDArray[np.float64]:
        """20 log10 |H(j omega)| [dB]."""
        return 20.0 * np.log10(np.maximum(np.abs(self.response), 1e-300))

    @property
    def phase_deg(self) -> NDArray[np.float64]:
        """Unwrapped phase [deg]."""
        return np.degrees(np.unwrap(np.angle(self.response)))


@dataclass(frozen=True)
class LoopResponses:
    """Closed-loop responses of a unity-feedback loop with open loop L.

    Attributes
    ----------
    output : FrequencyResponse
        Output/input, T = L / (1 + L).
    error : FrequencyResponse
        Error/input, S = 1 / (1 + L).
    open_loop : FrequencyResponse
        L itself.
    """

    output: FrequencyResponse
    error: FrequencyResponse
    open_loop: FrequencyResponse


@dataclass(frozen=True)
class Margins:
    """Stability margins of an open loop L (python-control's :func:`stability_margins`).

    Attributes
    ----------
    gain_margin : float
        Gain margin [-] (inf when the phase never crosses -180 deg).
    phase_margin_deg : float
        Phase margin [deg] (inf when |L| never crosses 1).
    stability_margin : float
        Minimum distance of L(j omega) from -1 [-].
    gain_margin_omega : float
        Phase-crossover frequency (phase -180 deg) where the gain margin is read [rad/s]
        (nan if none).
    phase_margin_omega : float
        Gain-crossover frequency (|L| = 1) where the phase margin is read [rad/s] (nan if none).
    stability_margin_omega : float
        Frequency of the minimum distance to -1 [rad/s].

    Notes
    -----
    Margins say nothing about closed-loop stability by themselves: read them together with the
    closed-loop poles.
    """

    gain_margin: float
    phase_margin_deg: float
    stability_margin: float
    gain_margin_omega: float
    phase_margin_omega: float
    stability_margin_omega: float

    @property
    def gain_margin_db(self) -> float:
        """Gain margin [dB]."""
        gm = self.gain_margin
        if not math.isfinite(gm) or gm <= 0:
            return gm
        return 20.0 * math.log10(gm)

    def as_dict(self) -> dict[str, float | None]:
        """JSON-friendly dict; non-finite values become None."""

        def clean(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {
            "gain_margin": clean(self.gain_margin),
            "gain_margin_db": clean(self.gain_margin_db),
            "phase_margin_deg": clean(self.phase_margin_deg),
            "stability_margin": clean(self.stability_margin),
            "gain_margin_omega": clean(self.gain_margin_omega),
            "phase_margin_omega": clean(self.phase_margin_omega),
            "stability_margin_omega": clean(self.stability_margin_omega),
        }


def _siso(sys: Any) -> control.LTI:
    if not isinstance(sys, control.TransferFunction | control.StateSpace):
        raise ParameterError("sys", type(sys).__name__, "must be a TransferFunction or StateSpace")
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise ParameterError("sys", (sys.noutputs, sys.ninputs), "must be SISO", show_value=False)
    return sys


def _omega(omega: ArrayLike) -> NDArray[np.float64]:
    w = finite_array("omega", omega, ndim=1)
    if w.size == 0 or np.any(w <= 0):
        raise ParameterError("omega", "array", "must be a non-empty array of frequencies > 0")
    return w


def frequency_response(sys: control.LTI, omega: ArrayLike) -> FrequencyResponse:
    """``H(j omega)`` of a SISO system via :func:`control.frequency_response`.

    Parameters
    ----------
    sys : control.TransferFunction or control.StateSpace
    omega : array_like
        Angular frequencies [rad/s], > 0.
    """
    w = _omega(omega)
    resp = control.frequency_response(_siso(sys), w)
    return FrequencyResponse(omega=w, response=np.asarray(resp.complex, dtype=complex).ravel())


def loop_responses(open_loop: control.LTI, omega: ArrayLike) -> LoopResponses:
    """Output/input L/(1+L) and error/input 1/(1+L) of a unity-feedback loop.

    Evaluated pointwise from L(j omega) (python-control computes L); no polynomial algebra.
    """
    L = frequency_response(open_loop, omega)
    one_plus = 1.0 + L.response
    return LoopResponses(
        output=FrequencyResponse(L.omega, L.response / one_plus),
        error=FrequencyResponse(L.omega, 1.0 / one_plus),
        open_loop=L,
    )


def stability_margins(open_loop: control.LTI) -> Margins:
    """Gain, phase and stability margins of L via :func:`control.stability_margins`."""
    gm, pm, sm, wpc, wgc, wms = control.stability_margins(_siso(open_loop))

    def f(x: Any) -> float:
        v = float(np.real(x)) if x is not None else float("nan")
        return v

    return Margins(
        gain_margin=f(gm),
        phase_margin_deg=f(pm),
        stability_margin=f(sm),
        gain_margin_omega=f(wpc),
        phase_margin_omega=f(wgc),
        stability_margin_omega=f(wms),
    )
