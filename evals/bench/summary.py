"""Bench summaries: models x variants with bootstrap intervals, the best model.

Rates over all answers: parse_ok (format compliance) and hit (chose a candidate with the best
consequence; an unparsable answer is a miss). Rates over parsed answers: height_gain,
affordance_violation, noop, stable, and the physics ones when verified. Intervals are 95%
percentile bootstraps over items (an item's samples and permutations resample together).
"""

from __future__ import annotations

import math
from collections import defaultdict
from typing import Any, Iterable

import numpy as np

from llmscaffold.evals.bench.order_bias import order_stats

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
