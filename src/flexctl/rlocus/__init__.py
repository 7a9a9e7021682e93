"""Root-locus engine: gain loci, parameter loci, exact special points and point queries.

>>> from flexctl.rlocus import root_locus_map
>>> data = root_locus_map(([1.0], [1.0, 3.0, 2.0, 0.0]))   # 1 / (s (s + 1) (s + 2))
>>> round(data.crossings[0].gain, 9)
6.0

Plotting lives in :mod:`flexctl.rlocus.plot` (import it explicitly).
"""

from __future__ import annotations

from flexctl.rlocus.data import (
    Asymptotes,
    Crossing,
    LocusQuery,
    ParameterLocusData,
    RootLocusData,
    SpecialPoint,
)
from flexctl.rlocus.engine import root_locus_map
from flexctl.rlocus.parameter import parameter_locus

__all__ = [
    "root_locus_map",
    "parameter_locus",
    "RootLocusData",
    "ParameterLocusData",
    "Asymptotes",
    "SpecialPoint",
    "Crossing",
    "LocusQuery",
]
