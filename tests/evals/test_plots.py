"""The figures are written as PNG and SVG and show the runs given."""

from __future__ import annotations

import numpy as np

from llmscaffold.evals.experiments.metrics import compute_metrics
from llmscaffold.evals.report.plots import height_distributions, mean_height_curves, reach_curves, save_figure

from steps_factory import height_session


def _metrics(label, sessions):
    recs = (r for s, hs in enumerate(sessions) for r in height_session(s, hs, run_id=label))
    return compute_metrics(recs, run_id=label, label=label, tallest_possible=4)


def test_figures_written_as_png_and_svg(tmp_path):
    a = _metrics("random", [[1, 2, 2], [2, 2, 1], [1, 1, 2]])
    b = _metrics("llm", [[2, 3, 4], [2, 3, 3], [2, 4, 4]])
    figs = {
        "dist": height_distributions([a, b], "exp1"),
        "mean": mean_height_curves([a, b], np.random.default_rng(0), n_boot=200),
        "reach": reach_curves([a, b], exact={"random": [0.0, 0.1, 0.2]}),
    }
    for name, fig in figs.items():
        paths = save_figure(fig, tmp_path / "figs", name)
        png = paths["png"].read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
        svg = paths["svg"].read_text()
        assert "<svg" in svg
    legend = (tmp_path / "figs" / "mean.svg").read_text()
    assert "llm (n=3)" in legend and "random (n=3)" in legend
    assert "random: exact" in (tmp_path / "figs" / "reach.svg").read_text()


def test_distribution_bars_sum_to_one_per_step():
    a = _metrics("random", [[1, 2, 2], [2, 2, 1], [1, 1, 4]])
    fig = height_distributions([a])
    ax = fig.axes[0]
    tops: dict[float, float] = {}
    for patch in ax.patches:
        if patch.get_height() > 0:
            x = round(patch.get_x() + patch.get_width() / 2, 6)
            tops[x] = max(tops.get(x, 0.0), patch.get_y() + patch.get_height())
    assert len(tops) == 3 and all(abs(v - 1.0) < 1e-9 for v in tops.values())


def test_svg_is_deterministic(tmp_path):
    a = _metrics("random", [[1, 2, 2], [2, 2, 1]])
    p1 = save_figure(mean_height_curves([a], np.random.default_rng(0), n_boot=100), tmp_path / "a", "m")["svg"]
    p2 = save_figure(mean_height_curves([a], np.random.default_rng(0), n_boot=100), tmp_path / "b", "m")["svg"]
    assert p1.read_text() == p2.read_text()
