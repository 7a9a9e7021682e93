"""Property tests on random loops: residual, continuity, branch count, special points."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flexctl.rlocus import root_locus_map

from .helpers import coeff_residual, max_step_over_scale, same_multiset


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


def _separated(sysd: tuple[list[complex], list[complex], float]) -> bool:
    """No repeated or cancelling roots closer than 1e-3 (for coefficient input, see below)."""
    zeros, poles, _ = sysd
    pts = np.array(zeros + poles, complex)
    d = np.abs(pts[:, None] - pts[None, :])
    d[np.arange(pts.size), np.arange(pts.size)] = np.inf
    return bool(pts.size < 2 or np.min(d) > 1e-3)


def _check(
    sysd: tuple[list[complex], list[complex], float],
    negative: bool,
    form: str,
    symmetric: bool | None = None,
) -> None:
    zeros, poles, gain = sysd
    num = gain * np.real(np.poly(zeros)) if zeros else np.array([gain])
    den = np.real(np.poly(poles))
    sysin = (zeros, poles, gain) if form == "zpk" else (num, den)
    d = root_locus_map(sysin, negative=negative, symmetric=symmetric)
    n = len(poles)
    # branch count and start: one branch per pole, starting at the poles
    assert d.roots.shape[1] == n
    # coefficient input: repeated poles are only defined to about eps^(1/mu)
    assert same_multiset(d.roots[0], poles, 1e-9 if form == "zpk" else 1e-4)
    # residual of the characteristic equation (factored form, from the data itself)
    assert d.residual_max <= 1e-9
    # the same roots in the coefficient form of the same loop
    assert coeff_residual(num, den, d.roots, d.gains).max() <= 1e-9
    # continuity: no root moves more than 2 % of its local scale between samples; the engine's
    # own figure, and an independent recomputation (its accuracy floor uses numpy's polyval, so
    # it may differ by a few per cent where the floor is active, at multiple roots)
    assert d.max_step_ratio <= 0.02 + 1e-12
    assert max_step_over_scale(d, num, den) <= 0.021
    # crossings: at the reported gain there is a closed-loop root at j omega
    for c in d.crossings:
        cl = d.roots_at(c.gain)
        assert np.min(np.abs(cl - 1j * c.omega)) <= 1e-7 * max(1.0, c.omega)
    # breakaway points: a (near-)double root there
    for b in d.breakaway_points:
        cl = d.roots_at(b.gain)
        dist = np.sort(np.abs(cl - b.s))
        assert dist[1] <= 1e-5 * max(1.0, abs(b.s))


# Coefficient input with exactly repeated or cancelling roots is ill-posed (the roots are only
# defined to about eps^(1/mu)); the engine then reports an honest max_step_ratio that can exceed
# 0.02 (docs/rlocus.md, limitations), so those systems are drawn in zero/pole/gain form only.
_FORMS = st.sampled_from(["zpk", "tf"])


@settings(max_examples=30, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(sysd=zpk_systems(), negative=st.booleans(), form=_FORMS)
def test_random_loops(
    sysd: tuple[list[complex], list[complex], float], negative: bool, form: str
) -> None:
    _check(sysd, negative, form if _separated(sysd) else "zpk")


@pytest.mark.slow
@settings(max_examples=300, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(sysd=zpk_systems(), negative=st.booleans(), form=_FORMS)
def test_random_loops_many(
    sysd: tuple[list[complex], list[complex], float], negative: bool, form: str
) -> None:
    _check(sysd, negative, form if _separated(sysd) else "zpk")


# The conjugate-symmetric continuation (each pair stored once, intervals between real breakaway
# gains) is on by default only from order 16; here it is forced on the random loops, with the
# same independent checks.
@settings(max_examples=30, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(sysd=zpk_systems(), negative=st.booleans(), form=_FORMS)
def test_random_loops_symmetric(
    sysd: tuple[list[complex], list[complex], float], negative: bool, form: str
) -> None:
    _check(sysd, negative, form if _separated(sysd) else "zpk", symmetric=True)


@pytest.mark.slow
@settings(max_examples=300, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(sysd=zpk_systems(), negative=st.booleans(), form=_FORMS)
def test_random_loops_symmetric_many(
    sysd: tuple[list[complex], list[complex], float], negative: bool, form: str
) -> None:
    _check(sysd, negative, form if _separated(sysd) else "zpk", symmetric=True)
