"""Integer tick clock: every rate of a simulation is an integer number of ticks.

Times are held as Python/NumPy integers of a base tick (default 1 us), so that the 2 ms dynamics
step, the 1 ms thruster-edge resolution and the 250 ms control period are exact multiples of one
unit and never drift against each other, however long the run. Seconds are derived from ticks
(``t_s = ticks * tick_s``), never accumulated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexctl._validate import finite, positive
from flexctl.errors import ParameterError

__all__ = ["TickClock"]


@dataclass(frozen=True)
class TickClock:
    """A base tick and conversions between seconds and integer ticks.

    Parameters
    ----------
    tick_s : float
        Length of one tick [s] (default 1e-6 s).
    """

    tick_s: float = 1e-6

    def __post_init__(self) -> None:
        positive("clock.tick_s", self.tick_s)

    def ticks(self, field: str, seconds: float) -> int:
        """Convert a duration [s] to an integer number of ticks.

        Raises :class:`ParameterError` (naming ``field``) unless ``seconds`` is a non-negative
        whole number of ticks (to a relative 1e-9).
        """
        s = finite(field, seconds)
        if s < 0.0:
            raise ParameterError(field, seconds, "must be >= 0")
        n = round(s / self.tick_s)
        if abs(n * self.tick_s - s) > 1e-9 * max(abs(s), self.tick_s):
            raise ParameterError(
                field, seconds, f"must be a whole number of clock ticks ({self.tick_s:g} s)"
            )
        return int(n)

    def period_ticks(self, field: str, seconds: float) -> int:
        """Like :meth:`ticks` but the result must be >= 1 tick."""
        n = self.ticks(field, seconds)
        if n < 1:
            raise ParameterError(field, seconds, "must be at least one clock tick")
        return n

    def seconds(self, ticks: ArrayLike) -> NDArray[np.float64]:
        """Convert ticks to seconds [s] (array in, array out)."""
        return np.asarray(ticks, dtype=np.int64).astype(float) * self.tick_s

    def schedule(self, period_ticks: int, duration_ticks: int) -> NDArray[np.int64]:
        """Tick instants ``0, p, 2p, ...`` up to and including ``duration_ticks`` (if on grid)."""
        if period_ticks < 1:
            raise ParameterError("period_ticks", period_ticks, "must be >= 1")
        return np.arange(0, duration_ticks + 1, period_ticks, dtype=np.int64)
