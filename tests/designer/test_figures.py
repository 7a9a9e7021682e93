"""PNG/SVG export of the designer views."""

from __future__ import annotations

from pathlib import Path

import pytest

from flexctl.designer.figures import render_figure
from flexctl.designer.plant import LoopSpec
from flexctl.designer.state import SetRequirements, initial_state, update
from flexctl.designer.views import compute_views
from flexctl.errors import ParameterError


def test_png_and_svg_export(test_output_dir: Path) -> None:
    s = update(initial_state(LoopSpec(kind="balloon")), SetRequirements(zeta_min="0.05"))
    v = compute_views(s)
    png = render_figure(v, "png", title="balloon")
    svg = render_figure(v, "svg", title="balloon")
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in svg[:500]
    (test_output_dir / "designer_export.png").write_bytes(png)
    (test_output_dir / "designer_export.svg").write_bytes(svg)
    with pytest.raises(ParameterError, match="figure.format"):
        render_figure(v, "gif")
