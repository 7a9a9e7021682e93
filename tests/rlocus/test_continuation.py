"""Adaptive continuation kernel: matching certificate, split placement, point budget."""

from __future__ import annotations

import numpy as np

from flexctl.rlocus.continuation import RootProvider, Solved, continue_roots, match


def _sqrt_provider() -> RootProvider:
    """Roots of ``s^2 - p`` (exactly ``+- sqrt(p)``), with ``dr/dp = 1 / (2 r)``."""

    def exact(p: np.ndarray) -> np.ndarray:
        q = np.sqrt(np.asarray(p, float)).astype(complex)
        return np.stack([q, -q], axis=1)

    def seeds(p):  # noqa: ANN001, ANN202
        r = exact(p)
        return Solved(r, 0.5 / r, np.zeros(r.shape))

    def refine(guess, p, spacing):  # noqa: ANN001, ANN202
        r = exact(p)
        # keep the branch order of the guesses (nearest exact root)
        perm = match(guess, r)
        r = np.take_along_axis(r, perm, axis=1)
        return Solved(r, 0.5 / r, np.zeros(r.shape), ok=np.ones(p.size, bool))

    def residual(r, p):  # noqa: ANN001, ANN202
        return np.abs(r * r - np.asarray(p)[:, None]) / (np.abs(r) ** 2 + np.abs(p)[:, None])

    return RootProvider(seeds=seeds, refine=refine, residual=residual,
                        features=np.zeros(0, complex), scale=10.0)


def test_split_meets_the_step_rule_with_continuous_branches() -> None:
    grid = np.geomspace(1.0, 100.0, 40)
    res = continue_roots(_sqrt_provider(), grid, max_rel_step=0.02)
    assert res.converged
    r = res.roots
    # branch 0 is +sqrt(p), branch 1 is -sqrt(p) at every sample (continuity, exact values)
    np.testing.assert_allclose(r[:, 0], np.sqrt(res.params), rtol=1e-15)
    np.testing.assert_allclose(r[:, 1], -np.sqrt(res.params), rtol=1e-15)
    # local scale of each root = distance to the other root, 2 sqrt(p); check the rule directly
    ell = 2.0 * np.sqrt(res.params)
    disp = np.abs(np.diff(r, axis=0))
    ratio = disp / np.maximum(ell[:-1], ell[1:])[:, None]
    assert np.max(ratio) <= 0.02
    assert res.max_step_ratio <= 0.02
    # the path is smooth: an ideal sampler needs sum(ratio)/0.02 segments; stay within 2x
    assert res.params.size <= 2.0 * np.sum(np.max(ratio, axis=1)) / 0.02 + 40


def test_point_budget_bounds_a_refinement_that_cannot_converge() -> None:
    grid = np.geomspace(1.0, 100.0, 10)
    res = continue_roots(_sqrt_provider(), grid, max_rel_step=1e-6, max_points=300)
    assert res.params.size <= 300
    assert not res.converged
    # reported honestly: the step rule is violated
    assert res.max_step_ratio > 1e-6
    assert np.all(np.diff(res.params) > 0)
