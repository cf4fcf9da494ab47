"""Text against picture: a bench's rates per model and observation mode, with intervals, side by side.

Picture rows are stored under 'MODEL (image WxH)' or 'MODEL (text+image WxH)' (runner.observed_key);
this section splits that back into model and observation, and gives for each model the change in
hit rate from its text rows to its picture rows on the items both answered (a paired bootstrap
over items, as the bench's other intervals).
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any, Iterable

from llmscaffold.evals.bench.summary import _base_item, _fmt, _value, bootstrap_mean, summarize

COLUMNS = (("hit", "hit"), ("affordance_violation", "violation"), ("parse_ok", "format ok"),
           ("height_gain", "height gain"))
"""(metric, column title) shown per model and observation."""


def split_key(model: str) -> tuple[str, str]:
    """(model, observation) of a stored model name: ('gpt-4o', 'text+image 512x384') or (name, 'text')."""
    from llmscaffold.evals.bench.keys import split_observed

    return split_observed(model)


def _paired_gain(rows: list[dict[str, Any]], model: str, observation: str, variant: str) -> str:
    """Hit rate of the picture rows minus the text rows, over the items both answered, with its interval."""
    per: dict[str, dict[str, list[float]]] = {"text": defaultdict(list), observation: defaultdict(list)}
    for r in rows:
        name, obs = split_key(r["model"])
        if name == model and r["variant"] == variant and obs in per:
            per[obs][_base_item(r)].append(_value(r["score"], "hit") or 0.0)
    common = sorted(set(per["text"]) & set(per[observation]))
    if not common:
        return "-"
    diffs = [[sum(per[observation][i]) / len(per[observation][i]) - sum(per["text"][i]) / len(per["text"][i])]
             for i in common]
    point, lo, hi = bootstrap_mean(diffs)
    return f"{100 * point:+.0f} pts [{100 * lo:+.0f}, {100 * hi:+.0f}] ({len(common)} items)"


def observation_section(rows: Iterable[dict[str, Any]]) -> str:
    """The Markdown section comparing observations per model ('' when no row was shown a picture)."""
    rows = list(rows)
    if not any(split_key(r["model"])[1] != "text" for r in rows):
        return ""
    summary = summarize(rows)
    lines = ["", "## Text against picture", "",
             "Each model on the same items, shown the scene as text (the paper's prompt), as a picture "
             "(image: instructions and candidates, no state description) or both (text+image). Rates with 95% "
             "bootstrap intervals over items; the gain is the paired change in hit rate from text.", "",
             "| model | variant | observation | n | " + " | ".join(t for _, t in COLUMNS) + " | hit gain vs text |",
             "|---|---|---|---|" + "---|" * len(COLUMNS) + "---|"]
    order = sorted(summary, key=lambda s: (split_key(s["model"])[0], s["variant"], split_key(s["model"])[1] != "text"))
    for s in order:
        model, obs = split_key(s["model"])
        cells = [_fmt(s.get(metric), pct=metric != "height_gain") for metric, _ in COLUMNS]
        gain = "" if obs == "text" else _paired_gain(rows, model, obs, s["variant"])
        lines.append(f"| {model} | {s['variant']} | {obs} | {s['n']} | " + " | ".join(cells) + f" | {gain} |")
    return "\n".join(lines) + "\n"
