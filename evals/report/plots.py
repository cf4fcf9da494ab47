"""Figures like the paper's: height distributions per step, mean-height curves, reach curves.

matplotlib is imported lazily (Agg backend) so importing this module costs nothing.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from llmscaffold.evals.experiments.metrics import RunMetrics
from llmscaffold.evals.stats import bootstrap_curve

HATCHES = ("", "//", "..", "xx", "\\\\", "oo", "++", "--")
LINE_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf", "#7f7f7f")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    # Stable SVG ids and no timestamps, so the same data gives the same file.
    plt.rcParams["svg.hashsalt"] = "llmscaffold"
    return plt


def legend_label(label: str, limit: int = 60) -> str:
    """A run's label as a legend shows it: a very long one would make the figure too large to draw."""
    return label if len(label) <= limit else label[: limit - 3] + "..."


def save_figure(fig, out_dir: Path, name: str) -> dict[str, Path]:
    """Write fig as NAME.png and NAME.svg under out_dir, close it, and return both paths."""
    plt = _pyplot()
    out_dir.mkdir(parents=True, exist_ok=True)
    from llmscaffold.core.store.outputs import atomic_output

    paths = {"png": out_dir / f"{name}.png", "svg": out_dir / f"{name}.svg"}
    try:
        # whole files or none: an interrupted report never leaves half a figure
        with atomic_output(paths["png"]) as tmp:
            fig.savefig(tmp, dpi=110, bbox_inches="tight", metadata={"Software": None})
        with atomic_output(paths["svg"]) as tmp:
            fig.savefig(tmp, bbox_inches="tight", metadata={"Date": None, "Creator": None})
    finally:
        plt.close(fig)
    return paths


def height_distributions(runs: Sequence[RunMetrics], title: str = ""):
    """Stacked bars per step and run: the share of sessions whose tallest tower has each height."""
    plt = _pyplot()
    n_steps = max((r.n_steps for r in runs), default=0)
    top = max((r.tallest_possible for r in runs), default=1)
    top = max(top, max((max(r.session_max(), default=1) for r in runs), default=1))
    cmap = plt.get_cmap("viridis", top)
    fig, ax = plt.subplots(figsize=(max(6.0, 0.9 * n_steps * max(1, len(runs)) / 2 + 3), 4.2))
    width = 0.8 / max(1, len(runs))
    steps = np.arange(1, n_steps + 1)
    for k, run in enumerate(runs):
        x = steps - 0.4 + width * (k + 0.5)
        bottom = np.zeros(n_steps)
        for h in range(1, top + 1):
            frac = np.array([_share(run, t, h) for t in range(n_steps)])
            ax.bar(x, frac, width * 0.95, bottom=bottom, color=cmap(h - 1), hatch=HATCHES[k % len(HATCHES)],
                   edgecolor="white", linewidth=0.4, label=f"height {h}" if k == 0 else None)
            bottom += frac
    for k, run in enumerate(runs):
        ax.bar([0], [0], color="white", edgecolor="black", hatch=HATCHES[k % len(HATCHES)],
               label=f"{legend_label(run.label)} (n={run.n_sessions})")
    ax.set_xticks(steps)
    ax.set_xlim(0.5, n_steps + 0.5)
    ax.set_ylim(0, 1)
    ax.set_xlabel("step")
    ax.set_ylabel("share of sessions")
    ax.set_title(legend_label(title, 100) or "Tallest tower after each step")
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8, frameon=False)
    return fig


def _share(run: RunMetrics, t: int, h: int) -> float:
    vals = run.step_values(t)
    return sum(1 for v in vals if v == h) / len(vals) if vals else 0.0


def mean_height_curves(runs: Sequence[RunMetrics], rng: np.random.Generator, title: str = "", n_boot: int = 1000):
    """Mean tallest tower per step for each run, with 95% bootstrap bands."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    top = 1
    for k, run in enumerate(runs):
        cols = [run.step_values(t) for t in range(run.n_steps)]
        ci = bootstrap_curve(cols, rng, n_boot=n_boot)
        x = np.arange(1, len(ci) + 1)
        color = LINE_COLORS[k % len(LINE_COLORS)]
        ax.plot(x, [c.estimate for c in ci], marker="o", ms=3, color=color, label=f"{legend_label(run.label)} (n={run.n_sessions})")
        ax.fill_between(x, [c.low for c in ci], [c.high for c in ci], color=color, alpha=0.18, linewidth=0)
        top = max(top, run.tallest_possible)
    ax.axhline(top, color="gray", linestyle=":", linewidth=1, label=f"tallest possible ({top})")
    ax.set_ylim(0.8, top + 0.3)
    ax.set_xlabel("step")
    ax.set_ylabel("mean tallest tower")
    ax.set_title(legend_label(title, 100) or "Average tower height per step")
    ax.legend(fontsize=8, frameon=False)
    return fig


def reach_curves(runs: Sequence[RunMetrics], exact: dict[str, Sequence[float]] | None = None, title: str = "",
                 methods: dict[str, str] | None = None):
    """Share of sessions that reached the tallest possible tower by each step; exact curves dashed
    (methods: label -> how a curve was computed, 'exact' when absent)."""
    plt = _pyplot()
    from scipy.stats import beta

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for k, run in enumerate(runs):
        n = run.n_sessions
        if n == 0:
            continue
        reached = np.array(run.reached_by_step(), dtype=float)
        x = np.arange(1, len(reached) + 1)
        color = LINE_COLORS[k % len(LINE_COLORS)]
        ax.plot(x, reached / n, marker="o", ms=3, color=color, label=f"{legend_label(run.label)} (n={n})")
        # Clopper-Pearson 95% band.
        lo = np.where(reached > 0, beta.ppf(0.025, reached, n - reached + 1), 0.0)
        hi = np.where(reached < n, beta.ppf(0.975, reached + 1, n - reached), 1.0)
        ax.fill_between(x, lo, hi, color=color, alpha=0.15, linewidth=0)
        if exact and run.label in exact:
            ex = list(exact[run.label])
            how = (methods or {}).get(run.label, "exact")
            ax.plot(np.arange(1, len(ex) + 1), ex, linestyle="--", color=color, label=f"{legend_label(run.label)}: {how}")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("step")
    ax.set_ylabel("share of sessions with the tallest tower so far")
    ax.set_title(legend_label(title, 100) or "Sessions reaching the tallest possible tower")
    ax.legend(fontsize=8, frameon=False)
    return fig

