"""The registry of campaign kinds: what one run of a campaign computes.

A *kind* is a named, pure computation ``run_one(seed, config) -> RunOutput``: ``seed`` is the
run's :class:`numpy.random.SeedSequence` (for any noise the run draws itself), ``config`` the
run's fully resolved configuration (the spec's ``[base]`` table with the run's swept and
dispersed parameter values put in, every value in SI units). ``run_chunk`` runs several at once
(vectorised where the underlying engine has a batch axis) and must return, for every run, exactly
what ``run_one`` returns for it alone, so that any run can be replayed by itself.

The registry is the explicit dictionary :data:`KINDS`; nothing is registered at import time by
other modules. The kinds are thin wrappers: they are the only campaign module that calls into
:mod:`flexctl.balloon` (or the ETS-VI simulator), and they import it lazily so that specs can be
validated without loading the models.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexctl._validate import one_of, positive
from flexctl.errors import ParameterError

__all__ = [
    "ParamInfo",
    "MetricInfo",
    "RunOutput",
    "Kind",
    "KINDS",
    "get_kind",
    "Config",
]

#: A resolved run configuration: scalar values (floats in SI units, strings, bools).
Config = Mapping[str, Any]


@dataclass(frozen=True)
class ParamInfo:
    """A parameter that campaigns may sweep or disperse.

    Parameters
    ----------
    name : str
        Key used in the spec (``dispersions.<name>``, ``sweep.parameters.<name>``).
    unit : str
        SI unit of the value the kind receives, e.g. ``"kg m^2"``; ``"1"`` if dimensionless.
    description : str
        One line.
    """

    name: str
    unit: str
    description: str


@dataclass(frozen=True)
class MetricInfo:
    """A scalar a run reports.

    Parameters
    ----------
    name : str
        Column name (stored as ``m.<name>``).
    unit : str
        SI unit (``"1"`` dimensionless, ``"bool"`` for flags).
    better : {"higher", "lower"}
        Which direction is better; the report's worst case is the other end.
    description : str
        One line.
    """

    name: str
    unit: str
    better: str
    description: str


@dataclass(frozen=True)
class RunOutput:
    """What one run returns.

    Parameters
    ----------
    metrics : dict
        Metric name -> float (or bool for flags). Every metric of the kind is present.
    t : ndarray or None
        Sample times of the time series [s], shape (n_samples,), or None if the kind has none.
    series : dict
        Channel name -> ndarray of shape (n_samples,), in the channel's SI unit.
    """

    metrics: dict[str, float | bool]
    t: NDArray[np.float64] | None = None
    series: dict[str, NDArray[np.float64]] = field(default_factory=dict)


RunOne = Callable[[np.random.SeedSequence, Config], RunOutput]
RunChunk = Callable[
    [Sequence[int], Sequence[np.random.SeedSequence], Sequence[Config]], list[RunOutput]
]


@dataclass(frozen=True)
class Kind:
    """One entry of the registry.

    Parameters
    ----------
    name : str
        Registry key, the spec's ``campaign.kind``.
    description : str
        One line.
    base_defaults : tuple of (str, value)
        Keys allowed in the spec's ``[base]`` table with their defaults.
    parameters : tuple of ParamInfo
        Parameters that may be swept or dispersed.
    metrics : tuple of MetricInfo
        Metrics every run reports.
    channels : tuple of (str, str)
        Time-series channels (name, unit) a run can return; empty if none.
    nominal : callable
        ``nominal(base) -> dict`` of each parameter's nominal value in SI for a base config
        (used as the default mean of a normal dispersion).
    check_config : callable
        ``check_config(config) -> None``: raise :class:`ParameterError` if the config is invalid;
        called for every run before any run starts.
    run_one, run_chunk : callable
        See the module docstring.
    """

    name: str
    description: str
    base_defaults: tuple[tuple[str, Any], ...]
    parameters: tuple[ParamInfo, ...]
    metrics: tuple[MetricInfo, ...]
    channels: tuple[tuple[str, str], ...]
    nominal: Callable[[Config], dict[str, float]]
    check_config: Callable[[Config], None]
    run_one: RunOne
    run_chunk: RunChunk

    def parameter(self, name: str) -> ParamInfo | None:
        """Return the parameter called ``name`` (None if the kind has no such parameter)."""
        for p in self.parameters:
            if p.name == name:
                return p
        return None

    def metric(self, name: str) -> MetricInfo | None:
        """Return the metric called ``name`` (None if the kind has no such metric)."""
        for m in self.metrics:
            if m.name == name:
                return m
        return None


def _loop_chunk(run_one: RunOne) -> RunChunk:
    """A ``run_chunk`` that calls ``run_one`` for each run (for kinds with no batch axis)."""

    def run_chunk(
        run_ids: Sequence[int],
        seeds: Sequence[np.random.SeedSequence],
        configs: Sequence[Config],
    ) -> list[RunOutput]:
        return [run_one(s, c) for s, c in zip(seeds, configs, strict=True)]

    return run_chunk


# -------------------------------------------------------------------------------------------------
# Balloon-borne telescope (flexctl.balloon)
# -------------------------------------------------------------------------------------------------

_BALLOON_PARAMS: tuple[ParamInfo, ...] = (
    ParamInfo("I_T", "kg m^2", "telescope tube inertia"),
    ParamInfo("I_G", "kg m^2", "gondola inertia about its CG (sets the fast swing frequency)"),
    ParamInfo("M", "kg", "gondola mass"),
    ParamInfo("l", "m", "suspension line length (sets the long pendulum period)"),
    ParamInfo("r", "m", "line attachment to gondola CG distance"),
    ParamInfo("K_T", "N m/A", "motor torque constant"),
    ParamInfo("K_f", "V s/rad", "motor back-emf constant"),
    ParamInfo("n", "1", "gear ratio"),
    ParamInfo("R", "ohm", "motor resistance"),
    ParamInfo("K_s", "V/rad", "star-sensor gain"),
    ParamInfo("g", "m/s^2", "gravity"),
    ParamInfo("kc", "1", "loop gain K_c"),
    ParamInfo("K1", "rad/s", "compensator K1 (distance of the pair from the imaginary axis)"),
    ParamInfo("K2", "rad^2/s^2", "compensator K2 (squared frequency of the pair)"),
    ParamInfo("K3", "1", "compensator K3 (pole-zero spacing, 0 < K3 < 1)"),
)
_BALLOON_PHYSICAL = ("I_T", "I_G", "M", "l", "r", "K_T", "K_f", "n", "R", "K_s", "g")

_BALLOON_LINEAR_METRICS: tuple[MetricInfo, ...] = (
    MetricInfo(
        "stable",
        "bool",
        "higher",
        "no closed-loop pole in the right half plane (undamped marginal modes allowed)",
    ),
    MetricInfo(
        "swing_damping",
        "1",
        "higher",
        "worst damping ratio of the closed-loop poles of the swing branch (natural frequency "
        "within a factor 1.5 of the fast swing frequency 2 pi / T2); negative if unstable",
    ),
    MetricInfo(
        "min_damping",
        "1",
        "higher",
        "worst damping ratio over all complex closed-loop poles",
    ),
    MetricInfo(
        "max_real_pole",
        "1/s",
        "lower",
        "largest real part of the closed-loop poles",
    ),
    MetricInfo(
        "error_db_at_pendulum",
        "dB",
        "lower",
        "|thetaE/thetaS| at the long-period line pendulum frequency sqrt(g/l)",
    ),
    MetricInfo("swing_frequency", "rad/s", "higher", "fast-swing frequency 2 pi / T2"),
)

_BALLOON_BASE_LINEAR: tuple[tuple[str, Any], ...] = (
    ("preset", "30cm"),
    ("form", "full"),
    ("kc", 5.0),
    ("compensator", True),
    ("K1", 0.2),
    ("K2", 25.0),
    ("K3", 0.5),
)


def _balloon_params(config: Config) -> Any:
    from flexctl.balloon.params import preset

    base = preset(str(config["preset"]))
    changes = {k: config[k] for k in _BALLOON_PHYSICAL if k in config}
    return base.replace(**changes) if changes else base


def _balloon_compensator(config: Config) -> Any:
    if not config.get("compensator", True):
        return None
    from flexctl.balloon.compensator import Compensator

    return Compensator(float(config["K1"]), float(config["K2"]), float(config["K3"]))


def _balloon_nominal(base: Config) -> dict[str, float]:
    p = _balloon_params(base)
    out = {k: float(getattr(p, k)) for k in _BALLOON_PHYSICAL}
    for k in ("kc", "K1", "K2", "K3"):
        out[k] = float(base[k])
    return out


def _balloon_check_common(config: Config) -> None:
    from flexctl.balloon.params import PRESET_NAMES

    one_of("base.preset", config["preset"], PRESET_NAMES)
    for k in _BALLOON_PHYSICAL:
        if k in config:
            positive(f"balloon.{k}", config[k])
    _balloon_params(config)
    positive("kc", config["kc"])
    if not isinstance(config["compensator"], bool):
        raise ParameterError("base.compensator", config["compensator"], "must be true or false")
    if config["compensator"]:
        _balloon_compensator(config)


def _balloon_check_linear(config: Config) -> None:
    _balloon_check_common(config)
    one_of("base.form", config["form"], ("full", "simplified"))


def _damping(s: NDArray[np.complex128]) -> NDArray[np.float64]:
    """Damping ratio -Re(s)/|s| of each pole (1 for a pole at the origin)."""
    mag = np.abs(s)
    out = np.ones(s.shape)
    nz = mag > 0
    out[nz] = -s.real[nz] / mag[nz]
    return out


#: A closed-loop pole with Re(s) <= MARGINAL_TOL (1 + |s|) is not counted as unstable: the
#: drag-free model's line pendulum is an undamped mode that the loop cannot move (its pole and
#: zero cancel), so its roots sit on the imaginary axis up to rounding.
MARGINAL_TOL = 1e-9

#: The swing branch: closed-loop poles with natural frequency within this factor of the fast
#: swing frequency 2 pi / T2 (exact double-pendulum value).
SWING_BAND = 1.5


def balloon_linear_run(seed: np.random.SeedSequence, config: Config) -> RunOutput:
    """One linear analysis of the balloon elevation loop (closed-loop poles, error rejection).

    Parameters
    ----------
    seed : numpy.random.SeedSequence
        Unused (the analysis draws nothing); kept for the common signature.
    config : mapping
        ``preset``, ``form``, ``kc``, ``compensator`` (bool), ``K1`` [rad/s], ``K2``
        [rad^2/s^2], ``K3`` [-] and any :class:`flexctl.balloon.params.BalloonParams` field.

    Returns
    -------
    RunOutput
        The metrics of ``KINDS["balloon-linear"]``: closed-loop poles are the roots of
        den + num of the open loop L = num/den from :func:`flexctl.balloon.model.loop_polynomials`;
        the error |thetaE/thetaS| = |den/(den + num)| is evaluated at s = j sqrt(g/l).
    """
    from flexctl.balloon import model

    p = _balloon_params(config)
    comp = _balloon_compensator(config)
    kc = float(config["kc"])
    if config["form"] == "full":
        num, den = model.loop_polynomials(p, kc, comp, "full")
    else:
        num, den = model.loop_polynomials(p, kc, comp, "simplified")
    char = np.polyadd(den, num)
    poles = np.asarray(np.roots(char), dtype=complex)
    zeta = _damping(poles)
    wn = np.abs(poles)
    w_swing = 2.0 * math.pi / model.swing_periods(p).short_exact
    is_complex = np.abs(poles.imag) > 0
    near = is_complex & (wn >= w_swing / SWING_BAND) & (wn <= w_swing * SWING_BAND)
    w1 = math.sqrt(p.g / p.l)
    s1 = 1j * w1
    mag = abs(np.polyval(den, s1) / np.polyval(char, s1))
    metrics: dict[str, float | bool] = {
        "stable": bool(np.all(poles.real <= MARGINAL_TOL * (1.0 + wn))),
        "swing_damping": float(np.min(zeta[near])) if np.any(near) else 1.0,
        "min_damping": float(np.min(zeta[is_complex])) if np.any(is_complex) else 1.0,
        "max_real_pole": float(np.max(poles.real)),
        "error_db_at_pendulum": 20.0 * math.log10(mag) if mag > 0 else -math.inf,
        "swing_frequency": float(w_swing),
    }
    return RunOutput(metrics=metrics)


_BALLOON_LINEAR = Kind(
    name="balloon-linear",
    description="balloon elevation loop, linear analysis (closed-loop poles, error rejection)",
    base_defaults=_BALLOON_BASE_LINEAR,
    parameters=_BALLOON_PARAMS,
    metrics=_BALLOON_LINEAR_METRICS,
    channels=(),
    nominal=_balloon_nominal,
    check_config=_balloon_check_linear,
    run_one=balloon_linear_run,
    run_chunk=_loop_chunk(balloon_linear_run),
)


KINDS: dict[str, Kind] = {
    _BALLOON_LINEAR.name: _BALLOON_LINEAR,
}


def get_kind(name: Any, field_name: str = "campaign.kind") -> Kind:
    """Return the registry entry ``name``; raise :class:`ParameterError` naming ``field_name``."""
    if not isinstance(name, str) or name not in KINDS:
        raise ParameterError(field_name, name, "must be one of " + ", ".join(sorted(KINDS)))
    return KINDS[name]
