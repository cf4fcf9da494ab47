"""Bench comparison: models x variants with bootstrap intervals, the best model, files, a plot.

Rates over all answers: parse_ok (format compliance) and hit (chose a candidate with the best
consequence; an unparsable answer is a miss). Rates over parsed answers: height_gain,
affordance_violation, noop, stable, and the physics ones when verified. Intervals are 95%
percentile bootstraps over items (an item's samples and permutations resample together).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from llmscaffold.core.store.outputs import atomic_output, write_text_atomic
from llmscaffold.evals.order_bias import order_stats

# hit and parse_ok are over all answers, the others over parsed ones (see _value).
METRICS: tuple[str, ...] = (
    "hit", "parse_ok", "height_gain", "affordance_violation", "noop", "stable",
    "physics_height_gain", "physics_stable", "physics_agrees", "reasoning_agrees",
)
PRIMARY = "hit"
N_BOOT = 1000


def _value(score: dict[str, Any], metric: str) -> float | None:
    if metric == "parse_ok":
        return float(bool(score.get("parse_ok")))
    if metric == "hit":
        return float(bool(score.get("parse_ok") and score.get("hit")))
    if not score.get("parse_ok"):
        return None
    if metric.startswith("physics_"):
        phys = score.get("physics")
        v = phys.get(metric[len("physics_"):]) if phys else None
    else:
        v = score.get(metric)
    return None if v is None else float(v)


def bootstrap_mean(groups: list[list[float]], seed: int = 0, n_boot: int = N_BOOT) -> tuple[float, float, float]:
    """Mean of group means and its 95% percentile bootstrap interval, resampling groups."""
    means = np.array([np.mean(g) for g in groups if g], dtype=float)
    if means.size == 0:
        return (math.nan, math.nan, math.nan)
    point = float(means.mean())
    if means.size == 1:
        return (point, point, point)
    rng = np.random.default_rng(seed)
    boots = means[rng.integers(0, means.size, size=(n_boot, means.size))].mean(axis=1)
    lo, hi = np.percentile(boots, [2.5, 97.5])
    return (point, float(lo), float(hi))


def _base_item(row: dict[str, Any]) -> str:
    return str(row["score"].get("item_id") or row["item_id"].split("#", 1)[0])


def headline_rows(rows: Iterable[dict[str, Any]], include_disagreements: bool = False) -> list[dict[str, Any]]:
    """The rows the headline scores: items whose physics and symbolic labels disagree are left
    out unless include_disagreements (curated items have no labels, so they always count)."""
    return [r for r in rows if include_disagreements or not r["score"].get("disagreement")]


def excluded_line(rows: Iterable[dict[str, Any]], include_disagreements: bool) -> str:
    """A line saying how many items the headline leaves out (physics and symbolic disagree), or ''."""
    items = {_base_item(r) for r in rows if r["score"].get("disagreement")}
    if not items:
        return ""
    if include_disagreements:
        return f"\n{len(items)} items where physics and the symbolic model disagree are counted (--include-disagreements).\n"
    return (f"\n{len(items)} items where physics and the symbolic model disagree on a candidate are left out "
            "of these scores (--include-disagreements counts them).\n")


def summarize(rows: Iterable[dict[str, Any]], seed: int = 0, include_disagreements: bool = False) -> list[dict[str, Any]]:
    """One summary per (model, variant), in first-seen order, with metrics as [mean, lo, hi]."""
    cells: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in headline_rows(rows, include_disagreements):
        cells[(r["model"], r["variant"])].append(r)
    out = []
    for (model, variant), cell in cells.items():
        entry: dict[str, Any] = {
            "model": model, "variant": variant, "n": len(cell),
            "items": len({_base_item(r) for r in cell}),
        }
        for metric in METRICS:
            per_item: dict[str, list[float]] = defaultdict(list)
            for r in cell:
                v = _value(r["score"], metric)
                if v is not None:
                    per_item[_base_item(r)].append(v)
            if per_item:
                entry[metric] = list(bootstrap_mean(list(per_item.values()), seed=seed))
        probe = order_stats(cell)
        if any(r["score"].get("permutation", 0) > 0 for r in cell):
            entry["order"] = probe
        else:
            entry["first_position_rate"] = probe["first_position_rate"]
        out.append(entry)
    return out


def best(summary: list[dict[str, Any]], metric: str = PRIMARY) -> dict[str, Any] | None:
    """The (model, variant) with the highest metric; ties go to fewer affordance violations."""
    scored = [s for s in summary if metric in s and not math.isnan(s[metric][0])]
    if not scored:
        return None
    return max(scored, key=lambda s: (s[metric][0], -s.get("affordance_violation", [0.0])[0]))


def _fmt(v: list[float] | None, pct: bool = True) -> str:
    if not v or math.isnan(v[0]):
        return "-"
    if pct:
        return f"{100 * v[0]:.0f}% [{100 * v[1]:.0f}, {100 * v[2]:.0f}]"
    return f"{v[0]:+.2f} [{v[1]:+.2f}, {v[2]:+.2f}]"


def chance_hit_rate(rows: Iterable[dict[str, Any]]) -> float:
    """The hit rate of a uniformly random choice: mean over items of |best| / k (an oracle: 1)."""
    per_item: dict[str, float] = {}
    for r in rows:
        s = r["score"]
        if s.get("best") and s.get("n_candidates"):
            per_item[_base_item(r)] = len(s["best"]) / s["n_candidates"]
    return float(np.mean(list(per_item.values()))) if per_item else math.nan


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
    from llmscaffold.evals.observation_report import observation_section  # '' unless pictures were shown

    from llmscaffold.evals.distribution import distribution_section  # '' unless a row holds a distribution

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
