"""Seeds keyed by run index, dispersion draws, grids and Latin hypercubes."""

from __future__ import annotations

import itertools
import tomllib
from collections.abc import Callable

import numpy as np
import pytest
from scipy import stats

from flexctl.campaign.sampling import (
    grid_points,
    latin_hypercube,
    parameter_generator,
    plan_runs,
    run_seed,
    sweep_design,
)
from flexctl.campaign.spec import Dispersion, SweepAxis, parse_spec, parse_spec_text


def test_run_seed_is_numpys_spawn_child() -> None:
    # reference: numpy's own SeedSequence.spawn
    children = np.random.SeedSequence(987654321).spawn(50)
    for i in (0, 1, 17, 49):
        a = np.random.default_rng(children[i]).random(8)
        b = np.random.default_rng(run_seed(987654321, i)).random(8)
        assert np.array_equal(a, b)
        assert run_seed(987654321, i).spawn_key == children[i].spawn_key


def test_parameter_streams_are_distinct_from_run_stream() -> None:
    run = np.random.default_rng(run_seed(5, 3)).random(4)
    par = parameter_generator(5, 3, "I_G").random(4)
    other = parameter_generator(5, 3, "M").random(4)
    assert not np.array_equal(run, par) and not np.array_equal(par, other)


def test_draws_do_not_depend_on_order_or_on_other_dispersions(
    make_spec: Callable[..., str],
) -> None:
    doc = tomllib.loads(make_spec(runs=24))
    spec = parse_spec(doc)
    reordered = dict(doc)
    reordered["dispersions"] = {k: doc["dispersions"][k] for k in ("M", "I_G")}
    spec2 = parse_spec(reordered)
    only_ig = dict(doc)
    only_ig["dispersions"] = {"I_G": doc["dispersions"]["I_G"]}
    spec3 = parse_spec(only_ig)
    p1, p2, p3 = plan_runs(spec), plan_runs(spec2), plan_runs(spec3)
    for i in range(24):
        c1, c2, c3 = p1.config(i), p2.config(i), p3.config(i)
        assert c1["I_G"] == c2["I_G"] == c3["I_G"]
        assert c1["M"] == c2["M"]


def test_plan_for_a_subset_equals_full_plan(make_spec: Callable[..., str]) -> None:
    spec = parse_spec_text(make_spec(runs=24))
    full = plan_runs(spec)
    one = plan_runs(spec, run_ids=[13])
    assert full.config(13) == one.config(13)


def test_normal_and_uniform_draw_distributions() -> None:
    # Kolmogorov-Smirnov against scipy's distributions, on 4000 seeded draws
    from flexctl.campaign.sampling import draw_dispersion

    dn = Dispersion("x", "normal", 2.0, 0.5, "1")
    du = Dispersion("x", "uniform", -1.0, 3.0, "1")
    xn = np.array([draw_dispersion(dn, parameter_generator(1, i, "x")) for i in range(4000)])
    xu = np.array([draw_dispersion(du, parameter_generator(1, i, "x")) for i in range(4000)])
    assert stats.kstest(xn, stats.norm(loc=2.0, scale=0.5).cdf).pvalue > 1e-3
    assert stats.kstest(xu, stats.uniform(loc=-1.0, scale=4.0).cdf).pvalue > 1e-3
    assert xu.min() >= -1.0 and xu.max() < 3.0


def test_grid_is_the_full_factorial() -> None:
    axes = [SweepAxis("a", (1.0, 2.0), 1.0, 2.0, "1"), SweepAxis("b", (5.0, 6.0, 7.0), 5, 7, "1")]
    pts = grid_points(axes)
    assert pts.tolist() == [list(t) for t in itertools.product((1.0, 2.0), (5.0, 6.0, 7.0))]


@pytest.mark.parametrize("n", [1, 7, 100])
def test_latin_hypercube_fills_each_stratum_once(n: int) -> None:
    rng = np.random.default_rng(42)
    x = latin_hypercube(n, [0.0, 10.0, -1.0], [1.0, 20.0, 1.0], rng)
    assert x.shape == (n, 3)
    for j, (lo, hi) in enumerate([(0.0, 1.0), (10.0, 20.0), (-1.0, 1.0)]):
        strata = np.floor((x[:, j] - lo) / (hi - lo) * n).astype(int)
        assert sorted(strata.tolist()) == list(range(n))


def test_lhs_sweep_is_seeded_by_the_master_seed() -> None:
    text = """
[campaign]
kind = "balloon-linear"
runs = 16
seed = 3
[sweep]
method = "lhs"
[sweep.parameters.K2]
low = 9.0
high = 36.0
unit = "rad^2/s^2"
"""
    a = sweep_design(parse_spec_text(text))
    b = sweep_design(parse_spec_text(text))
    c = sweep_design(parse_spec_text(text.replace("seed = 3", "seed = 4")))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert a.min() >= 9.0 and a.max() <= 36.0


def test_grid_replicas(make_spec: Callable[..., str]) -> None:
    spec = parse_spec_text(make_spec(runs=6))
    assert sweep_design(spec)[:, 0].tolist() == [16.0, 25.0] * 3
