"""Design files: export and import of a designer state as JSON.

For the balloon loop the file is exactly the one ``flexctl balloon analyze --design FILE`` reads
(:mod:`flexctl.balloon.design`: preset, kc, K1/K2/K3 compensator, model form, parameter
overrides; it accepts no other keys, so the designer's requirements are not stored in it). For
the other loops the file is the designer's own (``"format": "flexctl-design"``): the loop, the
gain, the compensator roots and the requirements. :func:`loads` reads both.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from flexctl.designer.plant import LoopSpec
from flexctl.designer.state import (
    DesignState,
    Requirements,
    balloon_gains,
    parse_complex,
    parse_number,
)
from flexctl.errors import ParameterError

__all__ = ["design_to_dict", "design_from_dict", "dumps", "loads"]

FORMAT = "flexctl-design"


def _pairs(roots: tuple[complex, ...]) -> list[list[float]]:
    return [[z.real, z.imag] for z in roots]


def _balloon_design(state: DesignState) -> Any:
    """The :class:`flexctl.balloon.design.Design` of a balloon state."""
    from flexctl.balloon import Compensator
    from flexctl.balloon.design import Design

    gains = balloon_gains(state)
    if (state.zeros or state.poles) and gains is None:
        raise ParameterError(
            "compensator",
            f"{len(state.zeros)} zeros, {len(state.poles)} poles",
            "must be one zero pair and one pole pair with equal real parts (K1/K2/K3 form) "
            "to export a balloon design",
            show_value=True,
        )
    comp = None if gains is None else Compensator(*gains)
    loop = state.loop
    return Design(
        preset=loop.preset, kc=state.gain, compensator=comp, model=loop.form,
        params=dict(loop.params),
    )


def design_to_dict(state: DesignState) -> dict[str, Any]:
    """JSON-ready dict of ``state``'s design.

    Balloon: the CLI's design-file object. Other loops: the designer's own format.
    """
    if state.loop.kind == "balloon":
        return dict(_balloon_design(state).as_dict())
    loop = state.loop
    req = state.requirements
    return {
        "format": FORMAT,
        "version": 1,
        "loop": {
            "kind": loop.kind,
            "expression": loop.expression,
            "axis": loop.axis,
            "params": dict(loop.params),
            "num": list(loop.num),
            "den": list(loop.den),
        },
        "gain": state.gain,
        "compensator_roots": {"zeros": _pairs(state.zeros), "poles": _pairs(state.poles)},
        "requirements": {"zeta_min": req.zeta_min, "ts_max": req.ts_max, "wn_min": req.wn_min},
    }


def _from_balloon(d: dict[str, Any]) -> DesignState:
    from flexctl.balloon.design import design_from_dict as balloon_design_from_dict
    from flexctl.designer.state import SetBalloonGains, _set_balloon

    design = balloon_design_from_dict(d)
    loop = LoopSpec(
        kind="balloon", preset=design.preset, form=design.model,
        params=tuple(sorted(design.params.items())),
    )
    state = DesignState(loop=loop, gain=design.kc)
    if design.compensator is not None:
        c = design.compensator
        state = _set_balloon(state, SetBalloonGains(c.K1, c.K2, c.K3))
    return state


def _get(d: Any, key: str, field: str) -> Any:
    if not isinstance(d, dict) or key not in d:
        raise ParameterError(field, key, "missing key in design file")
    return d[key]


def _roots(value: Any, field: str) -> tuple[complex, ...]:
    if not isinstance(value, list):
        raise ParameterError(field, value, "must be a list of [re, im] pairs")
    out = []
    for i, item in enumerate(value):
        if not (isinstance(item, list) and len(item) == 2):
            raise ParameterError(f"{field}[{i}]", item, "must be [re, im]")
        out.append(parse_complex(f"{field}[{i}]", complex(float(item[0]), float(item[1]))))
    return tuple(out)


def _opt(value: Any, field: str) -> float | None:
    return None if value is None else parse_number(field, value)


def design_from_dict(d: Any) -> DesignState:
    """Rebuild a :class:`DesignState` from a design dict (validated, one-line errors)."""
    if not isinstance(d, dict):
        raise ParameterError("design", type(d).__name__, "must be a JSON object")
    if d.get("format") != FORMAT:
        return _from_balloon(d)  # the balloon CLI's design file
    loop_d = _get(d, "loop", "design")
    params = loop_d.get("params", {}) if isinstance(loop_d, dict) else {}
    if not isinstance(params, dict):
        raise ParameterError("design.loop.params", params, "must be an object")
    loop = LoopSpec(
        kind=str(_get(loop_d, "kind", "design.loop")),
        expression=str(loop_d.get("expression", "")),
        axis=str(loop_d.get("axis", "")),
        params=tuple(sorted((str(k), parse_number(f"design.loop.params.{k}", v))
                            for k, v in params.items())),
        num=tuple(parse_number("design.loop.num", x) for x in loop_d.get("num", [])),
        den=tuple(parse_number("design.loop.den", x) for x in loop_d.get("den", [])),
    )
    gain = parse_number("design.gain", _get(d, "gain", "design"))
    if not gain > 0:
        raise ParameterError("design.gain", gain, "must be > 0")
    roots = _get(d, "compensator_roots", "design")
    req = d.get("requirements") or {}
    state = DesignState(
        loop=loop,
        gain=gain,
        zeros=_roots(_get(roots, "zeros", "design.compensator_roots"), "design.zeros"),
        poles=_roots(_get(roots, "poles", "design.compensator_roots"), "design.poles"),
        requirements=Requirements(
            zeta_min=_opt(req.get("zeta_min"), "design.requirements.zeta_min"),
            ts_max=_opt(req.get("ts_max"), "design.requirements.ts_max"),
            wn_min=_opt(req.get("wn_min"), "design.requirements.wn_min"),
        ),
    )
    from flexctl.designer.state import open_loop

    open_loop(state)  # builds and validates the plant and the compensated loop
    return state


def dumps(state: DesignState) -> str:
    """The design of ``state`` as JSON text."""
    return json.dumps(design_to_dict(state), indent=2, allow_nan=False)


def loads(text: str | bytes, current: DesignState | None = None) -> DesignState:
    """Parse design JSON text into a state (keeps ``current``'s robustness settings)."""
    try:
        d = json.loads(text, parse_constant=_no_constant)
    except (ValueError, UnicodeDecodeError) as exc:
        raise ParameterError("design", "file", f"is not valid JSON ({exc})") from None
    state = design_from_dict(d)
    if current is not None:
        state = dataclasses.replace(state, robustness=current.robustness)
    return state


def _no_constant(name: str) -> float:
    raise ParameterError("design", name, "NaN/Infinity are not allowed")


