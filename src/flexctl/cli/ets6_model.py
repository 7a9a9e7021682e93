"""``flexctl ets6 modes`` and ``flexctl ets6 describe``: the ETS-VI dynamics model.

Both take ``--description FILE`` to use another spacecraft description (TOML, same schema as the
ETS-VI preset) and ``--gamma DEG`` for the paddle angle (default: the description's nominal).
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from flexctl import _validate as v
from flexctl.cli._common import add_common_flags, dump_json
from flexctl.errors import ParameterError
from flexctl.spacecraft.assembly import assemble, rotational_model
from flexctl.spacecraft.description import (
    SpacecraftDescription,
    ets6_description,
    load_description,
)
from flexctl.spacecraft.modal import cantilever_table, modal_table
from flexctl.spacecraft.paddle_frame import paddle_frame_model, reduced_model

__all__ = ["register"]

_MODELS = ("full", "rotational", "reduced")


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``modes`` and ``describe`` to the ``ets6`` group."""
    p = commands.add_parser("modes", help="system modes of the flexible-spacecraft model")
    _add_model_flags(p)
    p.add_argument("--model", default="full", help="full (20 DOF), rotational (17) or reduced")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    add_common_flags(p)
    p.set_defaults(handler=_modes)

    d = commands.add_parser("describe", help="model constants, derived inertia and couplings")
    _add_model_flags(d)
    d.add_argument("--json", action="store_true", help="print JSON instead of text")
    add_common_flags(d)
    d.set_defaults(handler=_describe)


def _add_model_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--gamma", default=None, help="paddle angle [deg] (default: nominal, 180)")
    p.add_argument("--description", default=None, metavar="FILE",
                   help="spacecraft description TOML (default: the ETS-VI preset)")


def _load(args: argparse.Namespace) -> tuple[SpacecraftDescription, float]:
    desc = ets6_description() if args.description is None else load_description(args.description)
    if args.gamma is None:
        gamma = desc.nominal_angle_rad
    else:
        gamma = math.radians(v.finite("--gamma", _float("--gamma", args.gamma)))
    return desc, gamma


def _float(field: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ParameterError(field, text, "must be a number") from None


def _modes(args: argparse.Namespace) -> int:
    model_kind = v.one_of("--model", args.model, _MODELS)
    desc, gamma = _load(args)
    if model_kind == "full":
        table = modal_table(assemble(desc, gamma))
    elif model_kind == "rotational":
        table = modal_table(rotational_model(desc, gamma))
    else:
        table = modal_table(reduced_model(desc, gamma))
    if args.json:
        dump_json(table.as_dict())
        return 0
    print(f"{desc.name}: {model_kind} model, gamma = {math.degrees(gamma):g} deg, "
          f"{len(table.modes)} modes")
    print("translation [m kg^-1/2], rotation [rad kg^-1/2 m^-1] of the mass-normalised shape; "
          "coupled axes: participation >= 0.1 %")
    head = (f"{'#':>3}  {'name':<32} {'f [Hz]':>8} {'zeta':>7}  {'x':>9} {'y':>9} {'z':>9}  "
            f"{'roll':>9} {'pitch':>9} {'yaw':>9}  couples with")
    print(head)
    print("-" * len(head))
    for m in table.modes:
        axes = " ".join(m.translation_axes + m.rotation_axes) or "-"
        tr = " ".join(f"{x:9.2e}" for x in m.translation)
        ro = " ".join(f"{x:9.2e}" for x in m.rotation)
        print(f"{m.index:3d}  {m.name:<32} {m.frequency_hz:8.4f} {m.damping:7.4f}  {tr}  {ro}  "
              f"{axes}")
    return 0


def _mat(a: Any) -> str:
    arr = np.atleast_2d(np.asarray(a, dtype=float))
    return "\n".join("    [" + ", ".join(f"{x:11.5g}" for x in row) + "]" for row in arr)


def _describe(args: argparse.Namespace) -> int:
    desc, gamma = _load(args)
    sys = assemble(desc, gamma)
    gdeg = math.degrees(gamma)
    apps = desc.appendages
    symmetric_pair = len(apps) == 2 and apps[0].type_name == apps[1].type_name
    pf = paddle_frame_model(desc) if desc.paddle_frame is not None or symmetric_pair else None
    if args.json:
        dump_json({
            "name": desc.name,
            "gamma_deg": gdeg,
            "body": {"mass_kg": desc.body.mass, "inertia_kg_m2": desc.body.inertia},
            "total_mass_kg": desc.total_mass,
            "inertia_from_parts_kg_m2": sys.inertia_parts,
            "inertia_used_kg_m2": sys.inertia,
            "appendages": [
                {"name": a.name, "type": a.type_name, "mass_kg": a.mass,
                 "inertia_kg_m2": a.inertia, "interface_point_m": a.interface_point,
                 "cg_offset_m": a.cg_offset, "dcm": sys.C[k], "eps": sys.eps[k],
                 "delta": sys.delta[k]}
                for k, a in enumerate(desc.appendages)
            ],
            "cantilever_modes": [vars(c) for c in cantilever_table(desc)],
            "paddle_frame_inertia_kg_m2": None if pf is None else pf.inertia,
            "provenance": list(desc.provenance),
        })
        return 0
    print(f"{desc.name}  ({desc.source})")
    print(f"paddle angle gamma = {gdeg:g} deg")
    print(f"\nbody: mass {desc.body.mass:g} kg, inertia about the origin [kg m^2]:")
    print(_mat(desc.body.inertia))
    for k, a in enumerate(desc.appendages):
        print(f"\nappendage {a.name!r} (type {a.type_name}): mass {a.mass:g} kg")
        print(f"  interface point R [m] (body): {np.array2string(a.interface_point)}")
        print(f"  CG offset r [m] (appendage):  {np.array2string(a.cg_offset)}")
        print("  inertia about its CG [kg m^2] (appendage frame):")
        print(_mat(a.inertia))
        print("  C(gamma) ({a} = C {b}):")
        print(_mat(sys.C[k]))
        print("  eps = C^T delta0 [kg^1/2] (body frame, columns = cantilever modes):")
        print(_mat(sys.eps[k]))
        print("  delta = R~ C^T delta0 + C^T delta1 [kg^1/2 m] (body frame):")
        print(_mat(sys.delta[k]))
    print(f"\ntotal mass m = {desc.total_mass:g} kg")
    print("total inertia from parts (18) [kg m^2]:")
    print(_mat(sys.inertia_parts))
    if desc.inertia_table is not None:
        print("total inertia used (tabulated; see docs/spacecraft.md) [kg m^2]:")
        print(_mat(sys.inertia))
    print("\ncantilever modes:")
    print(f"  {'type':<8} {'#':>2} {'name':<16} {'f [Hz]':>7} {'zeta':>6}  "
          f"{'meff a1/a2/a3 [kg]':>26}")
    for c in cantilever_table(desc):
        me = " ".join(f"{x:8.3f}" for x in c.effective_mass)
        print(f"  {c.appendage_type:<8} {c.index:2d} {c.name:<16} {c.frequency_hz:7.3f} "
              f"{c.damping:6.3f}  {me}")
    if pf is not None:
        print("\npaddle-frame model: I-bar (70) [kg m^2] = "
              + np.array2string(pf.inertia, precision=1))
    if desc.provenance:
        print("\nprovenance:")
        for note in desc.provenance:
            print(f"  - {note}")
    return 0
