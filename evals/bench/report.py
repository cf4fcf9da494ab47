"""Bench report files: the Markdown table, results CSV and JSON, servers asked, and the plot."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any, Iterable

from llmscaffold.core.store.outputs import atomic_output, write_text_atomic
from llmscaffold.evals.bench.summary import (
    METRICS, PRIMARY, _fmt, best, chance_hit_rate, excluded_line, headline_rows, summarize,
)


def markdown(suite: str, bench_id: str, summary: list[dict[str, Any]], chance: float = math.nan) -> str:
    """The Markdown report: the comparison table, the best model, the order-bias table."""
    physics = any("physics_agrees" in s for s in summary)
    cols = ["model", "variant", "n", "hit", "format ok", "height gain", "affordance viol.", "no-op", "stable"]
    if physics:
        cols += ["physics gain", "physics stable", "sym=phys"]
    lines = [f"# Bench {suite} ({bench_id})", "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for s in summary:
        cells = [s["model"], s["variant"], str(s["n"]), _fmt(s.get("hit")), _fmt(s.get("parse_ok")),
                 _fmt(s.get("height_gain"), pct=False), _fmt(s.get("affordance_violation")),
                 _fmt(s.get("noop")), _fmt(s.get("stable"))]
        if physics:
            cells += [_fmt(s.get("physics_height_gain"), pct=False), _fmt(s.get("physics_stable")),
                      _fmt(s.get("physics_agrees"))]
        lines.append("| " + " | ".join(cells) + " |")
    top = best(summary)
    lines.append("")
    if not math.isnan(chance):
        lines += [f"Reference: a uniformly random choice hits {100 * chance:.0f}%, the oracle 100%.", ""]
    if top and top["hit"][0] > 0:
        lines.append(
            f"Best model on {suite}: **{top['model']}** (variant {top['variant']}, "
            f"hit rate {_fmt(top['hit'])})."
        )
    else:
        lines.append(f"Best model on {suite}: none (no model chose a best candidate).")
    probes = [s for s in summary if "order" in s]
    if probes:
        lines += ["", "## Order bias", "",
                  "| model | variant | consistency | all same | chose #1 (chance) | chi2 p | first object (chance) |",
                  "|---|---|---|---|---|---|---|"]
        for s in probes:
            o = s["order"]
            lines.append(
                f"| {s['model']} | {s['variant']} | {o['consistency']:.2f} | {o['all_same']:.2f} | "
                f"{o['first_position_rate']:.2f} ({o['first_position_chance']:.2f}) | {o['chi2_p']:.3g} | "
                f"{o['first_object_rate']:.2f} ({o['first_object_chance']:.2f}) |"
            )
    lines += ["", "hit: chose a candidate with the best consequence (unparsable = miss); "
              "intervals: 95% bootstrap over items."]
    return "\n".join(lines) + "\n"


def _flat_rows(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    out = []
    for r in rows:
        s = r["score"]
        phys = s.get("physics") or {}
        out.append({
            "item_id": r["item_id"], "model": r["model"], "variant": r["variant"], "sample_index": r["sample_index"],
            "choice_index": r["choice_index"], "parse_error": r["parse_error"] or "",
            **{k: s.get(k) for k in ("candidate", "hit", "height_gain", "affordance", "noop", "stable", "fell")},
            "physics_height_gain": phys.get("height_gain"), "physics_agrees": phys.get("agrees"),
            "api_base": r.get("api_base") or "",
        })
    return out


def servers(rows: Iterable[dict[str, Any]]) -> dict[str, list[str]]:
    """Each model's server addresses its answers were asked at (masked as stored), in first-seen order."""
    out: dict[str, dict[str, None]] = {}
    for r in rows:
        if r.get("api_base"):
            out.setdefault(r["model"], {})[r["api_base"]] = None
    return {model: list(addresses) for model, addresses in out.items()}


def servers_line(rows: Iterable[dict[str, Any]]) -> str:
    """The report's provenance line naming the server each model was asked at; '' when none was given."""
    asked = servers(rows)
    if not asked:
        return ""
    return "\nAsked at: " + "; ".join(f"{m} at {', '.join(a)}" for m, a in asked.items()) + ".\n"


def incomplete_line(answered: int, expected: int | None) -> str:
    """The first line of a partial report: how many answers are missing, and that a re-run resumes; or ""."""
    if not expected or answered >= expected:
        return ""
    return (f"INCOMPLETE: {expected - answered} of {expected} answers are missing (a model failed); run the "
            "same command again to resume: only the missing answers are asked")


