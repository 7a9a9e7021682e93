from __future__ import annotations

import pytest

from flexctl.errors import ParameterError
from flexctl.sim import TickClock


def test_rates_are_exact_integer_multiples() -> None:
    c = TickClock(1e-6)
    assert c.ticks("dt", 0.002) == 2000
    assert c.ticks("edge", 0.001) == 1000
    assert c.ticks("period", 0.25) == 250_000
    sched = c.schedule(250_000, c.ticks("duration", 2500.0))
    assert len(sched) == 10_001
    # no drift: the last instant is exactly 2500 s, computed from ticks, not accumulated
    assert c.seconds(sched)[-1] == 2500.0
    assert sched[-1] % 2000 == 0 and sched[-1] % 1000 == 0


def test_non_tick_duration_is_rejected() -> None:
    with pytest.raises(ParameterError, match="dt: must be a whole number of clock ticks"):
        TickClock(1e-3).ticks("dt", 0.0025)
    with pytest.raises(ParameterError, match="must be >= 0"):
        TickClock().ticks("dt", -1.0)
    with pytest.raises(ParameterError, match="clock.tick_s"):
        TickClock(0.0)
