"""What exploration taught: learning curves per policy (figure), tables, learn.md, learn.html,
results.json and the test set as export rows (testset.jsonl, reusable with --test)."""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from llmscaffold.evals.report.doc import Document, Heading, Image, Para, Table, to_html, to_markdown

from llmscaffold.symbolic.learned.model import METRIC_LABELS, METRICS
from .protocol import SUMMARY_HEAD, LearnResult, median, summary_rows

OUTPUTS = ("learn.md", "learn.html", "results.json", "testset.jsonl")
FIGURE = "learning_curves"
FIGURES = (f"figures/{FIGURE}.png", f"figures/{FIGURE}.svg")


@dataclass
class Written:
    """Paths of what the report wrote."""

    markdown: Path
    html: Path
    results: Path
    figure: Path


def curves_figure(result: LearnResult):
    """One panel per metric: median score against N per policy, min–max band over seeds, ceiling dashed."""
    from llmscaffold.evals.report.plots import LINE_COLORS, _pyplot, legend_label

    plt = _pyplot()
    panels = [*METRICS, "tall"]
    fig, axes = plt.subplots(2, 4, figsize=(15, 7), sharex=True)
    for ax, metric in zip(axes.flat, panels):
        key = "all" if metric == "tall" else metric
        for k, c in enumerate(result.curves):
            table = c.tall if metric == "tall" else c.learner
            vals = [[s[key] for s in table[n]] for n in result.sizes]
            color = LINE_COLORS[k % len(LINE_COLORS)]
            ax.plot(result.sizes, [median(v) for v in vals], marker="o", ms=3, color=color,
                    label=legend_label(c.label))
            ax.fill_between(result.sizes, [min(v) for v in vals], [max(v) for v in vals], color=color, alpha=0.18,
                            linewidth=0)
        ceiling = (result.ceiling_tall if metric == "tall" else result.ceiling)[key]
        ax.axhline(ceiling, color="gray", linestyle="--", linewidth=1, label="symbolic model (ceiling)")
        title = (f"whole effect, towers >= {result.tall_from}" if metric == "tall" else METRIC_LABELS[metric])
        ax.set_title(title, fontsize=9)
        ax.set_ylim(-0.02, 1.02)
        ax.set_xscale("log")
        ax.set_xticks(result.sizes, [str(n) for n in result.sizes])
        ax.minorticks_off()
    for ax in axes[-1]:
        ax.set_xlabel("training transitions N")
    axes.flat[0].legend(fontsize=7, frameon=False)
    fig.suptitle(f"What exploration teaches: held-out scores ({len(result.test.transitions)} test items, "
                 f"{result.seeds} seeds; bands min–max)", fontsize=11)
    fig.tight_layout()
    return fig


def document(result: LearnResult, figure_name: str) -> Document:
    """The report as a Document."""
    doc = Document("What exploration taught: effect models learned from each policy's data")
    test = result.test
    cells = Counter(test.cells)
    doc.add(Para(
        f"Each run trains a gradient-boosted effect model (scikit-learn) on its first N transitions (whole sessions "
        f"in step order; session order drawn from the training seed, seed 0 the recorded order), N equal across "
        f"runs, {result.seeds} training seed(s) per point. All are tested on one held-out set of {len(test.transitions)} "
        f"(state, action) items ({test.source}), stratified over tower height before and affordance category; "
        f"no test item's (state hash, action) is in any run. 'Tall states': towers of at least {result.tall_from}."))
    doc.add(Image(path=f"figures/{figure_name}.png", caption="Median over seeds; bands span min to max; dashed: "
                                                             "the hand-written symbolic effect model."))
    doc.add(Heading("Whole effect right (status, fell, height, level change and next relations)", 2))
    doc.add(Table(SUMMARY_HEAD, summary_rows(result), caption="Median over seeds."))
    doc.add(Heading("Every target at the largest N", 2))
    n = result.sizes[-1]
    rows = [[c.label, *(f"{median([s[m] for s in c.learner[n]]):.3f}" for m in METRICS)] for c in result.curves]
    rows.append(["symbolic model (ceiling)", *(f"{result.ceiling[m]:.3f}" for m in METRICS)])
    doc.add(Table(["policy", *METRICS], rows, caption=f"N = {n}, median over seeds; "
                  + "; ".join(f"{m}: {METRIC_LABELS[m]}" for m in METRICS)))
    heights = sorted(result.ceiling_by_height)
    rows = [[c.label, *(f"{c.by_height.get(h, float('nan')):.3f}" for h in heights),
             "-" if c.p_vs_majority is None else f"{c.p_vs_majority:.2g}"] for c in result.curves]
    rows.append(["symbolic model (ceiling)", *(f"{result.ceiling_by_height[h]:.3f}" for h in heights), "-"])
    doc.add(Heading("By tower height before the action", 2))
    doc.add(Table(["policy", *(f"height {h}" for h in heights), "p vs majority"], rows,
                  caption=f"Whole effect right at N = {n}; p: exact McNemar test of the learner against the "
                          "majority-class baseline on the same items (seed 0)."))
    doc.add(Heading("Data", 2))
    rows = [[c.label, c.run_id, str(c.available), ", ".join(str(s) for s in result.sizes)] for c in result.curves]
    doc.add(Table(["policy", "run", "transitions", "train rows N"], rows))
    doc.add(Table(["tower height", "category", "test items"], [[str(h), cat, str(k)] for (h, cat), k in sorted(cells.items())],
                  caption=f"{len(test.transitions)} test rows; {test.dropped} dropped as seen in training."))
    if result.notes:
        doc.add(Heading("Notes", 2), *[Para(x) for x in result.notes])
    return doc


def results_json(result: LearnResult) -> dict:
    """The figures behind the report, JSON-ready."""
    return {
        "sizes": result.sizes, "seeds": result.seeds, "test_rows": len(result.test.transitions),
        "test_source": result.test.source, "test_dropped": result.test.dropped, "tall_from": result.tall_from,
        "ceiling": result.ceiling, "ceiling_tall": result.ceiling_tall,
        "runs": [{"run_id": c.run_id, "label": c.label, "transitions": c.available,
                  "learner": {str(n): v for n, v in c.learner.items()}, "tall": {str(n): v for n, v in c.tall.items()},
                  "majority": {str(n): v for n, v in c.majority.items()}, "fit_s": {str(n): v for n, v in c.fit_s.items()},
                  "by_height": {str(h): v for h, v in c.by_height.items()}, "p_vs_majority": c.p_vs_majority}
                 for c in result.curves],
    }


def write(result: LearnResult, out: Path) -> Written:
    """Write the figure, learn.md, learn.html, results.json and testset.jsonl under out."""
    from llmscaffold.evals.report.plots import save_figure

    out.mkdir(parents=True, exist_ok=True)
    paths = save_figure(curves_figure(result), out / "figures", FIGURE)
    doc = document(result, FIGURE)
    md, page, res = out / "learn.md", out / "learn.html", out / "results.json"
    md.write_text(to_markdown(doc), encoding="utf-8")
    page.write_text(to_html(doc, out), encoding="utf-8")
    res.write_text(json.dumps(results_json(result), indent=1) + "\n", encoding="utf-8")
    if result.test.rows:
        with open(out / "testset.jsonl", "w", encoding="utf-8") as fh:
            for row in result.test.rows:
                fh.write(json.dumps(row, separators=(",", ":")) + "\n")
    return Written(md, page, res, paths["png"])
