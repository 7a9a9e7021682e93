"""StateSpaceController.step_one (one run, Python floats) against the batch path, bit for bit.

The batch path (:meth:`StateSpaceController.step_with` on two rows) multiplies by the four
matrices separately (row-wise products) and the prefilter by its stacked products; ``step_one``
multiplies by ``[C^T 0 A^T]`` and ``[D^T 0 B^T]`` and computes the prefilter's elementwise terms on
floats. Both must give the same bits (a batch row equals the run alone).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flexctl.control import lac_hac, lqg
from flexctl.control.controllers import StateSpaceController
from flexctl.loop import Measurements
from flexctl.loop.protocol import MeasurementsOne
from flexctl.spacecraft import ets6_description


@pytest.fixture(scope="module")
def controllers():
    desc = ets6_description()
    c_lqg, _ = lqg.design(desc, analyse=False)
    c_wheel, _ = lac_hac.design(desc, analyse=False)
    assert c_lqg.reference_tau_s > 0 and c_wheel.reference_tau_s == 0
    return {"lqg": StateSpaceController(c_lqg),
            "lqg-unfiltered": StateSpaceController(dataclasses.replace(c_lqg, reference_tau_s=0.0)),
            "wheel": StateSpaceController(c_wheel)}


def _bits(a) -> bytes:
    return np.asarray(a, dtype=np.float64).tobytes()


def _draw(rng, n_state, with_rate):
    """A state and a measurement of assorted magnitudes, with signed zeros now and then."""
    def vals(n):
        v = rng.standard_normal(n) * 10.0 ** rng.integers(-9, 1, n)
        v[rng.random(n) < 0.1] = -0.0
        v[rng.random(n) < 0.1] = 0.0
        return v
    state = vals(n_state)[None, :]
    att, rate, cmd = vals(3).tolist(), vals(3).tolist(), vals(3).tolist()
    cr = vals(3).tolist() if with_rate else None
    t = float(rng.integers(0, 10000)) * 0.25
    return state, MeasurementsOne(t, att, rate, cmd, cr, [0.0] * 4)


@pytest.mark.parametrize("name", ["lqg", "lqg-unfiltered", "wheel"])
@pytest.mark.parametrize("with_rate", [False, True])
def test_step_one_equals_its_row_of_the_batch_path(controllers, name, with_rate) -> None:
    ctl = controllers[name]
    rng = np.random.default_rng(17)
    n_state = ctl.initial_state(1).shape[1]
    field = "thruster_torque_nm" if ctl.actuator == "thrusters" else "wheel_torque_nm"
    for _ in range(400):
        state, m = _draw(rng, n_state, with_rate)
        other, _ = _draw(rng, n_state, with_rate)  # a second row of the batch
        one, new = ctl.step_one(state, m)
        two = lambda v: np.array([v, v])  # noqa: E731
        meas = Measurements.unchecked(m.t_s, two(m.attitude), two(m.rate), two(m.command),
                                      two(m.wheel_speed),
                                      None if m.command_rate is None else two(m.command_rate),
                                      {})
        cmds, new_b = ctl.step_with(ctl._mats, np.concatenate([state, other]), meas)
        assert one.field == field and type(one.values) is list
        assert _bits(one.values) == _bits(getattr(cmds, field)[0])
        assert new.shape == (1, n_state)
        assert _bits(new) == _bits(new_b[:1])


def test_step_one_from_rest_and_through_a_run(controllers) -> None:
    # zero state, a constant command: the controller's steps chained, against the batch path
    ctl = controllers["lqg"]
    x1 = ctl.initial_state(1)
    x2 = ctl.initial_state(2)
    m = MeasurementsOne(0.0, [0.0, -0.0, 1e-4], [0.0, 0.0, -0.0], [0.01, -0.0, 0.0], None, [])
    arr = lambda v: np.array([v, v])  # noqa: E731
    for k in range(200):
        m = m._replace(t_s=0.25 * k)
        one, x1 = ctl.step_one(x1, m)
        cmds, x2 = ctl.step_with(ctl._mats, x2, Measurements.unchecked(
            m.t_s, arr(m.attitude), arr(m.rate), arr(m.command), arr([0.0] * 4), None, {}))
        assert _bits(one.values) == _bits(cmds.thruster_torque_nm[0])
        assert _bits(x1) == _bits(x2[:1])
    assert np.abs(x1).max() > 0.0


def test_the_one_run_matrices_hold_the_four_products(controllers) -> None:
    # [C^T 0 A^T] and [D^T 0 B^T]: every column the separate product's (as the batch computes)
    for ctl in controllers.values():
        nc, m_x, m_y, off, _ = ctl._fast
        at, bt, ct, dtm = ctl._mats[:4]
        rng = np.random.default_rng(3)
        for _ in range(300):
            x = rng.standard_normal((1, nc))
            y = rng.standard_normal(6)
            sx, sy = x @ m_x, y @ m_y
            assert _bits(sx[0, :3]) == _bits(x @ ct) and _bits(sx[0, off:]) == _bits(x @ at)
            assert _bits(sy[:3]) == _bits(y[None] @ dtm) and _bits(sy[off:]) == _bits(y[None] @ bt)
