"""Parameter root locus: against the gain locus, matrix form, a physical parameter, errors."""

from __future__ import annotations

import numpy as np
import pytest

from flexctl.errors import ParameterError
from flexctl.rlocus import parameter_locus, root_locus_map

from .helpers import attainable_accuracy


def test_gain_as_a_parameter_matches_the_gain_locus() -> None:
    # s^3 + 3 s^2 + 2 s + K: the parameter locus over K must reproduce root_locus_map's roots.
    pl = parameter_locus(lambda k: [1.0, 3.0, 2.0, k], 0.0, 10.0)
    assert pl.roots.shape[1] == 3 and pl.params[0] == 0.0 and pl.params[-1] == 10.0
    assert np.all(np.diff(pl.params) > 0)
    assert pl.residuals.max() <= 1e-9
    gl = root_locus_map(([1.0], [1.0, 3.0, 2.0, 0.0]))
    for k in (0.1, 0.3849, 2.0, 6.0, 9.5):
        i = int(np.argmin(np.abs(pl.params - k)))
        ref = gl.roots_at(pl.params[i])
        assert np.allclose(np.sort_complex(pl.roots[i]), np.sort_complex(ref), atol=1e-7)
    # continuity: 2 % of the distance to the nearest other root (no features given), never
    # below 100 times the root's attainable accuracy (the documented floor: near the double root
    # at the breakaway, roots of residual 1e-11 are only determined to ~sqrt(1e-11))
    r = pl.roots
    n = r.shape[1]
    d = np.abs(r[:, :, None] - r[:, None, :])
    d[:, np.arange(n), np.arange(n)] = np.inf
    tol = 1e-7 * np.maximum(np.max(np.abs(r[0])), np.abs(r))
    d = np.where(d > tol[:, :, None], d, np.inf)
    ell = np.min(d, axis=2)
    ell = np.maximum(ell, 100.0 * attainable_accuracy([1.0], [1.0, 3.0, 2.0, 0.0], r, pl.params))
    seg = np.maximum(ell[:-1], ell[1:])
    disp = np.abs(np.diff(r, axis=0))
    assert np.max(np.where(disp == 0, 0, disp / seg)) <= 0.02 + 1e-12


def test_matrix_form_matches_polynomial_form() -> None:
    def a_cl(k: float) -> np.ndarray:
        return np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-k, -2.0, -3.0]])

    pm = parameter_locus(a_cl, 0.0, 10.0, form="matrix")
    assert pm.residuals.max() <= 1e-12
    last = np.sort_complex(pm.roots[-1])
    ref = np.sort_complex(np.roots([1.0, 3.0, 2.0, 10.0]))
    assert np.allclose(last, ref, atol=1e-10)


def test_physical_parameter_simplified_balloon_minor_loop() -> None:
    # Minor loop (26) closed with unit gain as the tube inertia I_T varies: the characteristic
    # polynomial I_T s (I_G s^2 + M r g) + b (I_G' s^2 + M r g), b = n^2 K_T K_f / R.
    ig, m, r, g, n, kt, kf, res = 200.0, 300.0, 1.0, 9.8, 30.0, 1.0, 1.0, 13.0
    b = n**2 * kt * kf / res

    def chi(it: float) -> list[float]:
        return [it * ig, b * (ig + it), it * m * r * g, b * m * r * g]

    pl = parameter_locus(chi, 1.0, 50.0)
    assert pl.residuals.max() <= 1e-9
    for i in (0, pl.params.size // 2, pl.params.size - 1):
        ref = np.roots(chi(float(pl.params[i])))
        assert np.allclose(np.sort_complex(pl.roots[i]), np.sort_complex(ref), rtol=1e-8)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"p_min": 1.0, "p_max": 0.0}, "p_max: must be > p_min"),
        ({"p_min": float("nan"), "p_max": 1.0}, "p_min: must be finite"),
        ({"form": "roots"}, "form: must be one of"),
        ({"n_initial": 1}, "n_initial"),
    ],
)
def test_bad_arguments(kwargs: dict, match: str) -> None:
    args = {"p_min": 0.0, "p_max": 1.0}
    args.update(kwargs)
    with pytest.raises(ParameterError, match=match):
        parameter_locus(lambda p: [1.0, p], **args)


def test_degree_drop_is_an_error() -> None:
    with pytest.raises(ParameterError, match="leading coefficient must be nonzero"):
        parameter_locus(lambda p: [p, 1.0, 1.0], -1.0, 1.0)
    with pytest.raises(ParameterError, match="must be finite"):
        parameter_locus(lambda p: [1.0, float("inf")], 0.0, 1.0)
