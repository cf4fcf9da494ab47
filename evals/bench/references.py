"""Reference rows of a bench: random, first, oracle and the knowledge ablations, where a model goes.

A reference chooses among a task's shown candidates without a model call, and its row is scored
and stored like a model's (bench_results, same scorer): raw_response says what it chose
("reference:oracle chose 3"). Choices are deterministic: random (and an oracle's tie-break) is
seeded by the name, the task id and the sample index, never a global generator; every oracle
breaks ties with the same draw (so an ablation's rows differ from oracle's only where its beliefs do).

- random: uniform over the candidates shown; its expected chose-best is the mean over tasks of
  (best candidates shown / candidates shown), computed from the labels (random_expectation);
- first: always candidate 1 as shown (the floor of order bias);
- oracle: the best shown candidate by the symbolic effect model's predicted utility
  (symbolic.affordance.predicted_utility), ties broken at random;
- oracle-no-<belief>: the same over an effect model with that belief switched (symbolic.ABLATIONS).
"""

from __future__ import annotations

import hashlib
import math
from typing import Any

import numpy as np

ORACLE_PREFIX = "oracle-no-"


def reference_names() -> list[str]:
    """Every reference name: random, first, oracle, oracle-no-<belief> for each ablation."""
    from llmscaffold.symbolic.beliefs import ABLATIONS

    return ["random", "first", "oracle", *(ORACLE_PREFIX + b for b in ABLATIONS)]


def is_reference(name: str) -> bool:
    """Whether a --models name is a reference chooser rather than a model."""
    return name in reference_names()


def draw_rng(name: str, task_id: str, sample_index: int) -> np.random.Generator:
    """The generator of a reference's draw for one task and sample (seeded by all three)."""
    digest = hashlib.sha256(f"{name}:{task_id}:{sample_index}".encode()).digest()
    return np.random.default_rng(int.from_bytes(digest[:8], "big"))


class Chooser:
    """One reference's choices over bench tasks (its effect model built once)."""

    def __init__(self, name: str) -> None:
        if not is_reference(name):
            raise ValueError(f"{name!r} is not a reference; use one of {', '.join(reference_names())}")
        self.name = name
        self._model: Any = None
        if name.startswith("oracle"):
            from llmscaffold.symbolic import ABLATIONS, EffectModel

            belief = name.removeprefix(ORACLE_PREFIX) if name.startswith(ORACLE_PREFIX) else None
            self._model = EffectModel(beliefs=ABLATIONS[belief]) if belief else EffectModel()

    def utilities(self, task: Any) -> list[float]:
        """Predicted utility of each shown candidate (oracles only)."""
        from llmscaffold.symbolic.affordance import predicted_utility

        return [predicted_utility(self._model, task.item.state, a) for a in task.shown]

    def choose(self, task: Any, sample_index: int) -> tuple[int, str]:
        """(1-based shown number, the row's raw_response) for one task and sample."""
        n = len(task.shown)
        # every oracle breaks ties with the same draw, so an ablation differs from the oracle only
        # where its beliefs do (paired rows)
        rng = draw_rng("oracle" if self.name.startswith("oracle") else self.name, task.pres.task_id, sample_index)
        if self.name == "first":
            return 1, "reference:first chose 1"
        if self.name == "random":
            pick = int(rng.integers(n)) + 1
            return pick, f"reference:random chose {pick} of {n}"
        values = self.utilities(task)
        top = max(values)
        best = [i + 1 for i, v in enumerate(values) if v == top]
        pick = best[int(rng.integers(len(best)))] if len(best) > 1 else best[0]
        ties = f", tied with {','.join(map(str, best))}" if len(best) > 1 else ""
        return pick, f"reference:{self.name} chose {pick} (predicted utility {top:g}{ties})"


def reference_rows(run: Any, name: str, score_answer: Any) -> int:
    """Score (with the bench's score_answer) and store a reference's rows for every task, variant
    and sample not yet stored; how many were new."""
    chooser, cfg = Chooser(name), run.config
    # a Ray run's verifier only counts the workers' executions: references are scored unverified there
    verifier = run.verifier if callable(getattr(run.verifier, "verify", None)) else None
    rows = []
    for variant in cfg.variants:
        for task in run.tasks:
            for k in range(cfg.samples):
                if (task.pres.task_id, name, variant, k) in run.done:
                    continue
                shown_index, raw = chooser.choose(task, k)
                score = score_answer(task, shown_index, verifier)
                score.update(has_reasoning=False, reasoning_agrees=None, cached=False, reference=True)
                rows.append(dict(bench_id=run.result.bench_id, suite=run.suite.name, item_id=task.pres.task_id,
                                 model=name, variant=variant, sample_index=k, raw_response=raw,
                                 choice_index=shown_index, parse_error=None, score=score))
    new = sum(run.store.add_bench_results(rows)) if rows else 0
    run.result.new += new
    if run.progress:
        run.progress(name, len(rows), len(rows))
    return new


def best_share(task: Any) -> float:
    """Share of the shown candidates that are best (random's chance of choosing best on this task)."""
    return len(task.scorer.best) / len(task.shown)


def random_expectation(tasks: list[Any]) -> tuple[float, float]:
    """random's exact expected chose-best over the tasks and its standard error (a sum of
    independent Bernoulli draws, one per task): (mean, se)."""
    ps = [best_share(t) for t in tasks]
    if not ps:
        return math.nan, math.nan
    mean = sum(ps) / len(ps)
    return mean, math.sqrt(sum(p * (1 - p) for p in ps)) / len(ps)


TARGETS: dict[str, str | None] = {
    "sphere-top": "sphere",
    "sphere-base": "sphere",
    "cone-apex": "cone",
    "lying-cylinder": "lying",
    "plank-bridge": "bridge",
    "offset-topple": "topple",
    "tower-continue-distractors": "order",
    "order-bias-permutations": None,  # presentation order, not a belief: `first` is its reference
}
"""Generated category -> the ablated belief it is built to test (docs/reference.md)."""

DEPENDS: dict[str, frozenset[str]] = {
    # read off each generator's good moves and traps (evals/suites/categories.py, gen_shapes.py):
    # every good move builds on the tallest stack (order); sphere traps where a sphere is offered
    "sphere-top": frozenset({"sphere", "order"}),
    "sphere-base": frozenset({"sphere", "order"}),
    "cone-apex": frozenset({"cone", "order"}),
    "lying-cylinder": frozenset({"lying", "order"}),
    "plank-bridge": frozenset({"bridge", "sphere", "order"}),
    "offset-topple": frozenset({"topple", "order"}),
    "tower-continue-distractors": frozenset({"order", "sphere"}),
    "order-bias-permutations": frozenset({"order", "sphere"}),
}
"""Generated category -> every belief its best or trap candidates need; the others must not matter."""
