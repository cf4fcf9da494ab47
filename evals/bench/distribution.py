"""Scores of candidate distributions (score mode, SayCan, feasible rows): expected chose-best, Brier
score against the physics label, entropy, and order bias as the shift of probability mass.

- expected chose-best: the probability the distribution puts on the item's best candidates;
- Brier: the mean over candidates of (p_i - best_i)^2, best_i 1 for a best candidate, else 0
  (0 is perfect; a uniform guess over 10 candidates with one best scores 0.09);
- order shift: for an item shown in several permuted presentations, the mean total-variation
  distance (half the L1 distance) between the presentations' distributions over the item's own
  candidates, pair by pair: 0 when the order changes nothing, 1 when each order moves all mass.
Intervals are 95% percentile bootstraps over items (each item's presentations and samples averaged).
"""

from __future__ import annotations

import math
from collections import defaultdict
from itertools import combinations
from typing import Any, Iterable

import numpy as np

N_BOOT = 2000


def _base(row: dict[str, Any]) -> str:
    return str(row["score"].get("item_id") or row["item_id"].split("#", 1)[0])


def row_metrics(score: dict[str, Any]) -> dict[str, float] | None:
    """expected_hit, brier and entropy of one row's distribution (None for a row without one)."""
    d = score.get("distribution")
    if not d:
        return None
    p = np.asarray(d["dist_original"], dtype=float)
    best = np.zeros_like(p)
    best[[i - 1 for i in score.get("best") or [] if 1 <= i <= p.size]] = 1.0
    return {"expected_hit": float(p[best > 0].sum()), "brier": float(np.mean((p - best) ** 2)),
            "entropy": float(d["entropy"])}


def order_shift(rows: Iterable[dict[str, Any]]) -> dict[str, float]:
    """Mean pairwise total-variation distance between an item's presentations, by base item."""
    by_item: dict[tuple[str, int], list[np.ndarray]] = defaultdict(list)
    for r in rows:
        d = r["score"].get("distribution")
        if d:
            by_item[(_base(r), int(r.get("sample_index", 0)))].append(np.asarray(d["dist_original"], dtype=float))
    out: dict[str, list[float]] = defaultdict(list)
    for (item, _), dists in by_item.items():
        if len(dists) > 1:
            out[item].append(float(np.mean([0.5 * np.abs(a - b).sum() for a, b in combinations(dists, 2)])))
    return {item: float(np.mean(v)) for item, v in out.items()}


def _interval(by_item: dict[str, list[float]], seed: int = 0) -> list[float] | None:
    means = np.array([np.mean(v) for v in by_item.values() if v], dtype=float)
    if means.size == 0:
        return None
    point = float(means.mean())
    if means.size == 1:
        return [point, point, point]
    boots = means[np.random.default_rng(seed).integers(0, means.size, size=(N_BOOT, means.size))].mean(axis=1)
    lo, hi = np.percentile(boots, [2.5, 97.5])
    return [point, float(lo), float(hi)]


def summarize(rows: Iterable[dict[str, Any]], include_disagreements: bool = False) -> list[dict[str, Any]]:
    """Per (model, variant) with distributions: n, items, expected_hit, brier, entropy, order_shift."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        if r["score"].get("distribution") and (include_disagreements or not r["score"].get("disagreement")):
            groups[(r["model"], r["variant"])].append(r)
    out = []
    for (model, variant), rs in sorted(groups.items()):
        per: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
        for r in rs:
            m = row_metrics(r["score"])
            for name, v in (m or {}).items():
                per[name][_base(r)].append(v)
        shift = order_shift(rs)
        entry: dict[str, Any] = {"model": model, "variant": variant, "n": len(rs), "items": len({_base(r) for r in rs})}
        for name in ("expected_hit", "brier", "entropy"):
            entry[name] = _interval(per[name])
        entry["order_shift"] = _interval({k: [v] for k, v in shift.items()})
        out.append(entry)
    return out


def _fmt(v: list[float] | None, pct: bool) -> str:
    if not v or any(math.isnan(x) for x in v):
        return "-"
    if pct:
        return f"{100 * v[0]:.1f}% [{100 * v[1]:.1f}-{100 * v[2]:.1f}]"
    return f"{v[0]:.3f} [{v[1]:.3f}-{v[2]:.3f}]"


def distribution_section(rows: list[dict[str, Any]], include_disagreements: bool = False) -> str:
    """The bench report's markdown section on distributions ('' when no row has one)."""
    summary = summarize(rows, include_disagreements)
    if not summary:
        return ""
    lines = ["", "## Choice distributions", "",
             "Rows read from the model's probabilities of the candidate numbers (score mode, SayCan, "
             "feasible). Expected chose-best: probability on the best candidates; Brier: mean squared "
             "error against the physics label per candidate (lower is better); order shift: mean "
             "total-variation distance between an item's permuted presentations (0: order changes "
             "nothing). 95% bootstrap intervals over items.", "",
             "| model | variant | n | expected chose-best | Brier | entropy (nats) | order shift |",
             "|---|---|---|---|---|---|---|"]
    for s in summary:
        lines.append(f"| {s['model']} | {s['variant']} | {s['n']} | {_fmt(s['expected_hit'], True)} | "
                     f"{_fmt(s['brier'], False)} | {_fmt(s['entropy'], False)} | {_fmt(s['order_shift'], False)} |")
    return "\n".join(lines) + "\n"
