"""Property tests on random loops: residual, continuity, branch count, special points."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flexctl.rlocus import root_locus_map

from .helpers import coeff_residual, max_step_over_scale


@st.composite
def zpk_systems(draw: st.DrawFn) -> tuple[list[complex], list[complex], float]:
    """Random real-rational loops: poles/zeros as real values or conjugate pairs, m < n <= 7."""
    coord = st.floats(-8.0, 2.0, allow_nan=False).map(lambda x: round(x, 3))
    imag = st.floats(0.05, 6.0, allow_nan=False).map(lambda x: round(x, 3))

    def roots(count: int) -> list[complex]:
        out: list[complex] = []
        while len(out) < count:
            if count - len(out) >= 2 and draw(st.booleans()):
                re, im = draw(coord), draw(imag)
                out += [complex(re, im), complex(re, -im)]
            else:
                out.append(complex(draw(coord), 0.0))
        return out

    n = draw(st.integers(1, 7))
    m = draw(st.integers(0, n - 1))
    poles = roots(n)
    zeros = roots(m)
    gain = draw(st.sampled_from([0.5, 1.0, 3.0, -1.0]))
    return zeros, poles, gain


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(sysd=zpk_systems(), negative=st.booleans())
def test_random_loops(sysd: tuple[list[complex], list[complex], float], negative: bool) -> None:
    zeros, poles, gain = sysd
    d = root_locus_map((zeros, poles, gain), negative=negative)
    n = len(poles)
    # branch count and start: one branch per pole, starting at the poles
    assert d.roots.shape[1] == n
    start = np.sort_complex(d.roots[0])
    assert np.allclose(start, np.sort_complex(np.array(poles)), atol=1e-9)
    # residual of the characteristic equation (factored form, from the data itself)
    assert d.residual_max <= 1e-9
    # the same roots in the coefficient form of the same loop
    num = gain * np.real(np.poly(zeros)) if zeros else np.array([gain])
    den = np.real(np.poly(poles))
    assert coeff_residual(num, den, d.roots, d.gains).max() <= 1e-9
    # continuity: no root moves more than 2 % of its local scale between samples
    assert max_step_over_scale(d) <= 0.02 + 1e-9
    # crossings: at the reported gain there is a closed-loop root at j omega
    for c in d.crossings:
        cl = d.roots_at(c.gain)
        assert np.min(np.abs(cl - 1j * c.omega)) <= 1e-7 * max(1.0, c.omega)
    # breakaway points: a (near-)double root there
    for b in d.breakaway_points:
        cl = d.roots_at(b.gain)
        dist = np.sort(np.abs(cl - b.s))
        assert dist[1] <= 1e-5 * max(1.0, abs(b.s))
