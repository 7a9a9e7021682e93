"""Description schema: preset values, validation messages, direction-cosine laws."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from flexctl.errors import ParameterError
from flexctl.spacecraft import load_description, parse_description
from flexctl.spacecraft.description import elementary_rotation

# the project spec sits beside the repository (../shared/spec), in CI as here
SPEC = Path(__file__).resolve().parents[3] / "shared" / "spec" / "ets6_constants.toml"


def spec_c1(g: float) -> np.ndarray:
    """C1 as written in the spec (ets6.md section 2)."""
    s, c = math.sin(g), math.cos(g)
    return np.array([[-s, 0, -c], [0, 1, 0], [c, 0, -s]])


def spec_c2(g: float) -> np.ndarray:
    s, c = math.sin(g), math.cos(g)
    return np.array([[s, 0, c], [0, -1, 0], [c, 0, -s]])


def test_preset_spot_values(ets6):
    # transcribed from the source constant table (spec constants file)
    assert ets6.body.mass == 1652.0
    assert ets6.total_mass == pytest.approx(1810.6, abs=1e-9)
    assert ets6.body.inertia[1, 2] == 290.756
    south, north = ets6.appendages
    assert (south.name, north.name) == ("south", "north")
    assert south.mass == 79.3 and south.inertia[0, 0] == 679.879
    assert south.modes.frequency_hz.tolist() == [0.094, 0.258, 0.365, 0.807, 1.248, 2.182, 2.826]
    assert south.modes.rotational_coupling[2, 6] == -2.089
    assert north.interface_point.tolist() == [0.007576, -1.056, -0.3113]
    assert math.degrees(ets6.nominal_angle_rad) == pytest.approx(180.0)
    assert ets6.thrusters.count == 6 and ets6.wheels.count == 4
    assert [a.name for a in ets6.accelerometers] == [f"PACC{k}" for k in range(1, 7)]
    assert ets6.pitch_filter.K2 == 2.44e-4 and ets6.simulation.dynamics_step_s == 0.002
    assert len(ets6.provenance) >= 6


@pytest.mark.skipif(not SPEC.exists(), reason="spec constants file not available")
def test_preset_equals_spec_constants(ets6):
    c = tomllib.loads(SPEC.read_text())
    np.testing.assert_array_equal(ets6.body.inertia, c["body"]["inertia"])
    m = ets6.appendages[0].modes
    cm = c["paddle"]["modes"]
    np.testing.assert_array_equal(m.translational_coupling, cm["translational_coupling"])
    np.testing.assert_array_equal(m.rotational_coupling, cm["rotational_coupling"])
    np.testing.assert_array_equal(m.damping, cm["damping"])
    np.testing.assert_array_equal(ets6.inertia_table.inertia[0], c["system"]["inertia_at_180deg"])
    np.testing.assert_array_equal(ets6.thrusters.positions, c["thrusters"]["positions"])
    np.testing.assert_array_equal(ets6.thrusters.directions, c["thrusters"]["directions"])
    np.testing.assert_array_equal(ets6.wheels.distribution, c["wheels"]["distribution"])
    for k, acc in enumerate(ets6.accelerometers):
        np.testing.assert_array_equal(acc.position, c["accelerometers"]["positions"][k])
        np.testing.assert_array_equal(acc.sensitive_axis, c["accelerometers"]["sensitive_axes"][k])
        np.testing.assert_array_equal(acc.mode_shape, c["accelerometers"]["mode_shapes"][k])
    assert ets6.provenance[:6] == tuple(c["provenance"]["notes"])
    pf = ets6.paddle_frame
    np.testing.assert_array_equal(pf.printed_coupling_south,
                                  c["paddle_frame_model"]["coupling_south"])


def test_gamma_180_reproduces_printed_dcms(ets6):
    south, north = ets6.appendages
    g = math.pi
    # the printed matrices at 18 h: nonzero columns 1 and 3 (the lost column is column 2's zero)
    printed_c1 = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], dtype=float)
    printed_c2 = np.array([[0, 0, -1], [0, -1, 0], [-1, 0, 0]], dtype=float)
    np.testing.assert_allclose(south.dcm(g), printed_c1, atol=1e-15)
    np.testing.assert_allclose(north.dcm(g), printed_c2, atol=1e-15)


@pytest.mark.parametrize("gdeg", np.linspace(-360, 360, 49))
def test_dcms_follow_spec_and_are_proper_rotations(ets6, gdeg):
    g = math.radians(gdeg)
    south, north = ets6.appendages
    for app, ref in ((south, spec_c1), (north, spec_c2)):
        c = app.dcm(g)
        np.testing.assert_allclose(c, ref(g), atol=1e-15)
        np.testing.assert_allclose(c @ c.T, np.eye(3), atol=1e-14)
        # right-handed: columns satisfy c1 x c2 = c3 (rows likewise)
        np.testing.assert_allclose(np.cross(c[0], c[1]), c[2], atol=1e-14)
        assert np.linalg.det(c) == pytest.approx(1.0, abs=1e-14)


@pytest.mark.parametrize("axis", [1, 2, 3])
def test_elementary_rotation_is_frame_rotation(axis):
    a = 0.3
    r = elementary_rotation(axis, a)
    # a frame turned by +a about axis k: the body axis k is unchanged, and the vector along the
    # next axis appears turned by -a in the new frame
    e = np.eye(3)
    np.testing.assert_allclose(r @ e[axis - 1], e[axis - 1])
    nxt = e[axis % 3]
    after = e[(axis + 1) % 3]
    np.testing.assert_allclose(r @ nxt, math.cos(a) * nxt - math.sin(a) * after, atol=1e-15)


def _expect(data, match):
    with pytest.raises(ParameterError, match=match):
        parse_description(data)


def test_shape_error_names_key(preset_data):
    preset_data["paddle"]["modes"]["translational_coupling"] = [
        r[:6] for r in preset_data["paddle"]["modes"]["translational_coupling"]
    ]
    with pytest.raises(ParameterError) as exc:
        parse_description(preset_data)
    assert str(exc.value) == "paddle.modes.translational_coupling: expected 3 x 7, got 3 x 6"


def test_mass_matrix_not_spd_is_rejected(preset_data):
    preset_data["paddle"]["modes"]["rotational_coupling"][0][0] = 1000.0
    _expect(preset_data, r"^mass matrix M\(gamma = 180 deg\): must be symmetric positive definite")


def test_inertia_not_spd_is_rejected(preset_data):
    preset_data["body"]["inertia"][0][0] = -1.0
    _expect(preset_data, r"^body.inertia: must be positive definite")
    preset_data["body"]["inertia"][0][0] = 3679.257
    preset_data["body"]["inertia"][0][1] = 0.0
    _expect(preset_data, r"^body.inertia: must be symmetric")


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda d: d["body"].update(foo=1), r"^body.foo: unknown key"),
        (lambda d: d["mounts"][1]["rotation"].update(post=[[1, 0, 0], [0, 1, 0], [0, 0, -1]]),
         r"^mounts\[1\].rotation.post: must be right-handed"),
        (lambda d: d["mounts"][0]["rotation"].update(pre=[[1, 0, 0], [0, 1, 0], [0, 1, 1]]),
         r"^mounts\[0\].rotation.pre: must be orthonormal"),
        (lambda d: d["mounts"][0]["rotation"].update(axis=4), r"^mounts\[0\].rotation.axis"),
        (lambda d: d["mounts"][0].update(type="antenna"), r"^mounts\[0\].type: must name"),
        (lambda d: d["system"].update(total_mass=1800.0), r"^system.total_mass: must equal"),
        (lambda d: d["paddle"]["modes"].update(damping=[0.005] * 6 + [1.2]),
         r"^paddle.modes.damping: must be in \[0, 1\)"),
        (lambda d: d["paddle"]["modes"].update(frequency_hz=[0.0] * 7),
         r"^paddle.modes.frequency_hz: must be > 0"),
        (lambda d: d["accelerometers"][0].update(point="P9"), r"^accelerometers\[0\].point"),
        (lambda d: d["thrusters"]["alpha_deg"].__setitem__(0, 10.0),
         r"^thrusters.directions: must equal"),
        (lambda d: d["wheels"].update(count=3), r"^wheels.distribution: expected 3 x 3, got 3 x 4"),
        (lambda d: d["paddle"].update(mass=-1.0), r"^paddle.mass: must be > 0"),
        (lambda d: d["body"].pop("mass"), r"^body.mass: is required"),
    ],
)
def test_validation_messages(preset_data, edit, match):
    edit(preset_data)
    _expect(preset_data, match)


def test_user_file_roundtrip(tmp_path, ets6):
    from importlib import resources

    text = resources.files("flexctl.spacecraft").joinpath("presets/ets6.toml").read_text()
    path = tmp_path / "mine.toml"
    path.write_text(text.replace('name = "ETS-VI"', 'name = "my sat"'))
    d = load_description(path)
    assert d.name == "my sat"
    np.testing.assert_array_equal(d.appendages[1].modes.rotational_coupling,
                                  ets6.appendages[1].modes.rotational_coupling)


def test_load_errors(tmp_path):
    with pytest.raises(ParameterError, match="cannot be read"):
        load_description(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[body\nmass = 1")
    with pytest.raises(ParameterError, match="is not valid TOML"):
        load_description(bad)


def test_thruster_force_convention(ets6):
    th = ets6.thrusters
    # source control-axis table: 1A +roll (+Z, +Y)... the force on the body is -exhaust
    g = th.generalized_force_matrix()
    expected_sign = {"+roll": (3, 1), "-roll": (3, -1), "+pitch": (4, 1), "-pitch": (4, -1),
                     "+yaw": (5, 1), "-yaw": (5, -1)}
    for k, ax in enumerate(th.axis_of):
        row, sign = expected_sign[ax]
        assert np.sign(g[row, k]) == sign
        np.testing.assert_allclose(g[:3, k], -th.directions[k])
        np.testing.assert_allclose(g[3:, k], np.cross(th.positions[k], -th.directions[k]))


def test_wheel_pseudo_inverse_is_three_quarters_transpose(ets6):
    h = ets6.wheels.distribution
    np.testing.assert_allclose(ets6.wheels.pseudo_inverse, 0.75 * h.T, atol=1e-12)


def test_dataclasses_validate_when_built_directly(ets6):
    from dataclasses import replace

    from flexctl.spacecraft.description import CantileverModes, PitchFilter, SpacecraftDescription

    with pytest.raises(ParameterError) as exc:
        CantileverModes(("bend 1",), [1.0], [0.01], [[1.0, 2.0], [0, 0], [0, 0]],
                        [[0.0], [0.0], [0.0]])
    assert str(exc.value) == "modes.translational_coupling: expected 3 x 1, got 3 x 2"
    with pytest.raises(ParameterError, match=r"^pitch_filter.K2: must be > 0"):
        PitchFilter(0.06, -1.0, 0.25)
    bad_acc = replace(ets6.accelerometers[0], mount="east")
    with pytest.raises(ParameterError, match=r"^accelerometers\[0\].mount: must name a mount"):
        replace(ets6, accelerometers=(bad_acc,))
    heavy = replace(ets6.appendages[0].modes, rotational_coupling=np.full((3, 7), 300.0))
    app = replace(ets6.appendages[0], modes=heavy)
    with pytest.raises(ParameterError, match="must be symmetric positive definite"):
        SpacecraftDescription("x", ets6.body, (app,), nominal_angle_rad=math.pi)
