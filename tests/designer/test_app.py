"""The Panel/Bokeh page without a server: edits reach the data sources and the read-outs."""

from __future__ import annotations

import control
import numpy as np
import pytest

from flexctl.designer.app import DesignerApp
from flexctl.designer.plant import LoopSpec
from flexctl.designer.state import SetGain

TEXTBOOK = LoopSpec(kind="coefficients", num=(1.0,), den=(1.0, 3.0, 2.0, 0.0))


def test_sources_follow_edits() -> None:
    app = DesignerApp(TEXTBOOK)
    app.gain_entry.value = "6"
    assert app.state.gain == 6.0 and app.state.error is None
    cl = control.poles(control.feedback(control.tf([6.0], [1.0, 3.0, 2.0, 0.0]), 1))
    xs = np.asarray(app.sources["cl_poles"].data["x"])
    ys = np.asarray(app.sources["cl_poles"].data["y"])
    got = xs + 1j * ys
    for p in cl:
        assert np.min(np.abs(got - p)) < 1e-9 * max(1, abs(p))
    assert 'data-gain="6.0"' in app.status_pane.object
    app.gain_entry.value = "oops"
    assert "gain: must be a number" in app.error_pane.object
    assert app.state.gain == 6.0
    app.apply(SetGain(2.0))
    assert "designer-ok" in app.error_pane.object


def test_drag_through_the_point_draw_source_moves_the_root() -> None:
    app = DesignerApp(TEXTBOOK)
    app.root_text.value = "-3"
    app.add_zero.clicks += 1
    assert app.state.zeros == (-3 + 0j,)
    src = app.sources["comp_zeros"]
    step_before = np.asarray(app.sources["step"].data["y"]).copy()
    src.data = {"x": [-0.5], "y": [0.7]}  # what the PointDrawTool sends (a real root stays real)
    assert app.state.zeros == (-0.5 + 0j,)
    assert list(src.data["y"]) == [0.0]
    assert not np.allclose(np.asarray(app.sources["step"].data["y"])[: step_before.size],
                           step_before[: len(app.sources["step"].data["y"])])


def test_tap_on_the_locus_uses_at_s() -> None:
    from bokeh.events import Tap

    from flexctl.rlocus import root_locus_map

    app = DesignerApp(TEXTBOOK)
    app._on_tap(Tap(app.locus_fig, x=0.0, y=float(np.sqrt(2.0))))
    pick = app.state.pick
    assert pick is not None
    q = root_locus_map(([1.0], [1.0, 3.0, 2.0, 0.0])).at(pick.s)
    assert app.state.gain == pytest.approx(q.gain, rel=1e-12)
    assert pick.zeta == pytest.approx(q.zeta) and pick.wn == pytest.approx(q.wn)
    assert app.state.gain == pytest.approx(6.0, rel=0.02)  # near the Routh crossing K = 6
