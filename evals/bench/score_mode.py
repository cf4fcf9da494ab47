"""Bench rows read from candidate distributions: score mode, SayCan and feasibility alone.

Stored beside the generated answers of the same bench, under their own model names:
- `KEY [score]`: the model's probabilities of the candidate numbers (backends' score method);
  chosen is the argmax, or a draw seeded by (task, model, variant, sample) at temperature > 0;
- `saycan/KEY`: that distribution times P_feasible (core.runtime.policy_saycan), the argmax chosen;
- `feasible`: feasibility alone, uniform over the feasible candidates (uniform over all when none
  is), chosen by a seeded draw (an argmax would always take the first, which is order bias).
Each row's score carries `distribution`: the distribution chosen from, by shown number and by the
item's own candidate number, its entropy, the model's mass on the numbers and the feasibility.
"""

from __future__ import annotations

from typing import Any, Callable

from llmscaffold.core.base.types import UserError

SCORE_SUFFIX = " [score]"
"""Appended to a model's key for its score-mode rows."""
SAYCAN_PREFIX = "saycan/"
"""bench --models saycan/<model>: SayCan over that model's scores."""
FEASIBLE = "feasible"
"""bench --models feasible: the symbolic feasibility alone."""


def asked_model(name: str) -> str | None:
    """The model a --models entry asks: saycan/M asks M, feasible none, any other itself."""
    if name == FEASIBLE:
        return None
    return name[len(SAYCAN_PREFIX):] if name.startswith(SAYCAN_PREFIX) else name


def asks(name: str, choices: list[str], client: Any = True) -> list[str]:
    """The kinds of rows a --models entry gets: generate and/or score, or saycan, or feasible; a
    reference chooser (evals.bench.references: no client) gets its one row, as generate's."""
    from llmscaffold.evals.bench.references import is_reference

    if name == FEASIBLE:
        return ["feasible"]
    if client is None and is_reference(name):
        return ["generate"]
    return ["saycan"] if name.startswith(SAYCAN_PREFIX) else list(choices)


def check_scored(config: Any, executor: Any) -> None:
    """UserError (one line) for scored rows asked of Ray workers, or a bare saycan/."""
    for name in config.models:
        if name.startswith(SAYCAN_PREFIX) and not asked_model(name):
            raise UserError(f"--models {name!r}: name the model SayCan scores with, e.g. saycan/local/smollm2")
    scored = any(k != "generate" for m in config.models for k in asks(m, config.choices, None))
    if scored and executor is not None:
        raise UserError("score mode, saycan/<model> and feasible rows run with --executor local (the default)")


def kind_key(key: str, kind: str) -> str:
    """The stored model name of a row kind, from the asked model's key (feasible: no model)."""
    if kind == "feasible":
        return FEASIBLE
    if kind == "saycan":
        return SAYCAN_PREFIX + key
    return key + (SCORE_SUFFIX if kind == "score" else "")


def run_scored(run: Any, name: str, client: Any, key: str, observation: str, kind: str,
               score_answer: Callable[..., dict[str, Any]]) -> None:
    """Ask one model (or none, for feasible) for every pending task's distribution; store the rows
    under key. score_answer(task, shown_index, verifier) scores a choice (evals.bench.runner's)."""
    from llmscaffold.core.choice_score import answer_prefix

    cfg = run.config
    structured = bool(getattr(client, "prefers_structured", False)) if client is not None else False
    if client is not None:
        client.check_score()  # a model that cannot score: one line, before anything is asked or stored
        if observation != "text" and callable(getattr(client, "check_images", None)):
            client.check_images()
    prefix = answer_prefix(structured)
    pending = [(task, variant, k) for variant in cfg.variants for task in run.tasks for k in range(cfg.samples)
               if (task.pres.task_id, key, variant, k) not in run.done]
    weigh = _Feasibility(cfg.saycan_floor) if kind != "score" else None
    for start in range(0, len(pending), cfg.chunk):
        batch = pending[start : start + cfg.chunk]
        if client is None:
            answers: list[Any] = [None] * len(batch)
        else:
            answers = client.score_many([(run.messages(task, variant, structured, observation), len(task.shown), prefix)
                                         for task, variant, _ in batch], return_errors=True)
        rows, failed = [], False
        for (task, variant, k), s in zip(batch, answers):
            if s is not None and s.error:
                run.result.failed_calls += 1
                run.result.failures.setdefault(key, s.error)
                failed = True
                continue
            weights = weigh(task) if weigh is not None else None
            row = _row(run, key, task, variant, k, s, weights, kind)
            row["score"] = {**score_answer(task, row["choice_index"], run.verifier), **row["score"]}
            row["raw_response"] = f"{prefix}{row['choice_index']}" if s is not None else ""
            row["api_base"] = getattr(client, "address", None)
            rows.append(row)
        run.result.new += sum(run.store.add_bench_results(rows))
        if run.progress:
            run.progress(key, min(start + cfg.chunk, len(pending)), len(pending))
        if failed:
            return


class _Feasibility:
    """P_feasible of each shown candidate, computed once per item by the symbolic effect model."""

    def __init__(self, floor: float) -> None:
        from llmscaffold.symbolic import EffectModel

        self.floor, self.model, self.by_item = floor, EffectModel(), {}

    def __call__(self, task: Any) -> list[float]:
        from llmscaffold.core.runtime.policy_saycan import feasibility

        item = task.item
        if item.id not in self.by_item:
            self.by_item[item.id] = feasibility(item.state, item.candidates, self.model, self.floor)
        own = self.by_item[item.id]
        return [own[task.pres.original(i) - 1] for i in range(1, len(task.shown) + 1)]


def _row(run: Any, key: str, task: Any, variant: str, k: int, s: Any, weights: list[float] | None,
         kind: str) -> dict[str, Any]:
    """The row of one distribution (its score holds the distribution only; the caller adds the rest)."""
    from llmscaffold.core.choice_score import entropy, normalised, pick, seeded_rng

    n, cfg = len(task.shown), run.config
    model_dist = normalised(s.probs) if s is not None else [1.0 / n] * n
    dist = normalised([p * w for p, w in zip(model_dist, weights)]) if weights is not None else model_dist
    draw = kind == "feasible" or cfg.temperature > 0
    rng = seeded_rng(task.pres.task_id, key, variant, k) if draw else None
    chosen = pick(dist, cfg.temperature if kind != "feasible" else 1.0, rng)
    score: dict[str, Any] = {}
    by_original = [0.0] * n
    for i, p in enumerate(dist, start=1):
        by_original[task.pres.original(i) - 1] = p
    score["distribution"] = {
        "dist": dist, "dist_original": by_original, "entropy": entropy(dist), "chosen": chosen, "sampled": draw,
        "mass": float(sum(s.probs)) if s is not None else None, "feasibility": weights,
        "model_dist": model_dist if weights is not None and s is not None else None,
    }
    score["cached"] = bool(s.cached) if s is not None else False
    return dict(bench_id=run.result.bench_id, suite=run.suite.name, item_id=task.pres.task_id, model=key,
                variant=variant, sample_index=k, raw_response="", choice_index=chosen,
                parse_error=None, score=score)
