"""What one exploration run reached: its tallest towers and when, its coverage, and what its model calls cost."""

from __future__ import annotations

import statistics
from dataclasses import dataclass
from typing import Any, Sequence


@dataclass
class RunFigures:
    """One run's exploration figures (per-session values are medians over its sessions)."""

    run_id: str
    policy: str
    seed: int
    steps: int
    """Transitions recorded."""
    tallest: int
    """Tallest tower standing after any step of the run."""
    session_tallest: float
    """Median over sessions of each session's tallest tower."""
    first_step: float
    """Median over sessions of the 1-based step at which the session first stood its tallest tower."""
    reached_max: float
    """Share of sessions whose tallest tower is the tallest the objects allow."""
    classes_per_100: float
    """Distinct outcome classes (name-free changes of the relation graph) per 100 steps."""
    graphs_per_100: float
    """Distinct relation graphs reached (name-free, after each step) per 100 steps."""
    calls: int = 0
    """Model calls (0 for policies that ask none)."""
    tokens: int = 0
    """Prompt plus completion tokens of those calls."""
    call_s: float = 0.0
    """Wall seconds the model calls took."""
    policy_s: float = 0.0
    """Wall seconds spent choosing (model calls included)."""


def run_figures(store: Any, run_id: str, possible: int) -> RunFigures:
    """The figures of one recorded run; possible: the tallest tower its objects allow."""
    from llmscaffold.core.base.records import seen_of
    from llmscaffold.core.runtime.policy_curious import transition_of
    from llmscaffold.symbolic.learned.outcomes import graph_key, outcome_class

    info = store.run(run_id)
    sessions: dict[int, list[int]] = {}
    classes, graphs, steps, policy_s = set(), set(), 0, 0.0
    for rec in store.steps(run_id):
        sessions.setdefault(rec.session_index, []).append(rec.height_after)
        policy_s += rec.decision.policy_s
        seen = seen_of(rec)
        if seen is None:
            continue
        steps += 1
        classes.add(outcome_class(transition_of(seen)))
        graphs.add(graph_key(rec.state_after, [(r.kind, r.subject, r.object) for r in rec.relations_after]))
    tops = [max(h) for h in sessions.values()] or [0]
    firsts = [h.index(max(h)) + 1 for h in sessions.values()] or [0]
    calls = list(store.model_calls(run_id))
    per = 100.0 / steps if steps else 0.0
    return RunFigures(
        run_id=run_id, policy=str(info.config.get("policy")), seed=int(info.config.get("seed", 0)), steps=steps,
        tallest=max(tops), session_tallest=float(statistics.median(tops)), first_step=float(statistics.median(firsts)),
        reached_max=sum(t >= possible for t in tops) / len(tops), classes_per_100=len(classes) * per,
        graphs_per_100=len(graphs) * per, calls=len(calls),
        tokens=sum(c.prompt_tokens + c.completion_tokens for _, _, c in calls),
        call_s=sum(c.latency_s for _, _, c in calls), policy_s=policy_s,
    )


def interval(values: Sequence[float], digits: int = 2) -> str:
    """'median [min - max]' of the values (one value: just it)."""
    if not values:
        return "-"
    med = statistics.median(values)
    if len(values) == 1:
        return f"{med:.{digits}f}"
    return f"{med:.{digits}f} [{min(values):.{digits}f} – {max(values):.{digits}f}]"
