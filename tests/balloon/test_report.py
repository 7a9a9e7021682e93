"""Report writer: every figure and the HTML page are written and reference each other."""

from __future__ import annotations

from pathlib import Path

from flexctl.balloon import Compensator, preset
from flexctl.balloon.analysis import report_data
from flexctl.balloon.params import DEFAULT_COMPENSATORS
from flexctl.balloon.report import FIGURES, summary_lines, write_report


def test_write_report(tmp_path: Path) -> None:
    comp = Compensator(*DEFAULT_COMPENSATORS["30cm"])
    data = report_data(preset("30cm"), 5.0, comp, "simplified", t_switch_end=80.0)
    paths = write_report(data, tmp_path)
    names = [p.name for p in paths]
    assert names == [*FIGURES, "report.html"]
    for p in paths[:-1]:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert p.stat().st_size > 10_000
    page = (tmp_path / "report.html").read_text()
    for f in FIGURES:
        assert f'src="{f}"' in page
    assert "stable: yes" in page


def test_summary_lines_content() -> None:
    from flexctl.balloon.analysis import analyze

    lines = summary_lines(analyze(preset("30cm"), 5.0, None, "simplified"))
    text = "\n".join(lines)
    for key in (
        "open-loop poles",
        "closed-loop poles",
        "stable: no",
        "margins",
        "swing periods",
        "long-period swing frequency",
    ):
        assert key in text
