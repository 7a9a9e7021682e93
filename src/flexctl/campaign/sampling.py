"""Seeds, dispersion draws, grids and Latin hypercubes for campaigns.

Keying: run ``i`` of a campaign with master seed ``m`` has the seed sequence
``SeedSequence(m, spawn_key=(i,))``, which is exactly ``SeedSequence(m).spawn(n)[i]`` for any
``n > i``. Its dispersed parameter ``name`` is drawn from a generator seeded with
``SeedSequence(m, spawn_key=(i, 2**32 + crc32(name)))``, so each draw depends only on the master
seed, the run index and the parameter's name: not on the chunking, the order of the dispersions in
the spec, or which other parameters are dispersed. The Latin hypercube of an ``lhs`` sweep is
drawn once for the whole campaign from ``SeedSequence([m, LHS_TAG])``.
"""

from __future__ import annotations

import itertools
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexctl.campaign.spec import CampaignSpec, Dispersion, SweepAxis

__all__ = [
    "LHS_TAG",
    "run_seed",
    "parameter_generator",
    "draw_dispersion",
    "grid_points",
    "latin_hypercube",
    "sweep_design",
    "RunPlan",
    "plan_runs",
]

#: Second entropy word of the Latin-hypercube generator's seed sequence ("LHS" in ASCII).
LHS_TAG = 0x4C4853


def run_seed(master: int, run_id: int) -> np.random.SeedSequence:
    """Seed sequence of run ``run_id``: ``SeedSequence(master).spawn(n)[run_id]``."""
    return np.random.SeedSequence(master, spawn_key=(int(run_id),))


def _name_key(name: str) -> int:
    return 2**32 + zlib.crc32(name.encode("utf-8"))


def parameter_generator(master: int, run_id: int, name: str) -> np.random.Generator:
    """Generator for the dispersion of parameter ``name`` in run ``run_id``."""
    ss = np.random.SeedSequence(master, spawn_key=(int(run_id), _name_key(name)))
    return np.random.Generator(np.random.PCG64(ss))


def draw_dispersion(d: Dispersion, rng: np.random.Generator) -> float:
    """One draw of dispersion ``d`` (SI units)."""
    if d.distribution == "normal":
        return float(d.a + d.b * rng.standard_normal())
    return float(d.a + (d.b - d.a) * rng.random())


def grid_points(axes: Sequence[SweepAxis]) -> NDArray[np.float64]:
    """Full-factorial grid, shape (prod(len(values)), len(axes)); last axis varies fastest."""
    if not axes:
        return np.zeros((1, 0))
    rows = list(itertools.product(*(a.values for a in axes)))
    return np.asarray(rows, dtype=float)


def latin_hypercube(
    n: int, lows: Sequence[float], highs: Sequence[float], rng: np.random.Generator
) -> NDArray[np.float64]:
    """Latin hypercube sample of ``n`` points in the box [lows, highs].

    Each axis is cut into ``n`` equal strata; each stratum holds exactly one point, placed
    uniformly at random inside it, and the strata are paired across axes by independent random
    permutations.

    Returns
    -------
    ndarray, shape (n, len(lows))
    """
    lo = np.asarray(lows, dtype=float)
    hi = np.asarray(highs, dtype=float)
    d = lo.size
    u = np.empty((n, d))
    for j in range(d):
        perm = rng.permutation(n)
        u[:, j] = (perm + rng.random(n)) / n
    return lo + u * (hi - lo)


def sweep_design(spec: CampaignSpec) -> NDArray[np.float64]:
    """Swept values of every run, shape (runs, number of sweep axes), SI units.

    Grid: run ``i`` takes grid point ``i % n_points`` (so ``runs / n_points`` replicas of the
    grid, each with its own dispersion draws). Latin hypercube: one design of ``runs`` points.
    """
    axes = spec.sweep.axes
    if not axes:
        return np.zeros((spec.runs, 0))
    if spec.sweep.method == "lhs":
        rng = np.random.default_rng(np.random.SeedSequence([spec.seed, LHS_TAG]))
        return latin_hypercube(spec.runs, [a.low for a in axes], [a.high for a in axes], rng)
    pts = grid_points(axes)
    return pts[np.arange(spec.runs) % pts.shape[0]]


@dataclass(frozen=True)
class RunPlan:
    """Parameter values of every run of a campaign.

    Parameters
    ----------
    names : tuple of str
        Parameter names (swept, then dispersed): the columns of ``values``.
    values : ndarray, shape (runs, len(names))
        SI values.
    base : dict
        The base configuration.
    """

    names: tuple[str, ...]
    values: NDArray[np.float64]
    base: dict[str, Any]

    def config(self, run_id: int) -> dict[str, Any]:
        """Resolved configuration of run ``run_id`` (base with the run's parameter values)."""
        cfg = dict(self.base)
        for name, v in zip(self.names, self.values[run_id], strict=True):
            cfg[name] = float(v)
        return cfg


def plan_runs(spec: CampaignSpec, run_ids: Sequence[int] | None = None) -> RunPlan:
    """Draw the parameters of every run (rows of runs not in ``run_ids`` stay NaN if given)."""
    sweep = sweep_design(spec)
    values = np.full((spec.runs, len(spec.parameter_names)), np.nan)
    values[:, : sweep.shape[1]] = sweep
    ids = range(spec.runs) if run_ids is None else run_ids
    off = sweep.shape[1]
    for i in ids:
        for j, d in enumerate(spec.dispersions):
            values[i, off + j] = draw_dispersion(d, parameter_generator(spec.seed, i, d.name))
    return RunPlan(spec.parameter_names, values, spec.base_config)
