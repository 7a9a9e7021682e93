"""The matplotlib view draws what the data object holds (and nothing is recomputed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from flexctl.rlocus import root_locus_map  # noqa: E402
from flexctl.rlocus.plot import root_locus_plot  # noqa: E402


def test_plot_draws_every_branch_and_the_special_points(tmp_path: Path) -> None:
    d = root_locus_map(([1.0], [1.0, 3.0, 2.0, 0.0]))
    ax = root_locus_plot(d)
    lines = ax.get_lines()
    # one line per branch, drawn from data.roots exactly
    branch_lines = lines[: d.roots.shape[1]]
    for j, ln in enumerate(branch_lines):
        assert np.array_equal(ln.get_xdata(), d.roots[:, j].real)
        assert np.array_equal(ln.get_ydata(), d.roots[:, j].imag)
    labels = [ln.get_label() for ln in lines]
    assert "open-loop poles" in labels and "breakaway" in labels and "j-axis crossing" in labels
    out = tmp_path / "rl.png"
    ax.figure.savefig(out)
    assert out.stat().st_size > 5000
    plt.close(ax.figure)


def test_plot_into_given_axes_and_negative_title() -> None:
    fig, ax = plt.subplots()
    d = root_locus_map(([1.0, 2.0], [1.0, 2.0, 2.0]), negative=True)
    assert root_locus_plot(d, ax=ax, xlim=(-5.0, 1.0)) is ax
    assert ax.get_xlim() == (-5.0, 1.0)
    assert "complementary" in ax.get_title()
    plt.close(fig)
