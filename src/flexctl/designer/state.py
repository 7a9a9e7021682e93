"""Designer state per browser session, and the pure edits that change it.

A session's state is one frozen :class:`DesignState`. Every user action is an *edit* (a small
frozen dataclass); :func:`update` applies it and returns the new state. Bad input never raises
out of :func:`update`: the state comes back unchanged except for :attr:`DesignState.error`, the
one-line message the page shows.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flexctl._validate import finite, one_of, positive
from flexctl.designer import _analysis
from flexctl.designer.plant import LoopSpec, Plant, build_plant
from flexctl.errors import FlexctlError, ParameterError

__all__ = [
    "Requirements",
    "Robustness",
    "DesignState",
    "Edit",
    "SetGain",
    "MoveRoot",
    "AddRoot",
    "RemoveRoot",
    "SetBalloonGains",
    "SetPlantParam",
    "SetLoop",
    "SetRequirements",
    "SetRobustness",
    "PickLocus",
    "SetCompensator",
    "initial_state",
    "update",
    "parse_number",
    "parse_complex",
    "expand_pairs",
    "open_loop",
    "balloon_gains",
]

ROOT_KINDS = ("zero", "pole")


@dataclass(frozen=True)
class Requirements:
    """Design requirements drawn as shaded regions of the s-plane (``None``: not set).

    Attributes
    ----------
    zeta_min : float or None
        Minimum damping ratio of every closed-loop pole, in (0, 1].
    ts_max : float or None
        Maximum 2 % settling time (s); a pole meets it when ``-Re(p) >= 4 / ts_max``.
    wn_min : float or None
        Minimum natural frequency ``|p|`` (rad/s).
    """

    zeta_min: float | None = None
    ts_max: float | None = None
    wn_min: float | None = None

    def __post_init__(self) -> None:
        if self.zeta_min is not None:
            z = finite("requirements.zeta_min", self.zeta_min)
            if not 0.0 < z <= 1.0:
                raise ParameterError("requirements.zeta_min", self.zeta_min, "must be in (0, 1]")
        if self.ts_max is not None:
            positive("requirements.ts_max", self.ts_max)
        if self.wn_min is not None:
            positive("requirements.wn_min", self.wn_min)


@dataclass(frozen=True)
class Robustness:
    """Robustness overlay: loci for a plant parameter scaled over ``1 +- spread``.

    Attributes
    ----------
    parameter : str or None
        Plant parameter to vary (``"swing_frequency"`` for the balloon scales the gondola's swing
        frequency through ``I_G``), ``None`` for no overlay.
    spread : float
        Relative half-range, in (0, 0.9].
    samples : int
        Number of parameter values, 2 to 15.
    """

    parameter: str | None = None
    spread: float = 0.2
    samples: int = 5

    def __post_init__(self) -> None:
        s = finite("robustness.spread", self.spread)
        if not 0.0 < s <= 0.9:
            raise ParameterError("robustness.spread", self.spread, "must be in (0, 0.9]")
        if isinstance(self.samples, bool) or not isinstance(self.samples, int):
            raise ParameterError("robustness.samples", self.samples, "must be an integer")
        if not 2 <= self.samples <= 15:
            raise ParameterError("robustness.samples", self.samples, "must be in 2..15")


@dataclass(frozen=True)
class DesignState:
    """Everything one browser session is designing.

    Attributes
    ----------
    loop : LoopSpec
        The plant and its parameter overrides.
    gain : float
        Loop gain ``K`` (> 0); the loop is ``K C(s) L0(s)`` with unity negative feedback.
    zeros, poles : tuple of complex
        Compensator ``C(s) = prod(s - z) / prod(s - p)`` (rad/s). An entry with a positive
        imaginary part stands for the conjugate pair; real entries have imaginary part 0.
    requirements : Requirements
    robustness : Robustness
    pick : LocusPick or None
        Last click on the locus (gain, damping and natural frequency there).
    error : str or None
        Message of the last edit that was refused (one line), ``None`` if it was accepted.
    revision : int
        Number of accepted edits.
    """

    loop: LoopSpec
    gain: float
    zeros: tuple[complex, ...] = ()
    poles: tuple[complex, ...] = ()
    requirements: Requirements = field(default_factory=Requirements)
    robustness: Robustness = field(default_factory=Robustness)
    pick: _analysis.LocusPick | None = None
    error: str | None = None
    revision: int = 0


# ---- edits -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class SetGain:
    """Set the loop gain; ``value`` is a number or the text typed in the entry box."""

    value: float | str


@dataclass(frozen=True)
class MoveRoot:
    """Move compensator ``kind`` ("zero" / "pole") number ``index`` to ``s`` (rad/s).

    A real root stays on the real axis; a complex pair stays a pair (its upper member at ``s``).
    """

    kind: str
    index: int
    s: complex


@dataclass(frozen=True)
class AddRoot:
    """Add a compensator zero or pole at ``s`` (text like ``"-2"`` or ``"-1+2j"``, or complex)."""

    kind: str
    s: complex | str


@dataclass(frozen=True)
class RemoveRoot:
    """Remove compensator ``kind`` number ``index`` (a complex pair goes as a whole)."""

    kind: str
    index: int


@dataclass(frozen=True)
class SetBalloonGains:
    """Set the balloon compensator from K1, K2, K3 (numbers or typed text)."""

    K1: float | str
    K2: float | str
    K3: float | str


@dataclass(frozen=True)
class SetPlantParam:
    """Set plant parameter ``name`` (SI units) to ``value``."""

    name: str
    value: float | str


@dataclass(frozen=True)
class SetLoop:
    """Switch to another loop (for instance a newly typed TF expression), keeping the gain."""

    loop: LoopSpec | str


@dataclass(frozen=True)
class SetRequirements:
    """Set the requirement regions (``None`` or empty text clears one)."""

    zeta_min: float | str | None = None
    ts_max: float | str | None = None
    wn_min: float | str | None = None


@dataclass(frozen=True)
class SetRobustness:
    """Choose the robustness-overlay parameter (``None``: off), its spread and sample count."""

    parameter: str | None
    spread: float | str = 0.2
    samples: int = 5


@dataclass(frozen=True)
class PickLocus:
    """A click on the s-plane at ``s``: set the gain to the locus gain there (``at(s)``).

    The click snaps to the nearest computed locus point, distances measured in units of
    ``scale = (x_scale, y_scale)`` (the plot's visible width and height, rad/s), so that "nearest"
    means nearest on the screen.
    """

    s: complex
    scale: tuple[float, float] = (1.0, 1.0)


@dataclass(frozen=True)
class SetCompensator:
    """Replace the compensator (and optionally the gain), e.g. after the robust tuner ran."""

    zeros: tuple[complex, ...]
    poles: tuple[complex, ...]
    gain: float | None = None


Edit = (
    SetGain
    | MoveRoot
    | AddRoot
    | RemoveRoot
    | SetBalloonGains
    | SetPlantParam
    | SetLoop
    | SetRequirements
    | SetRobustness
    | PickLocus
    | SetCompensator
)


# ---- parsing helpers (no eval) ---------------------------------------------------------------
def parse_number(field_name: str, value: float | str) -> float:
    """A finite float from a number or typed text (``float()`` only, never ``eval``)."""
    if isinstance(value, str):
        text = value.strip()
        try:
            value = float(text)
        except ValueError:
            raise ParameterError(field_name, text, "must be a number") from None
    return finite(field_name, value)


def parse_complex(field_name: str, value: complex | str) -> complex:
    """A finite complex number from a number or text such as ``"-1+2j"`` / ``"-1+2i"``."""
    if isinstance(value, str):
        text = value.strip().replace(" ", "").replace("i", "j")
        try:
            z = complex(text)
        except ValueError:
            raise ParameterError(field_name, value, "must be a number like -2 or -1+2j") from None
    else:
        z = complex(value)
    if not (math.isfinite(z.real) and math.isfinite(z.imag)):
        raise ParameterError(field_name, value, "must be finite")
    return z


def _normalise_root(z: complex) -> complex:
    """Upper member of a pair (imag > 0) or a real root (imag == 0)."""
    return complex(z.real, abs(z.imag))


def expand_pairs(roots: tuple[complex, ...]) -> np.ndarray:
    """All roots, each complex entry followed by its conjugate."""
    out: list[complex] = []
    for z in roots:
        out.append(complex(z))
        if z.imag != 0.0:
            out.append(complex(z.real, -z.imag))
    return np.asarray(out, dtype=complex)


def open_loop(state: DesignState) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Numerator and denominator of ``C(s) L0(s)`` at unit loop gain."""
    return compensated(build_plant(state.loop), state.zeros, state.poles)


def compensated(
    plant: Plant, zeros: tuple[complex, ...], poles: tuple[complex, ...]
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``C(s) L0(s)`` coefficients for the monic compensator with ``zeros`` / ``poles``."""
    cn = np.real(np.poly(expand_pairs(zeros))) if zeros else np.ones(1)
    cd = np.real(np.poly(expand_pairs(poles))) if poles else np.ones(1)
    num = np.polymul(cn, plant.num)
    den = np.polymul(cd, plant.den)
    if num.size > den.size:
        raise ParameterError(
            "compensator", f"{len(expand_pairs(zeros))} zeros", "loop must stay proper"
        )
    return tuple(float(x) for x in num), tuple(float(x) for x in den)


def balloon_gains(state: DesignState) -> tuple[float, float, float] | None:
    """K1, K2, K3 if the compensator has the balloon form (one zero pair, one pole pair)."""
    if len(state.zeros) != 1 or len(state.poles) != 1:
        return None
    z, p = state.zeros[0], state.poles[0]
    if z.imag <= 0 or p.imag <= 0:
        return None
    k1 = -2.0 * p.real
    k2 = abs(p) ** 2
    if not math.isclose(-2.0 * z.real, k1, rel_tol=1e-9, abs_tol=1e-12):
        return None
    k3 = 1.0 - abs(z) ** 2 / k2
    return (k1, k2, k3)


# ---- the update function ---------------------------------------------------------------------
def initial_state(loop: LoopSpec) -> DesignState:
    """State on opening ``loop``: default gain, no compensator (balloon: the preset's default)."""
    plant = build_plant(loop)
    state = DesignState(
        loop=loop, gain=plant.default_gain, zeros=plant.default_zeros, poles=plant.default_poles
    )
    if loop.kind == "balloon":
        from flexctl.balloon.params import DEFAULT_COMPENSATORS

        gains = DEFAULT_COMPENSATORS.get(loop.preset)
        if gains is not None:
            state = _set_balloon(state, SetBalloonGains(*gains))
        state = dataclasses.replace(
            state, robustness=Robustness(parameter="swing_frequency", spread=0.2, samples=5)
        )
    return state


def _kind(kind: str) -> str:
    return one_of("compensator.kind", kind, ROOT_KINDS)


def _roots(state: DesignState, kind: str) -> tuple[complex, ...]:
    return state.zeros if _kind(kind) == "zero" else state.poles


def _with_roots(state: DesignState, kind: str, roots: tuple[complex, ...]) -> DesignState:
    if kind == "zero":
        new = dataclasses.replace(state, zeros=roots)
    else:
        new = dataclasses.replace(state, poles=roots)
    _check_gain(new, new.gain, new.gain)  # raises if the loop becomes improper, too
    return new


def _index(kind: str, roots: tuple[complex, ...], index: int) -> int:
    if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(roots):
        raise ParameterError(f"compensator.{kind}s.index", index, f"must be in 0..{len(roots) - 1}")
    return index


#: Loop gains allowed: 1/GAIN_RANGE .. GAIN_RANGE times the loop's characteristic gain
#: (``RootLocusData.gain_scale``).
GAIN_RANGE = 1e12
#: Compensator roots must satisfy ``ROOT_RANGE[0] <= |s| / plant scale <= ROOT_RANGE[1]`` (or
#: ``s = 0``); the plant scale is the largest plant pole or zero modulus (1 rad/s if none).
ROOT_RANGE = (1e-9, 1e6)


def _check_gain(state: DesignState, k: float, value: Any) -> float:
    if not k > 0.0:
        raise ParameterError("gain", value, "must be > 0")
    num, den = open_loop(state)
    scale = _analysis.gain_scale(num, den)
    lo, hi = scale / GAIN_RANGE, scale * GAIN_RANGE
    if not lo <= k <= hi:
        raise ParameterError(
            "gain", value, f"must be in [{lo:.3g}, {hi:.3g}] (1e-12..1e12 x the loop's scale)"
        )
    return k


def _set_gain(state: DesignState, edit: SetGain) -> DesignState:
    k = _check_gain(state, parse_number("gain", edit.value), edit.value)
    return dataclasses.replace(state, gain=k, pick=None)


def _check_root(state: DesignState, field_name: str, s: complex) -> complex:
    plant = build_plant(state.loop)
    mags = [abs(r) for poly in (plant.num, plant.den) if len(poly) > 1 for r in np.roots(poly)]
    scale = max([m for m in mags if m > 0.0], default=1.0)
    lo, hi = ROOT_RANGE[0] * scale, ROOT_RANGE[1] * scale
    if s != 0 and not lo <= abs(s) <= hi:
        raise ParameterError(field_name, s, f"|s| must be 0 or in [{lo:.3g}, {hi:.3g}] rad/s")
    return s


def _move(state: DesignState, edit: MoveRoot) -> DesignState:
    roots = _roots(state, edit.kind)
    i = _index(edit.kind, roots, edit.index)
    s = _check_root(state, f"compensator.{edit.kind}s[{i}]",
                    parse_complex(f"compensator.{edit.kind}s[{i}]", edit.s))
    if roots[i].imag == 0.0:
        new = complex(s.real, 0.0)
    else:
        new = _normalise_root(s)
        if new.imag == 0.0:
            raise ParameterError(
                f"compensator.{edit.kind}s[{i}]", s, "a complex pair must stay off the real axis"
            )
    return _with_roots(state, edit.kind, roots[:i] + (new,) + roots[i + 1 :])


def _add(state: DesignState, edit: AddRoot) -> DesignState:
    roots = _roots(state, edit.kind)
    field_name = f"compensator.new_{edit.kind}"
    s = _check_root(state, field_name, parse_complex(field_name, edit.s))
    return _with_roots(state, edit.kind, roots + (_normalise_root(s),))


def _remove(state: DesignState, edit: RemoveRoot) -> DesignState:
    roots = _roots(state, edit.kind)
    i = _index(edit.kind, roots, edit.index)
    return _with_roots(state, edit.kind, roots[:i] + roots[i + 1 :])


def _set_balloon(state: DesignState, edit: SetBalloonGains) -> DesignState:
    from flexctl.balloon import Compensator

    comp = Compensator(
        K1=parse_number("K1", edit.K1),
        K2=parse_number("K2", edit.K2),
        K3=parse_number("K3", edit.K3),
    )
    poles, zeros = _pairs_of(comp)
    return dataclasses.replace(state, zeros=zeros, poles=poles)


def _pairs_of(comp: Any) -> tuple[tuple[complex, ...], tuple[complex, ...]]:
    """(poles, zeros) of a balloon Compensator as upper-half-plane representatives."""
    poles, zeros = comp.poles_zeros()
    return _representatives(poles), _representatives(zeros)


def _representatives(roots: Any) -> tuple[complex, ...]:
    """Real roots and the upper member of each complex pair."""
    return tuple(complex(z) for z in np.atleast_1d(np.asarray(roots, dtype=complex)) if z.imag >= 0)


def _set_param(state: DesignState, edit: SetPlantParam) -> DesignState:
    value = parse_number(f"plant.{edit.name}", edit.value)
    plant = build_plant(state.loop)
    if edit.name not in dict(plant.parameters):
        raise ParameterError("plant", edit.name, "is not a parameter of this loop")
    loop = state.loop.with_param(edit.name, value)
    build_plant(loop)  # validates (e.g. the balloon dataclass refuses I_T <= 0)
    new = dataclasses.replace(state, loop=loop, pick=None)
    _check_gain(new, new.gain, new.gain)
    return new


def _set_loop(state: DesignState, edit: SetLoop) -> DesignState:
    from flexctl.designer.plant import loop_spec_from_name
    from flexctl.designer.robust import robustness_parameters

    loop = loop_spec_from_name(edit.loop) if isinstance(edit.loop, str) else edit.loop
    build_plant(loop)
    rob = state.robustness
    if rob.parameter is not None and rob.parameter not in robustness_parameters(loop):
        rob = dataclasses.replace(rob, parameter=None)  # that parameter does not exist there
    new = dataclasses.replace(state, loop=loop, pick=None, robustness=rob)
    open_loop(new)
    return new


def _opt(field_name: str, value: float | str | None) -> float | None:
    if value is None or (isinstance(value, str) and not value.strip()):
        return None
    return parse_number(field_name, value)


def _set_requirements(state: DesignState, edit: SetRequirements) -> DesignState:
    req = Requirements(
        zeta_min=_opt("requirements.zeta_min", edit.zeta_min),
        ts_max=_opt("requirements.ts_max", edit.ts_max),
        wn_min=_opt("requirements.wn_min", edit.wn_min),
    )
    return dataclasses.replace(state, requirements=req)


def _set_robustness(state: DesignState, edit: SetRobustness) -> DesignState:
    from flexctl.designer.robust import robustness_parameters

    if edit.parameter is not None:
        one_of("robustness.parameter", edit.parameter, robustness_parameters(state.loop))
    rob = Robustness(
        parameter=edit.parameter,
        spread=parse_number("robustness.spread", edit.spread),
        samples=edit.samples,
    )
    return dataclasses.replace(state, robustness=rob)


def _pick(state: DesignState, edit: PickLocus) -> DesignState:
    s = parse_complex("pick.s", edit.s)
    sx = positive("pick.scale[0]", edit.scale[0])
    sy = positive("pick.scale[1]", edit.scale[1])
    num, den = open_loop(state)
    lines = _analysis.locus(num, den)
    roots = lines.roots[lines.gains > 0].ravel()  # K = 0 rows are the open-loop poles
    roots = roots[np.isfinite(roots)]
    dist = ((roots.real - s.real) / sx) ** 2 + ((roots.imag - s.imag) / sy) ** 2
    q = _analysis.pick(num, den, complex(roots[int(np.argmin(dist))]))
    if not (math.isfinite(q.gain) and q.gain > 0.0):
        raise ParameterError("pick", s, "is not near the K > 0 locus")
    return dataclasses.replace(state, gain=q.gain, pick=q)


def _set_compensator(state: DesignState, edit: SetCompensator) -> DesignState:
    zeros = tuple(
        _normalise_root(_check_root(state, "compensator.zeros", parse_complex("c", z)))
        for z in edit.zeros
    )
    poles = tuple(
        _normalise_root(_check_root(state, "compensator.poles", parse_complex("c", p)))
        for p in edit.poles
    )
    new = dataclasses.replace(state, zeros=zeros, poles=poles, pick=None)
    _check_gain(new, new.gain, new.gain)
    if edit.gain is not None:
        new = _set_gain(new, SetGain(edit.gain))
    return new


_HANDLERS: dict[type, Callable[[DesignState, Any], DesignState]] = {
    SetGain: _set_gain,
    MoveRoot: _move,
    AddRoot: _add,
    RemoveRoot: _remove,
    SetBalloonGains: _set_balloon,
    SetPlantParam: _set_param,
    SetLoop: _set_loop,
    SetRequirements: _set_requirements,
    SetRobustness: _set_robustness,
    PickLocus: _pick,
    SetCompensator: _set_compensator,
}


def update(state: DesignState, edit: Edit) -> DesignState:
    """Apply ``edit`` to ``state`` and return the new state (``state`` itself is not changed).

    A refused edit (bad number, K3 outside (0, 1), unparsable expression, improper loop...) gives
    back ``state`` with :attr:`DesignState.error` set to the one-line message.
    """
    handler = _HANDLERS.get(type(edit))
    if handler is None:
        return dataclasses.replace(state, error=f"unknown edit {type(edit).__name__}")
    try:
        new = handler(state, edit)
    except FlexctlError as exc:
        return dataclasses.replace(state, error=str(exc))
    return dataclasses.replace(new, error=None, revision=state.revision + 1)
