"""The comparison's report: per setting a table per policy (towers, coverage, accuracy, cost) and learning curves."""

from __future__ import annotations

import json
import statistics
from pathlib import Path
from typing import Any, Sequence

from llmscaffold.evals.report.doc import Document, Heading, Image, Para, Table, to_html, to_markdown

from .compare import SettingResult, accuracy
from .metrics import interval

OUTPUTS = ("exploration.md", "exploration.html", "exploration.json")
HEAD = ["policy", "tallest tower", "session tallest", "first step at it", "sessions at max",
        "outcome classes / 100 steps", "relation graphs / 100 steps"]


def policies_of(result: SettingResult) -> list[str]:
    """The setting's policies in plan order."""
    return list(dict.fromkeys(f.policy for f in result.figures))


def tower_rows(result: SettingResult) -> list[list[str]]:
    """Per policy: tallest tower and when, coverage; median [min – max] over run seeds."""
    rows = []
    for policy in policies_of(result):
        fs = [f for f in result.figures if f.policy == policy]
        rows.append([policy, interval([f.tallest for f in fs], 0), interval([f.session_tallest for f in fs], 1),
                     interval([f.first_step for f in fs], 1), interval([f.reached_max for f in fs], 2),
                     interval([f.classes_per_100 for f in fs], 1), interval([f.graphs_per_100 for f in fs], 1)])
    return rows


def accuracy_rows(result: SettingResult, metric: str = "all") -> list[list[str]]:
    """Per policy and N: the learner's held-out score, median [min – max] over runs x training seeds."""
    return [[p, *(interval(accuracy(result, p, n, metric), 3) for n in result.learn.sizes)]
            for p in policies_of(result)]


def cost_rows(result: SettingResult) -> list[list[str]]:
    """Per policy that asked a model: calls, tokens, model wall seconds and choosing seconds, per run."""
    rows = []
    for policy in policies_of(result):
        fs = [f for f in result.figures if f.policy == policy]
        if any(f.calls for f in fs) or policy == "llm":
            rows.append([policy, interval([f.calls for f in fs], 0), interval([f.tokens for f in fs], 0),
                         interval([f.call_s for f in fs], 1), interval([f.policy_s for f in fs], 1)])
    return rows


def curves_figure(result: SettingResult) -> Any:
    """Whole-effect accuracy against N per policy (median over runs x seeds, band min–max), ceiling dashed."""
    from llmscaffold.evals.report.plots import LINE_COLORS, _pyplot

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    sizes = result.learn.sizes
    for k, policy in enumerate(policies_of(result)):
        vals = [accuracy(result, policy, n) for n in sizes]
        color = LINE_COLORS[k % len(LINE_COLORS)]
        ax.plot(sizes, [statistics.median(v) for v in vals], marker="o", ms=3, color=color, label=policy)
        ax.fill_between(sizes, [min(v) for v in vals], [max(v) for v in vals], color=color, alpha=0.15, linewidth=0)
    ax.axhline(result.learn.ceiling["all"], color="gray", linestyle="--", linewidth=1, label="symbolic model")
    ax.set_xlabel("training transitions N")
    ax.set_ylabel("whole effect right (held-out)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(f"{result.setting}: {result.objects}", fontsize=10)
    ax.legend(fontsize=7, frameon=False)
    fig.tight_layout()
    return fig


def document(results: Sequence[SettingResult], header: dict[str, Any], figures: dict[str, str]) -> Document:
    """The comparison as a Document."""
    doc = Document("Exploration compared: LLM scaffolding against curious robots")
    doc.add(Para(
        f"Each policy ran {header['sessions']} sessions x {header['steps']} steps per run, {header['seeds']} run "
        f"seed(s) (the same spawns for every policy), mode {header['mode']}, the llm policy with "
        f"{header['model']}. Tower and coverage columns: median [min – max] over run seeds. Accuracy: the effect "
        f"learner trained on each run's first N transitions, {header['learn_seeds']} training seed(s), tested on "
        "one held-out set per setting; median [min – max] over runs x training seeds. Outcome classes are name-free "
        "changes of the relation graph; relation graphs are counted up to renaming objects of the same shape."))
    for r in results:
        doc.add(Heading(f"{r.setting}: {r.objects}; {', '.join(r.positions)}", 2))
        doc.add(Table(HEAD, tower_rows(r), caption=f"The tallest tower these objects allow: {r.tallest_possible}. "
                                                   "First step: 1-based, within the session."))
        doc.add(Table(["policy", *(f"N = {n}" for n in r.learn.sizes)], accuracy_rows(r),
                      caption=f"Whole effect right on {len(r.learn.test.transitions)} held-out items "
                              f"({r.learn.test.source}); the symbolic model scores {r.learn.ceiling['all']:.3f}."))
        doc.add(Image(path=figures[r.setting], caption="Learning curves: median, band min to max."))
        costs = cost_rows(r)
        if costs:
            doc.add(Table(["policy", "model calls", "tokens", "model wall s", "choosing wall s"], costs,
                          caption="Per run; wall seconds as recorded (0 for answers from the response cache)."))
    return doc


def results_json(results: Sequence[SettingResult], header: dict[str, Any]) -> dict[str, Any]:
    """The figures behind the report, JSON-ready."""
    from dataclasses import asdict

    from llmscaffold.evals.learning.testset import test_hash

    return {**header, "settings": [{
        "setting": r.setting, "objects": r.objects, "positions": r.positions, "tallest_possible": r.tallest_possible,
        "test_hash": test_hash(r.learn.test), "test_rows": len(r.learn.test.transitions), "sizes": r.learn.sizes,
        "ceiling": r.learn.ceiling, "wall_s": r.wall_s, "runs": [asdict(f) for f in r.figures],
        "accuracy": {p: {str(n): accuracy(r, p, n) for n in r.learn.sizes} for p in policies_of(r)},
    } for r in results]}


def write(results: Sequence[SettingResult], header: dict[str, Any], out: Path) -> dict[str, Path]:
    """Write the figures, exploration.md, exploration.html and exploration.json under out."""
    from llmscaffold.evals.report.plots import save_figure

    out.mkdir(parents=True, exist_ok=True)
    figures = {}
    for r in results:
        paths = save_figure(curves_figure(r), out / "figures", f"exploration_{r.setting}")
        figures[r.setting] = f"figures/{paths['png'].name}"
    doc = document(results, header, figures)
    md, page, data = (out / name for name in OUTPUTS)
    md.write_text(to_markdown(doc), encoding="utf-8")
    page.write_text(to_html(doc, out), encoding="utf-8")
    data.write_text(json.dumps(results_json(results, header), indent=1) + "\n", encoding="utf-8")
    return {"markdown": md, "html": page, "json": data}
