"""Frozen state sets selected from recorded runs (by run, experiment, step, condition).

A condition is a comma-separated list of clauses, all of which must hold:
``key=value`` on the run's config (one of CONFIG_KEYS: policy, model, variant, mode, ...), or a step
predicate: ``height>=N`` / ``height<=N`` / ``height=N`` (tower height before the step),
``sphere`` (the scene has a sphere), ``fell`` (the recorded action made something fall).
"""

from __future__ import annotations

import operator
import re
from pathlib import Path
from typing import Any, Callable, Iterable

from llmscaffold.core.base.types import Action, UserError
from llmscaffold.evals.suites.format import SuiteItem, write_suite

_HEIGHT = re.compile(r"^height\s*(>=|<=|=|==|>|<)\s*(\d+)$")
_OPS: dict[str, Callable[[int, int], bool]] = {
    ">=": operator.ge, "<=": operator.le, "=": operator.eq, "==": operator.eq,
    ">": operator.gt, "<": operator.lt,
}
StepPredicate = Callable[[Any, dict[str, Any]], bool]
CONFIG_KEYS = (
    "name", "policy", "model", "variant", "mode", "seed", "steps", "sessions", "candidates",
    "candidate_mode", "temperature", "max_tokens",
)
"""Run config fields a key=value clause may test: the scalar ones (lists compare badly as text)."""


def _config_equals(cfg: dict[str, Any], key: str, value: str) -> bool:
    have = cfg.get(key)
    if isinstance(have, (int, float)) and not isinstance(have, bool):
        try:  # temperature=0 matches a recorded 0.0
            return float(value) == float(have)
        except ValueError:
            return False
    return str(have) == value


def _config_clause(clause: str) -> StepPredicate:
    key, _, value = (p.strip() for p in clause.partition("="))
    if key not in CONFIG_KEYS:
        raise UserError(
            f"condition clause {clause!r}: unknown run config key {key!r}; "
            f"known keys: {', '.join(CONFIG_KEYS)}"
        )
    if not value:
        raise UserError(f"condition clause {clause!r}: give a value after '=', e.g. {key}=...")
    return lambda rec, cfg: _config_equals(cfg, key, value)


def parse_condition(text: str | None) -> list[StepPredicate]:
    """The clauses of a condition as predicates on (StepRecord, run config); UserError if unreadable."""
    preds: list[StepPredicate] = []
    for clause in (text or "").split(","):
        clause = clause.strip()
        if not clause:
            continue
        m = _HEIGHT.match(clause)
        if m:
            op, n = _OPS[m.group(1)], int(m.group(2))
            preds.append(lambda rec, cfg, op=op, n=n: op(rec.height_before, n))
        elif clause == "sphere":
            preds.append(lambda rec, cfg: any(o.shape == "sphere" for o in rec.state_before.objects))
        elif clause == "fell":
            preds.append(lambda rec, cfg: bool(rec.fell))
        elif clause.startswith("height"):  # 'height>=x' must not read as the config key 'height>'
            raise UserError(
                f"cannot read condition clause {clause!r}; a height clause is height>=N, height<=N, "
                "height=N, height>N or height<N with N a whole number"
            )
        elif "=" in clause:
            preds.append(_config_clause(clause))
        else:
            raise UserError(
                f"cannot read condition clause {clause!r}; use key=value (e.g. policy=llm), "
                "height>=N, sphere or fell, separated by commas"
            )
    return preds


def _steps_filter(step: int | Iterable[int] | None) -> set[int] | None:
    if step is None:
        return None
    return {int(step)} if isinstance(step, int) else {int(s) for s in step}


def select_states(
    store: Any,
    run_id: str | None = None,
    experiment: str | None = None,
    step: int | Iterable[int] | None = None,
    condition: str | None = None,
    limit: int | None = None,
) -> list[SuiteItem]:
    """Items from recorded steps: each step's state before, its session history and the
    candidates it was offered. Steps without candidates (non-LLM policies) are skipped."""
    if run_id is None and experiment is None:
        raise UserError("select states from a run (--run RUN_ID) or an experiment (--experiment exp5)")
    if limit is not None and limit < 1:
        raise UserError(f"--limit must be at least 1 (states to write), got {limit}")
    runs = [store.run(run_id)] if run_id else store.runs(name=experiment)
    if experiment and run_id and runs[0].name != experiment:
        raise UserError(f"run {run_id!r} belongs to experiment {runs[0].name!r}, not {experiment!r}")
    if not runs:
        known = sorted({r.name for r in store.runs()})
        raise UserError(f"no runs of experiment {experiment!r}; recorded: {', '.join(known) or 'none'}")
    preds = parse_condition(condition)
    steps = _steps_filter(step)
    items: list[SuiteItem] = []
    for info in runs:
        history: dict[int, list[Action]] = {}
        for rec in store.steps(info.run_id):
            hist = history.setdefault(rec.session_index, [])
            if rec.step == 0:
                hist.clear()
            taken = list(hist)
            if rec.decision.action is not None:
                hist.append(rec.decision.action)
            if steps is not None and rec.step not in steps:
                continue
            if not rec.decision.candidates or not all(p(rec, info.config) for p in preds):
                continue
            chosen = rec.decision.choice.index if rec.decision.choice else None
            items.append(SuiteItem(
                id=f"{info.run_id}/s{rec.session_index}/t{rec.step}",
                state=rec.state_before, history=tuple(taken), candidates=tuple(rec.decision.candidates),
                tags=(info.name, f"step-{rec.step}"),
                meta={
                    "run_id": info.run_id, "experiment": info.name, "session_index": rec.session_index,
                    "step": rec.step, "recorded_choice": chosen,
                    **{k: info.config.get(k) for k in ("policy", "model", "variant") if k in info.config},
                },
            ))
            if limit is not None and len(items) >= limit:  # limit >= 1 (checked above): exactly limit
                return items
    if not items:
        raise UserError(
            "no recorded step matches (run/experiment, step, condition); steps need offered "
            "candidates, so select from runs of the llm policy"
        )
    return items


def freeze(store: Any, out: str | Path, **selection: Any) -> tuple[Path, int]:
    """Select states and write them as a suite file; returns (path, number of items)."""
    items = select_states(store, **selection)
    return write_suite(items, out), len(items)
