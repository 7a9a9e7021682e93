"""Piecewise-constant input over one control period, as data: a base level plus pulses.

Over a period of ``length`` ticks the input of run ``i`` is::

    u_i(t) = u0[i] + sum_p amp[i, p] * e_{cols[p]} * 1[start[i, p] <= t < stop[i, p]]

with ``t`` in ticks from the period start. Edges are tick counts held as floats: whole ticks for
scheduled edges (PWM at 1 ms = 1000 ticks), fractional ticks for events located exactly (a
wheel's zero crossing), so nothing is rounded to the grid. Any piecewise-constant input has this
form: a thruster pulse is one pulse from 0 to its width; a change of a wheel's friction
torque at tick ``tau`` is a pulse from ``tau`` to the end of the period. Pulse edges differ per run
(leading batch axis), which lets a batch of runs with different PWM widths share one propagation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flexctl.errors import ParameterError

__all__ = ["InputProfile"]


@dataclass(frozen=True, eq=False)
class InputProfile:
    """Input over one period (see the module docstring).

    Parameters
    ----------
    length : int
        Period length [ticks], >= 1.
    u0 : ndarray, shape (N, m)
        Base input over the whole period (input units).
    cols : ndarray of int, shape (P,)
        Input column each pulse acts on.
    amp : ndarray, shape (N, P)
        Pulse amplitudes (input units).
    start, stop : ndarray, shape (N, P)
        Pulse edges [ticks from the period start, may be fractional],
        ``0 <= start <= stop <= length``.
    """

    length: int
    u0: NDArray[np.float64]
    cols: NDArray[np.int64]
    amp: NDArray[np.float64]
    start: NDArray[np.float64]
    stop: NDArray[np.float64]

    def __post_init__(self) -> None:
        if isinstance(self.length, bool) or int(self.length) != self.length or self.length < 1:
            raise ParameterError("profile.length", self.length, "must be an integer >= 1")
        u0 = np.asarray(self.u0, dtype=float)
        if u0.ndim != 2:
            raise ParameterError("profile.u0", u0.shape, "must have shape (N, m)")
        cols = np.asarray(self.cols, dtype=np.int64).reshape(-1)
        n_runs, p = u0.shape[0], cols.shape[0]
        amp = np.asarray(self.amp, dtype=float)
        start = np.asarray(self.start, dtype=float)
        stop = np.asarray(self.stop, dtype=float)
        for name, arr in (("amp", amp), ("start", start), ("stop", stop)):
            if arr.shape != (n_runs, p):
                rule = f"must have shape ({n_runs}, {p})"
                raise ParameterError(f"profile.{name}", arr.shape, rule)
        if p:
            if cols.min() < 0 or cols.max() >= u0.shape[1]:
                rule = f"must be in [0, {u0.shape[1]})"
                raise ParameterError("profile.cols", cols.tolist(), rule)
            if start.min() < 0 or stop.max() > self.length or np.any(stop < start):
                raise ParameterError(
                    "profile.start/stop", "edges", f"need 0 <= start <= stop <= {self.length}"
                )
        if not (np.all(np.isfinite(u0)) and np.all(np.isfinite(amp))
                and np.all(np.isfinite(start)) and np.all(np.isfinite(stop))):
            raise ParameterError("profile", "values", "u0, amp and edges must be finite")
        object.__setattr__(self, "length", int(self.length))
        object.__setattr__(self, "u0", u0)
        object.__setattr__(self, "cols", cols)
        object.__setattr__(self, "amp", amp)
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "stop", stop)

    @classmethod
    def constant(cls, length: int, u0: NDArray[np.float64]) -> InputProfile:
        """A profile without pulses (input ``u0`` held over the period)."""
        u0 = np.atleast_2d(np.asarray(u0, dtype=float))
        n = u0.shape[0]
        empty = np.zeros((n, 0))
        return cls(length, u0, np.zeros(0, dtype=np.int64), empty, empty, empty)

    @classmethod
    def unchecked(
        cls, length: int, u0: NDArray[np.float64], cols: NDArray[np.int64],
        amp: NDArray[np.float64], start: NDArray[np.float64], stop: NDArray[np.float64],
    ) -> InputProfile:
        """Build without validation, for engine-internal callers that construct the arrays
        themselves (float64 / int64, the shapes and edge bounds of the class docstring). User
        input goes through the validating constructor."""
        obj = object.__new__(cls)
        # the fields of a frozen dataclass live in the instance dict: one update sets them all
        obj.__dict__.update(length=length, u0=u0, cols=cols, amp=amp, start=start, stop=stop)
        return obj

    @property
    def n_runs(self) -> int:
        """Batch size N."""
        return int(self.u0.shape[0])

    def edges(self) -> NDArray[np.float64]:
        """Sorted distinct edges [ticks] over the whole batch, including 0 and ``length``."""
        return np.unique(
            np.concatenate([[0.0, float(self.length)], self.start.ravel(), self.stop.ravel()])
        )

    def window(self, a: int, b: int) -> InputProfile:
        """The input over ``[a, b)`` ticks of this period, as a profile of length ``b - a``."""
        if not 0 <= a < b <= self.length:
            raise ParameterError("profile.window", (a, b), f"needs 0 <= a < b <= {self.length}")
        span = float(b - a)
        return InputProfile.unchecked(
            int(b - a), self.u0, self.cols, self.amp,
            np.clip(self.start - a, 0.0, span), np.clip(self.stop - a, 0.0, span),
        )

    def value_at(self, tick: float) -> NDArray[np.float64]:
        """Input (N, m) held on ``[tick, next edge)``."""
        u = self.u0.copy()
        if self.cols.size:
            on = (self.start <= tick) & (tick < self.stop)
            contrib = self.amp * on
            np.add.at(u.T, self.cols, contrib.T)
        return u
