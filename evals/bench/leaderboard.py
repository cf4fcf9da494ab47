"""Leaderboard across suites, models and variants: per category and overall, with 95% intervals.

Scores (evals.bench.summary's metrics, bootstrap over items): hit (chose a best available action,
by the physics labels for generated items), affordance_violation (broke an affordance),
height_gain (the expected height gain of the choice), reasoning_agrees (the stated reasoning
names the chosen action's objects and position, over answers that give reasoning). Items whose
physics and symbolic labels disagree are left out unless include_disagreements.
"""

from __future__ import annotations

import html
import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any, Iterable

from llmscaffold.core.store.outputs import atomic_output, write_text_atomic
from llmscaffold.evals.bench.report import _no_nan
from llmscaffold.evals.bench.summary import _base_item, _fmt, _value, headline_rows, summarize
from llmscaffold.evals.stats import min_detectable_difference

COLUMNS = (("hit", "chose best", True), ("affordance_violation", "broke affordance", True),
           ("height_gain", "height gain", False), ("reasoning_agrees", "reasoning agrees", True))
FILES = ("leaderboard.md", "leaderboard.html", "leaderboard.json", "leaderboard.png", "leaderboard.svg")


def _category(row: dict[str, Any]) -> str:
    return str(row["score"].get("category") or row.get("suite") or "?")


def table(rows: Iterable[dict[str, Any]], include_disagreements: bool = False) -> dict[str, Any]:
    """{'overall': summaries, 'categories': {category: summaries}, 'excluded': {category: items}}."""
    rows = list(rows)
    kept = headline_rows(rows, include_disagreements)
    kept_ids = {id(r) for r in kept}
    excluded: dict[str, set[str]] = defaultdict(set)
    for r in rows:
        if id(r) not in kept_ids:
            excluded[_category(r)].add(str(r["score"].get("item_id") or r["item_id"]))
    by_cat: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in kept:
        by_cat[_category(r)].append(r)
    by_level: dict[tuple[str, int], list[dict[str, Any]]] = defaultdict(list)
    for r in kept:
        for axis, level in (r["score"].get("difficulty") or {}).items():
            by_level[(axis, int(level))].append(r)
    return {
        "overall": summarize(kept, include_disagreements=True),
        "categories": {c: summarize(rs, include_disagreements=True) for c, rs in by_cat.items()},
        "difficulty": {f"{axis}={level}": summarize(rs, include_disagreements=True)
                       for (axis, level), rs in sorted(by_level.items())},
        "excluded": {c: len(v) for c, v in excluded.items()},
        "include_disagreements": include_disagreements,
        "mdd": {c: detectable(rs) for c, rs in by_cat.items()},
    }


