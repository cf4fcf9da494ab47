"""A run's headline numbers (the `run --json` summary), computed from indexed columns only."""

from __future__ import annotations

from typing import Any

from llmscaffold.core.store.store import RunStore


def run_summary(store: RunStore, run_id: str) -> dict[str, Any]:
    """Sessions, tower heights per step, sessions reaching the tallest tower, calls and cost."""
    from llmscaffold.core.config import load_config
    from llmscaffold.symbolic import tallest_possible

    info = store.run(run_id)
    config = load_config(info.config, f"stored config of run {run_id}")
    tallest = int(tallest_possible(config.objects))
    sessions = store.sessions(run_id)

    per_step: list[list[int]] = [[] for _ in range(config.steps)]
    best_so_far: list[list[int]] = [[] for _ in range(config.steps)]
    best: dict[int, int] = {}
    first_tallest: dict[int, int | None] = {s.session_index: None for s in sessions}
    for session_index, step, h_before, h_after in store.heights(run_id):
        if step == 0:
            best[session_index] = h_before
        best[session_index] = max(best.get(session_index, h_before), h_after)
        if step < config.steps:
            per_step[step].append(h_after)
            best_so_far[step].append(best[session_index])
        if h_after >= tallest and first_tallest.get(session_index) is None:
            first_tallest[session_index] = step + 1

    def means(rows: list[list[int]]) -> list[float | None]:
        return [round(sum(r) / len(r), 4) if r else None for r in rows]

    histogram: dict[str, int] = {}
    for h in best.values():
        histogram[str(h)] = histogram.get(str(h), 0) + 1
    statuses = dict(store.execute(
        "SELECT status, COUNT(*) FROM steps WHERE run_id = ? GROUP BY status ORDER BY status", (run_id,)
    ).fetchall())
    n_steps, n_fell = store.execute(
        "SELECT COUNT(*), COALESCE(SUM(fell), 0) FROM steps WHERE run_id = ?", (run_id,)
    ).fetchone()
    calls = store.execute(
        "SELECT COUNT(*), COALESCE(SUM(prompt_tokens), 0), COALESCE(SUM(completion_tokens), 0),"
        " COALESCE(SUM(cost_usd), 0), COALESCE(SUM(cached), 0), COALESCE(SUM(error IS NOT NULL), 0)"
        " FROM model_calls WHERE run_id = ?",
        (run_id,),
    ).fetchone()
    return {
        "run_id": run_id,
        "name": info.name,
        "status": info.status,
        "policy": config.policy,
        "model": config.model if config.policy == "llm" else None,
        "variant": config.variant if config.policy == "llm" else None,
        "mode": config.mode,
        "objects": config.objects_text(),
        "positions": list(config.positions),
        "seed": config.seed,
        "sessions": config.sessions,
        "sessions_done": sum(s.status == "done" for s in sessions),
        "sessions_failed": sum(s.status == "failed" for s in sessions),
        "steps": config.steps,
        "steps_recorded": n_steps,
        "tallest_possible": tallest,
        "sessions_reaching_tallest": sum(1 for s in first_tallest.values() if s is not None),
        "first_step_reaching_tallest": [first_tallest[k] for k in sorted(first_tallest)],
        "mean_max_height_per_step": means(per_step),
        "mean_best_height_per_step": means(best_so_far),
        "best_height_histogram": dict(sorted(histogram.items(), key=lambda kv: int(kv[0]))),
        "step_statuses": statuses,
        "steps_fell": int(n_fell),
        "model_calls": calls[0],
        "prompt_tokens": calls[1],
        "completion_tokens": calls[2],
        "cost_usd": round(float(calls[3]), 6),
        "cached_calls": calls[4],
        "failed_calls": calls[5],
        "errors": {str(s.session_index): s.error for s in sessions if s.error},
    }
