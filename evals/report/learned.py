"""The report's "What exploration taught" section: stored learn results as tables and learning curves."""

from __future__ import annotations

import statistics
from collections import defaultdict
from pathlib import Path
from typing import Any, Sequence

from llmscaffold.evals.report.doc import Heading, Image, Para, Table


def _interval(values: Sequence[float]) -> str:
    if len(values) == 1:
        return f"{values[0]:.3f}"
    return f"{statistics.median(values):.3f} [{min(values):.3f} – {max(values):.3f}]"


def learned_blocks(store: Any, runs: Sequence[Any], out: Path, stem: str = "learned") -> tuple[list[Any], list[Path]]:
    """(document blocks, figure paths) for the runs' stored learn results; nothing when none are stored.

    One table and one figure per test set (results are only comparable on the same held-out items):
    per run, the learner's whole-effect accuracy at each N, median [min – max] over training seeds.
    """
    from llmscaffold.evals.report import plots

    from collections import Counter

    twice = Counter(r.label for r in runs)
    # runs alike but for their seed share a label: told apart by the end of their ids
    labels = {r.run_id: r.label if twice[r.label] == 1 else f"{r.label} · {r.run_id[-6:]}" for r in runs}
    rows = store.learn_results(run_ids=list(labels))
    if not rows:
        return [], []
    by_test: dict[str, list[dict]] = defaultdict(list)
    for row in rows:
        by_test[row["test_hash"]].append(row)
    blocks: list[Any] = [Heading("What exploration taught", 2), Para(
        "An effect learner (gradient-boosted trees, `llmscaffold learn` or `compare-exploration`) trained on each "
        "run's first N transitions and scored on a shared held-out test set: the share of test actions whose whole "
        "effect (status, fell, tower height, level change, next relations) it predicts right. Stored in the run "
        "store, keyed by run, test set and N.")]
    figures = []
    for k, (key, items) in enumerate(by_test.items()):
        scores: dict[str, dict[int, list[float]]] = defaultdict(lambda: defaultdict(list))
        for row in items:
            scores[row["run_id"]][row["n"]].append(float(row["scores"]["learner"]["all"]))
        sizes = sorted({row["n"] for row in items})
        table = [[labels[rid], *(_interval(by_n[n]) if n in by_n else "-" for n in sizes)] for rid, by_n in scores.items()]
        source = items[0]["test_source"]
        blocks.append(Table(["run", *(f"N = {n}" for n in sizes)], table,
                            caption=f"Whole effect right on {items[0]['test_rows']} held-out items ({source}; "
                                    f"test set {key}); median [min – max] over training seeds."))
        fig = _curves(plots, scores, labels, sizes, f"held-out test set {key}")
        paths = plots.save_figure(fig, out / "figures", f"{stem}_{k}")
        figures.append(paths["png"])
        blocks.append(Image(path=f"figures/{paths['png'].name}", caption="Learning curves: median over training "
                                                                       "seeds, band min to max."))
    return blocks, figures


def _curves(plots: Any, scores: dict, labels: dict, sizes: list[int], title: str) -> Any:
    plt = plots._pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for k, (rid, by_n) in enumerate(scores.items()):
        ns = [n for n in sizes if n in by_n]
        color = plots.LINE_COLORS[k % len(plots.LINE_COLORS)]
        ax.plot(ns, [statistics.median(by_n[n]) for n in ns], marker="o", ms=3, color=color,
                label=plots.legend_label(labels[rid]))
        ax.fill_between(ns, [min(by_n[n]) for n in ns], [max(by_n[n]) for n in ns], color=color, alpha=0.15,
                        linewidth=0)
    ax.set_xlabel("training transitions N")
    ax.set_ylabel("whole effect right (held-out)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, frameon=False)
    fig.tight_layout()
    return fig