def detectable(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """A category's minimum detectable difference in chose-best (paired, alpha 0.05, power 0.8).

    Per (model, variant) entry, each item's chose-best (averaged over its presentations and
    samples); n is the fewest items any entry answered (entries asked a sample bound it); the
    discordance is the median, over pairs of entries, of the share of their common items on which
    they differ; 'worst' assumes every item differs.
    """
    hits: dict[tuple[str, str], dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        hits[(r["model"], r["variant"])][_base_item(r)].append(_value(r["score"], "hit") or 0.0)
    per = {e: {i: sum(v) / len(v) for i, v in items.items()} for e, items in hits.items()}
    n = min((len(v) for v in per.values()), default=0)  # a gap is judged on the items both entries answered
    entries = list(per)
    shares = []
    for a in range(len(entries)):
        for b in range(a + 1, len(entries)):
            common = per[entries[a]].keys() & per[entries[b]].keys()
            if common:
                shares.append(sum(abs(per[entries[a]][i] - per[entries[b]][i]) for i in common) / len(common))
    disc = sorted(shares)[len(shares) // 2] if shares else math.nan
    return {"items": n, "discordance": disc, "pairs": len(shares),
            "mdd": min_detectable_difference(n, disc) if shares else math.nan,
            "worst": min_detectable_difference(n, 1.0)}


def _cell(summary: list[dict[str, Any]], model: str, variant: str) -> dict[str, Any] | None:
    return next((s for s in summary if s["model"] == model and s["variant"] == variant), None)


def markdown(board: dict[str, Any], title: str = "Leaderboard") -> str:
    """Overall table, then one row per (model, variant) and category."""
    lines = [f"# {title}", ""]
    head = ["model", "variant", "items"] + [c[1] for c in COLUMNS]
    lines += ["## Overall", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in sorted(board["overall"], key=lambda s: -(s.get("hit") or [0])[0]):
        lines.append("| " + " | ".join([s["model"], s["variant"], str(s["items"])]
                                       + [_fmt(s.get(m), pct) for m, _, pct in COLUMNS]) + " |")
    lines += ["", "## Per category", "", "| category | model | variant | items | " + " | ".join(c[1] for c in COLUMNS)
              + " |", "|" + "---|" * (4 + len(COLUMNS))]
    for cat, summary in board["categories"].items():
        for s in summary:
            lines.append("| " + " | ".join([cat, s["model"], s["variant"], str(s["items"])]
                                           + [_fmt(s.get(m), pct) for m, _, pct in COLUMNS]) + " |")
    if board.get("difficulty"):
        lines += ["", "## By difficulty (all categories pooled)", "",
                  "| stratum | model | variant | items | chose best | broke affordance |", "|---|---|---|---|---|---|"]
        for level, summary in board["difficulty"].items():
            for s in summary:
                lines.append(f"| {level} | {s['model']} | {s['variant']} | {s['items']} | {_fmt(s.get('hit'))} | "
                             f"{_fmt(s.get('affordance_violation'))} |")
    if board.get("mdd"):
        lines += ["", "## Which gaps are real", "",
                  "Minimum detectable difference in chose-best per category (paired test over items, two-sided "
                  "alpha 0.05, power 0.8, at the fewest items any entry answered; discordance: median share of "
                  "items on which two entries differ).", "",
                  "| category | items (fewest of any entry) | discordance | detectable difference | at most (every item differs) |",
                  "|---|---|---|---|---|"]
        for cat, d in board["mdd"].items():
            disc = "-" if math.isnan(d["discordance"]) else f"{100 * d['discordance']:.0f}%"
            mdd = "-" if math.isnan(d["mdd"]) else f"{100 * d['mdd']:.1f} points"
            lines.append(f"| {cat} | {d['items']} | {disc} | {mdd} | {100 * d['worst']:.1f} points |")
    excluded = {c: n for c, n in board["excluded"].items() if n}
    lines.append("")
    if excluded and not board["include_disagreements"]:
        lines.append("Left out of the scores (physics and the symbolic model disagree on a candidate; "
                     "`--include-disagreements` counts them): "
                     + ", ".join(f"{c} {n}" for c, n in excluded.items()) + " items.")
    lines.append("Intervals: 95% bootstrap over items. chose best: a candidate with the best physics "
                 "outcome (unparsable = miss); height gain: of the chosen action; reasoning agrees: over "
                 "answers with reasoning, it names the chosen action's objects and position.")
    return "\n".join(lines) + "\n"


def to_html(board: dict[str, Any], title: str = "Leaderboard", image: str | None = "leaderboard.svg") -> str:
    """The same tables as a standalone HTML page (with the plot when written beside it)."""
    def rows_html(entries: list[tuple[list[str], dict[str, Any]]]) -> str:
        out = []
        for lead, s in entries:
            cells = lead + [s["model"], s["variant"], str(s["items"])] + [_fmt(s.get(m), pct) for m, _, pct in COLUMNS]
            out.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
        return "\n".join(out)

    head = "".join(f"<th>{html.escape(h)}</th>" for h in ["model", "variant", "items"] + [c[1] for c in COLUMNS])
    overall = rows_html([([], s) for s in sorted(board["overall"], key=lambda s: -(s.get("hit") or [0])[0])])
    per = rows_html([([c], s) for c, summ in board["categories"].items() for s in summ])
    img = f'<p><img src="{html.escape(image)}" alt="chose-best rate per category"></p>' if image else ""
    return (f"<!doctype html>\n<html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
            "td,th{border:1px solid #ccc;padding:3px 8px;text-align:left}</style></head><body>"
            f"<h1>{html.escape(title)}</h1><h2>Overall</h2><table><tr>{head}</tr>\n{overall}</table>"
            f"<h2>Per category</h2><table><tr><th>category</th>{head}</tr>\n{per}</table>{img}"
            "<p>Intervals: 95% bootstrap over items.</p></body></html>\n")


def plot(board: dict[str, Any], path: Path, metric: str = "hit") -> Path:
    """Grouped bars: categories on x, one bar per (model, variant), 95% interval whiskers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cats = list(board["categories"])
    entries = list(dict.fromkeys((s["model"], s["variant"]) for s in board["overall"]))
    width = 0.8 / max(1, len(entries))
    fig, ax = plt.subplots(figsize=(max(5.0, 1.1 * len(cats) + 2), 3.6))
    for j, (model, variant) in enumerate(entries):
        xs, ys, lo, hi = [], [], [], []
        for i, cat in enumerate(cats):
            cell = _cell(board["categories"][cat], model, variant)
            if cell is None or metric not in cell or math.isnan(cell[metric][0]):
                continue
            m, a, b = cell[metric]
            xs.append(i + (j - (len(entries) - 1) / 2) * width)
            ys.append(m)
            lo.append(m - a)
            hi.append(b - m)
        ax.bar(xs, ys, width=width, yerr=[lo, hi], capsize=2, label=f"{model} / {variant}")
    ax.set_xticks(range(len(cats)), cats, rotation=25, ha="right", fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel(f"{metric} rate")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def write(rows: Iterable[dict[str, Any]], out_dir: str | Path, include_disagreements: bool = False,
          title: str = "Leaderboard", plots: bool = True) -> dict[str, Path]:
    """leaderboard.md, .html, .json and the plot (PNG and SVG) in out_dir; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    board = table(rows, include_disagreements)
    paths = {"md": out / "leaderboard.md", "html": out / "leaderboard.html", "json": out / "leaderboard.json"}
    write_text_atomic(paths["md"], markdown(board, title), what="leaderboard")
    write_text_atomic(paths["json"], json.dumps(_no_nan(board), indent=1, allow_nan=False) + "\n", what="leaderboard")
    if plots and board["categories"]:
        for ext in ("png", "svg"):
            with atomic_output(out / f"leaderboard.{ext}", what="leaderboard") as tmp:
                plot(board, tmp)
            paths[ext] = out / f"leaderboard.{ext}"
    write_text_atomic(paths["html"], to_html(board, title, "leaderboard.svg" if "svg" in paths else None),
                      what="leaderboard")
    return paths