def write_report(suite: str, bench_id: str, rows: list[dict[str, Any]], out_dir: str | Path,
                 plot: bool = True, include_disagreements: bool = False, sample: str | None = None,
                 expected: int | None = None) -> dict[str, Path]:
    """Write report.md, summary.json, summary.csv, results.csv and plot.png; returns the paths.

    sample names the items asked when they are a sample of the suite (bench --items); expected: the
    answers the bench asks for; with fewer rows, every file says first that it is partial.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = summarize(rows, include_disagreements=include_disagreements)
    top = best(summary)
    chance = chance_hit_rate(headline_rows(rows, include_disagreements))
    paths = {"report": out / "report.md", "summary_json": out / "summary.json",
             "summary_csv": out / "summary.csv", "results_csv": out / "results.csv"}
    # each file whole or not at all, never onto a store (core.store.outputs)
    from llmscaffold.evals.bench.observation import observation_section  # '' unless pictures were shown

    from llmscaffold.evals.bench.distribution import distribution_section  # '' unless a row holds a distribution

    partial = incomplete_line(len(rows), expected)
    text = (markdown(suite, bench_id, summary, chance) + servers_line(rows) + observation_section(rows)
            + distribution_section(rows, include_disagreements) + excluded_line(rows, include_disagreements))
    if sample:
        head, _, rest = text.partition("\n")
        text = f"{head}\n\nItems: {sample}.\n{rest}"
    write_text_atomic(paths["report"], (f"{partial}\n\n" if partial else "") + text, what="bench --out")
    doc = {"suite": suite, "bench_id": bench_id, "best": top and {"model": top["model"], "variant": top["variant"]},
           "chance_hit_rate": chance, "summary": summary, "sample": sample, "servers": servers(rows)}
    if expected:  # the files alone tell a partial bench from a finished one
        doc = {"incomplete": partial or None, "complete": not partial, "answers": len(rows),
               "expected": expected, **doc}
    write_text_atomic(paths["summary_json"], json.dumps(_no_nan(doc), indent=2, allow_nan=False) + "\n",
                      what="bench --out")
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(["model", "variant", "n", "items"] + [f"{m}{x}" for m in METRICS for x in ("", "_lo", "_hi")]
               + (["incomplete"] if partial else []))
    for s in summary:
        w.writerow([s["model"], s["variant"], s["n"], s["items"]]
                   + [v for m in METRICS for v in (s.get(m) or ["", "", ""])] + ([partial] if partial else []))
    _write_csv(paths["summary_csv"], buf)
    flat = [{**r, "incomplete": partial} for r in _flat_rows(rows)] if partial else _flat_rows(rows)
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=list(flat[0]) if flat else ["item_id"])
    w.writeheader()
    w.writerows(flat)
    _write_csv(paths["results_csv"], buf)
    if plot and summary:
        with atomic_output(out / "plot.png", what="bench --out") as tmp:
            plot_summary(summary, suite, tmp, chance=chance)
        paths["plot"] = out / "plot.png"
    return paths


def _write_csv(path: Path, buf: io.StringIO) -> None:
    with atomic_output(path, what="bench --out") as tmp, tmp.open("w", newline="", encoding="utf-8") as fh:
        fh.write(buf.getvalue())


def _no_nan(o: Any) -> Any:
    """NaN (nothing to average) as null, so the file is strict JSON."""
    if isinstance(o, float) and math.isnan(o):
        return None
    if isinstance(o, dict):
        return {k: _no_nan(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_no_nan(v) for v in o]
    return o


def plot_summary(summary: list[dict[str, Any]], suite: str, path: Path, metric: str = PRIMARY,
                 chance: float = math.nan) -> Path:
    """Grouped bars of a metric (models on x, one bar per variant) with interval whiskers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    models = list(dict.fromkeys(s["model"] for s in summary))
    variants = list(dict.fromkeys(s["variant"] for s in summary))
    width = 0.8 / len(variants)
    fig, ax = plt.subplots(figsize=(max(4.0, 1.4 * len(models) + 1.5), 3.2))
    for j, variant in enumerate(variants):
        xs, ys, err = [], [], [[], []]
        for i, model in enumerate(models):
            cell = next((s for s in summary if s["model"] == model and s["variant"] == variant), None)
            if cell is None or metric not in cell or math.isnan(cell[metric][0]):
                continue
            m, lo, hi = cell[metric]
            xs.append(i + (j - (len(variants) - 1) / 2) * width)
            ys.append(m)
            err[0].append(m - lo)
            err[1].append(hi - m)
        ax.bar(xs, ys, width=width, yerr=err, capsize=3, label=variant)
    ax.set_xticks(range(len(models)), models, rotation=15)
    if metric == PRIMARY and not math.isnan(chance):
        ax.axhline(chance, color="gray", linestyle="--", linewidth=1, label="random choice")
    ax.set_ylim(0, 1.05)
    ax.set_ylabel(f"{metric} rate")
    ax.set_title(suite)
    ax.legend(title="variant", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
