"""The swing compensator of the source (its figure 9): a complex pole pair straddling the
pendulum pair, in K1/K2/K3 form and pole/zero form.

    G_c(s) = (s^2 + K1 s + K2 (1 - K3)) / (s^2 + K1 s + K2),   K1 > 0, K2 > 0, 0 < K3 < 1

K1 [rad/s] sets the distance of the poles and zeros from the imaginary axis (their real part is
-K1/2 for complex pairs), K2 [rad^2/s^2] the pole frequency (sqrt(K2)), K3 [-] the pole-zero
spacing (zero frequency sqrt(K2 (1 - K3))). G_c(0) = 1 - K3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np
from numpy.typing import NDArray

from flexctl._validate import finite, in_open_interval, positive
from flexctl.errors import ParameterError

__all__ = ["Compensator"]


@dataclass(frozen=True)
class Compensator:
    """Swing compensator ``G_c(s) = (s^2 + K1 s + K2 (1 - K3)) / (s^2 + K1 s + K2)``.

    Parameters
    ----------
    K1 : float
        Damping coefficient [rad/s], > 0.
    K2 : float
        Squared pole frequency [rad^2/s^2], > 0.
    K3 : float
        Relative pole-zero spacing [-], in (0, 1).
    """

    K1: float
    K2: float
    K3: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "K1", positive("compensator.K1", self.K1))
        object.__setattr__(self, "K2", positive("compensator.K2", self.K2))
        object.__setattr__(self, "K3", in_open_interval("compensator.K3", self.K3, 0.0, 1.0))

    # Polynomials ---------------------------------------------------------------------------------
    @property
    def num(self) -> NDArray[np.float64]:
        """Numerator coefficients, highest power first."""
        return np.array([1.0, self.K1, self.K2 * (1.0 - self.K3)])

    @property
    def den(self) -> NDArray[np.float64]:
        """Denominator coefficients, highest power first."""
        return np.array([1.0, self.K1, self.K2])

    def tf(self) -> control.TransferFunction:
        """Return G_c(s) as a python-control TransferFunction."""
        return control.tf(self.num, self.den)

    @property
    def pole_frequency(self) -> float:
        """Natural frequency of the pole pair, sqrt(K2) [rad/s]."""
        return math.sqrt(self.K2)

    @property
    def zero_frequency(self) -> float:
        """Natural frequency of the zero pair, sqrt(K2 (1 - K3)) [rad/s]."""
        return math.sqrt(self.K2 * (1.0 - self.K3))

    @property
    def dc_gain(self) -> float:
        """G_c(0) = 1 - K3 [-]."""
        return 1.0 - self.K3

    def poles_zeros(self) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
        """Return ``(poles, zeros)``, each an array of the two roots [rad/s], upper one first."""
        poles = np.sort_complex(np.roots(self.den).astype(complex))[::-1]
        zeros = np.sort_complex(np.roots(self.num).astype(complex))[::-1]
        return poles, zeros

    @classmethod
    def from_poles_zeros(cls, pole: complex, zero: complex, *, rtol: float = 1e-9) -> Compensator:
        """Build the compensator from one pole and one zero of the pairs (conjugates implied).

        Parameters
        ----------
        pole, zero : complex
            A pole and a zero [rad/s] in the left half plane. Both pairs must share the same sum
            (both real parts -K1/2 for complex pairs): the circuit has one K1.
        rtol : float
            Relative tolerance on that equal-real-part condition.

        Raises
        ------
        ParameterError
            If the roots are not finite, not in the left half plane, have different real parts,
            or the zero is not closer to the origin than the pole (0 < K3 < 1).
        """
        p = complex(pole)
        z = complex(zero)
        for name, v in (("compensator.pole", p), ("compensator.zero", z)):
            finite(name, v.real)
            finite(name, v.imag)
            if not v.real < 0.0:
                raise ParameterError(name, v, "must lie in the open left half plane")
            if v.imag == 0.0:
                raise ParameterError(name, v, "must be complex (one of a conjugate pair)")
        k1p = -2.0 * p.real
        k1z = -2.0 * z.real
        if abs(k1p - k1z) > rtol * max(abs(k1p), abs(k1z)):
            raise ParameterError(
                "compensator.zero", z, f"must have the same real part as the pole ({p.real:g})"
            )
        k2 = abs(p) ** 2
        k3 = 1.0 - abs(z) ** 2 / k2
        return cls(K1=k1p, K2=k2, K3=k3)

    def as_tuple(self) -> tuple[float, float, float]:
        """Return ``(K1, K2, K3)``."""
        return (self.K1, self.K2, self.K3)
