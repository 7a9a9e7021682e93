"""The loops the designer can open: the balloon elevation loop, ETS-VI axes, any TF expression.

A :class:`LoopSpec` says which loop and with which plant-parameter overrides; :func:`build_plant`
turns it into a :class:`Plant` (numerator and denominator of the uncompensated open loop at unit
loop gain, plus what the views need to know about it). Plants are cached on the spec.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from flexctl._validate import one_of, positive
from flexctl.errors import ParameterError

__all__ = [
    "LOOP_KINDS",
    "ETS6_AXES",
    "LoopSpec",
    "Plant",
    "loop_spec_from_name",
    "build_plant",
]

LOOP_KINDS = ("balloon", "ets6", "expr", "coefficients")
ETS6_AXES = ("roll", "pitch", "yaw")
#: Balloon parameters offered as sliders (name, lower factor, upper factor of the preset value).
BALLOON_SLIDERS = ("I_T", "I_G", "l", "r", "M")


@dataclass(frozen=True)
class LoopSpec:
    """Which loop the designer works on.

    Parameters
    ----------
    kind : {"balloon", "ets6", "expr", "coefficients"}
        Loop family (``"coefficients"``: ``num``/``den`` given directly).
    expression : str
        Transfer-function text for ``kind="expr"``, e.g. ``"(s+2)/(s*(s^2+2*s+5))"``.
    axis : {"roll", "pitch", "yaw"}
        ETS-VI axis for ``kind="ets6"``.
    form : {"simplified", "full"}
        Balloon model form (``l -> inf``, the default of ``flexctl balloon analyze`` and of the
        preset's tuned compensator; or the full double pendulum).
    preset : str
        Balloon preset name.
    params : tuple of (str, float)
        Plant-parameter overrides (SI units), e.g. ``(("I_T", 12.0),)``.
    num, den : tuple of float
        Open-loop coefficients, highest power first, for ``kind="coefficients"``.
    """

    kind: str
    expression: str = ""
    axis: str = ""
    form: str = "simplified"
    preset: str = "30cm"
    params: tuple[tuple[str, float], ...] = field(default=())
    num: tuple[float, ...] = ()
    den: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        one_of("loop.kind", self.kind, LOOP_KINDS)
        if self.kind == "ets6":
            one_of("loop.axis", self.axis, ETS6_AXES)
        if self.kind == "balloon":
            one_of("loop.form", self.form, ("full", "simplified"))
        for name, value in self.params:
            positive(f"plant.{name}", value)

    def with_param(self, name: str, value: float) -> LoopSpec:
        """Return a copy with plant parameter ``name`` set to ``value``."""
        rest = tuple((k, v) for k, v in self.params if k != name)
        return dataclasses.replace(self, params=tuple(sorted(rest + ((name, float(value)),))))


@dataclass(frozen=True)
class Plant:
    """Uncompensated open loop at unit loop gain, ``L0(s) = num(s)/den(s)``.

    Attributes
    ----------
    num, den : tuple of float
        Polynomial coefficients, highest power first.
    label : str
        Human-readable description.
    swing_band : tuple of float or None
        Long-period swing band (rad/s) to shade on the Bode plots (balloon only).
    swing_marks : tuple of float
        Swing frequencies (rad/s) to mark.
    parameters : tuple of (str, float)
        The plant parameters with their current values (SI units), for the sliders.
    default_gain : float
        Suggested loop gain.
    default_zeros, default_poles : tuple of complex
        Starting compensator roots (upper members of conjugate pairs).
    """

    num: tuple[float, ...]
    den: tuple[float, ...]
    label: str
    swing_band: tuple[float, float] | None = None
    swing_marks: tuple[float, ...] = ()
    parameters: tuple[tuple[str, float], ...] = ()
    default_gain: float = 1.0
    default_zeros: tuple[complex, ...] = ()
    default_poles: tuple[complex, ...] = ()


def loop_spec_from_name(loop: str) -> LoopSpec:
    """Map the CLI's ``--loop`` value to a :class:`LoopSpec`.

    ``"balloon"``, ``"ets6-roll"``, ``"ets6-pitch"``, ``"ets6-yaw"``; anything else is taken as a
    transfer-function expression (parsed safely, never evaluated).
    """
    text = str(loop).strip()
    if text == "balloon":
        return LoopSpec(kind="balloon")
    if text.startswith("ets6-"):
        return LoopSpec(kind="ets6", axis=text[len("ets6-") :])
    if not text:
        raise ParameterError(
            "--loop", loop, "must be balloon, ets6-roll|pitch|yaw or a TF expression"
        )
    return LoopSpec(kind="expr", expression=text)


def _num_den(sys: Any) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Numerator and denominator of a SISO system (anything flexctl.lti.convert accepts)."""
    from flexctl.lti.convert import as_siso

    siso = as_siso(sys, field="loop")
    return _clean(siso.num, siso.den)


def _clean(num: Any, den: Any) -> tuple[tuple[float, ...], tuple[float, ...]]:
    num = np.trim_zeros(np.asarray(num, dtype=float), "f")
    den = np.trim_zeros(np.asarray(den, dtype=float), "f")
    if num.size == 0 or not np.any(num):
        raise ParameterError("loop", "0", "transfer function must not be zero")
    if den.size == 0:
        raise ParameterError("loop", "den=0", "denominator must not be zero")
    if num.size > den.size:
        raise ParameterError("loop", f"order {num.size - 1}/{den.size - 1}", "must be proper")
    if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
        raise ParameterError("loop", "coefficients", "must be finite")
    scale = den[0]
    return tuple(float(x) for x in num / scale), tuple(float(x) for x in den / scale)


def _balloon_params(spec: LoopSpec) -> Any:
    from flexctl.balloon import preset

    p = preset(spec.preset)
    overrides = dict(spec.params)
    return p.replace(**overrides) if overrides else p


def balloon_params(spec: LoopSpec) -> Any:
    """The :class:`flexctl.balloon.BalloonParams` of a balloon spec (preset plus overrides)."""
    if spec.kind != "balloon":
        raise ParameterError("loop.kind", spec.kind, "must be balloon for balloon parameters")
    return _balloon_params(spec)


def _balloon_plant(spec: LoopSpec) -> Plant:
    from flexctl.balloon import model

    p = _balloon_params(spec)
    form: Any = spec.form
    num, den = _num_den(model.open_loop(p, kc=1.0, compensator=None, form=form))
    periods = model.swing_periods(p)
    w1 = 2 * math.pi / periods.long_exact
    w2 = 2 * math.pi / periods.short_exact
    return Plant(
        num=num,
        den=den,
        label=f"balloon {spec.preset} ({spec.form} model)",
        swing_band=(0.8 * w1, 1.2 * w1),
        swing_marks=(w1, w2),
        parameters=tuple((k, float(getattr(p, k))) for k in BALLOON_SLIDERS),
        default_gain=5.0,
    )


def _expr_plant(spec: LoopSpec) -> Plant:
    if spec.kind == "coefficients":
        num, den = _clean(spec.num, spec.den)
    else:
        from flexctl.expr import parse_transfer_function

        num, den = _num_den(tuple(parse_transfer_function(spec.expression)))
    scale = dict(spec.params).get("frequency_scale", 1.0)
    if scale != 1.0:
        num, den = _frequency_scaled(num, den, scale)
    return Plant(
        num=num,
        den=den,
        label=spec.expression or f"num={list(spec.num)}, den={list(spec.den)}",
        parameters=(("frequency_scale", scale),),
        default_gain=1.0,
    )


def _frequency_scaled(
    num: tuple[float, ...], den: tuple[float, ...], f: float
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Scale every pole and zero by ``f`` at unchanged high-frequency gain: ``L(s/f)``."""
    n = np.asarray(num) * f ** -np.arange(len(num) - 1, -1, -1.0)
    d = np.asarray(den) * f ** -np.arange(len(den) - 1, -1, -1.0)
    return _clean(n, d)


#: PD zero of the ETS-VI loops' starting compensator (rad/s) and the crossover it aims at.
ETS6_PD_ZERO = 0.05
ETS6_CROSSOVER = 0.1


def _ets6_plant(spec: LoopSpec) -> Plant:
    """Reduced attitude model (85)-(89) of ETS-VI, torque -> attitude of one axis.

    The rigid double integrator plus the antisymmetric (attitude-coupled) paddle modes, at the
    nominal paddle angle (180 deg). The starting compensator is a PD, ``K (s + a)`` with
    ``a = ETS6_PD_ZERO`` and ``K`` (N m s/rad) putting the rigid-body crossover at
    ``ETS6_CROSSOVER``, well below the first flexible mode.
    """
    from flexctl.spacecraft import ets6_description, reduced_axis_tf

    num, den = _num_den(reduced_axis_tf(ets6_description(), spec.axis))
    wc, a = ETS6_CROSSOVER, ETS6_PD_ZERO
    hf_gain = num[0]  # L0 ~ hf_gain / s^2 below the flexible modes
    k = wc**2 / (abs(hf_gain) * abs(complex(a, wc)))
    return Plant(
        num=num,
        den=den,
        label=f"ETS-VI {spec.axis}: torque -> attitude, reduced model, PD start",
        default_gain=float(k),
        default_zeros=(complex(-a, 0.0),),
    )


@lru_cache(maxsize=128)
def build_plant(spec: LoopSpec) -> Plant:
    """Build (and cache) the plant of ``spec``."""
    if spec.kind == "balloon":
        return _balloon_plant(spec)
    if spec.kind in ("expr", "coefficients"):
        return _expr_plant(spec)
    return _ets6_plant(spec)
