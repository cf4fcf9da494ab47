"""The viewer's bench results: for each bench, its items by model, with the choice and its physics label."""

from __future__ import annotations

from typing import Any


def label_of(score: dict[str, Any]) -> dict[str, Any]:
    """What the chosen action does and who says so: physics re-executed, the item's physics labels, or symbolic."""
    if not score.get("parse_ok"):
        return {"source": "none", "text": "no parsable choice"}
    if isinstance(score.get("physics"), dict):  # --verify physics re-executed the choice
        src, out = "physics (re-executed)", score["physics"]
    elif isinstance(score.get("symbolic"), dict):  # a generated item: its consequences are physics labels
        src, out = "physics (item label)", score
    else:
        src, out = "symbolic", score
    parts = [str(out.get("status", "?")), f"height {score.get('height_before', '?')} -> {out.get('height_after', '?')}"]
    if out.get("fell"):
        parts.append("fell")
    if score.get("affordance"):
        parts.append(f"affordance: {score['affordance']}")
    return {"source": src, "text": ", ".join(parts)}


def _sentences(suite: str) -> dict[str, tuple[list[str], str]]:
    """item id -> (candidate sentences, the scene's objects) when the suite can be loaded here, else empty."""
    try:
        from llmscaffold.evals.suites.catalog import load_suite

        loaded = load_suite(suite)
    except Exception:  # a suite from a file no longer here: the view shows numbers without sentences
        return {}
    out = {}
    for item in loaded.items:
        objects = item.state.objects
        out[item.id] = ([a.sentence(objects) for a in item.candidates], ", ".join(item.state.names()))
    return out


def bench_view(store: Any) -> list[dict[str, Any]]:
    """Every bench in the store: its models (model / variant) and, per item, each model's answers."""
    rows = store.bench_results()
    benches: dict[tuple[str, str], dict[str, Any]] = {}
    for r in rows:
        b = benches.setdefault((r["bench_id"], r["suite"]), {"bench_id": r["bench_id"], "suite": r["suite"],
                                                             "models": [], "items": {}})
        who = f"{r['model']} / {r['variant']}" if r["variant"] else r["model"]  # the prompt variant asked
        if who not in b["models"]:
            b["models"].append(who)
        s = r["score"] or {}
        b["items"].setdefault(r["item_id"], {}).setdefault(who, []).append({
            "sample": r["sample_index"], "choice": r["choice_index"], "hit": s.get("hit"),
            "regret": s.get("regret"), "parse_error": r["parse_error"], "raw": r["raw_response"], **label_of(s)})
    out = []
    for b in benches.values():
        sentences = _sentences(b["suite"])
        items = []
        for item_id, cells in b["items"].items():
            cands, objects = sentences.get(item_id, ([], ""))
            for answers in cells.values():
                for a in answers:
                    c = a["choice"]
                    a["action"] = cands[c - 1] if isinstance(c, int) and 1 <= c <= len(cands) else None
            items.append({"id": item_id, "objects": objects, "cells": cells})
        out.append({**b, "items": items})
    return out
