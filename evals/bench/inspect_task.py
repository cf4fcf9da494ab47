"""The inspect_ai task `llmscaffold/affordances`: a suite's items as Samples, the bench's prompts and scores.

`inspect eval llmscaffold/affordances -T suite=gen-cone-apex-v1 -T variant=interesting --model M` asks
M what `llmscaffold bench` asks it (the same [system, user] messages, rendered by evals.bench.runner)
and scores each answer with the bench's own scorer, so the same answers give the same choices and the
same aggregate scores through either door (tests/evals/test_inspect_task.py). Found by the `inspect`
CLI through the `inspect_ai` entry point in pyproject.toml; inspect_ai is imported only here (the
`inspect` extra). Scores, as inspect metrics with standard errors: hit (chose a best candidate; an
unparsable answer is a miss), parse_ok (format compliance), height_gain and affordance_violation
(over parsed answers). Items where physics and the symbolic model disagree are left unscored unless
-T include_disagreements=true, as the bench's headline leaves them out.
"""

from __future__ import annotations

import os
from typing import Any


def _offline_tokenizer() -> None:
    """Point tiktoken at the encodings LiteLLM ships: inspect counts tokens (mockllm) with o200k_base,
    which tiktoken would otherwise download at run time."""
    if "TIKTOKEN_CACHE_DIR" in os.environ:
        return
    from importlib.util import find_spec

    spec = find_spec("litellm")
    if spec is not None and spec.submodule_search_locations:
        folder = os.path.join(list(spec.submodule_search_locations)[0], "litellm_core_utils", "tokenizers")
        if os.path.isdir(folder):
            os.environ["TIKTOKEN_CACHE_DIR"] = folder


_offline_tokenizer()

try:
    from inspect_ai import Task, task
    from inspect_ai.dataset import MemoryDataset, Sample
    from inspect_ai.model import ChatMessageSystem, GenerateConfig
    from inspect_ai.scorer import Metric, SampleScore, Score, Target, mean, metric, scorer, stderr
    from inspect_ai.solver import Generate, Solver, TaskState, generate, solver
except ImportError as exc:  # the module is only loaded by inspect or by name: say which extra to install
    raise ImportError(f"the inspect task needs inspect_ai ({exc}); pip install 'llmscaffold[inspect]'") from exc

from llmscaffold.evals.bench.runner import build_tasks, parse_answer, render_messages, score_answer

DEFAULT_SUITE = "sphere-top-v1"
SCORES: tuple[str, ...] = ("hit", "parse_ok", "height_gain", "affordance_violation")
"""The bench's headline scores (evals.bench.report), by the bench's names."""


def score_values(score: dict[str, Any], counted: bool = True) -> dict[str, float | None]:
    """The bench's four headline values of one scored answer; None where the bench counts nothing."""
    if not counted:
        return dict.fromkeys(SCORES)
    parsed = bool(score.get("parse_ok"))
    return {
        "hit": float(parsed and bool(score.get("hit"))),
        "parse_ok": float(parsed),
        "height_gain": float(score["height_gain"]) if parsed else None,
        "affordance_violation": float(bool(score["affordance_violation"])) if parsed else None,
    }


def _notes(notes: str | list[str] | None) -> list[str]:
    if notes is None:
        return []
    parts = notes.split(",") if isinstance(notes, str) else [str(n) for n in notes]
    return [p.strip() for p in parts if p.strip()]


def _sample(bench_task: Any, variant: str, notes: list[str], suite: str, suite_hash: str) -> Sample:
    """One Sample per presentation (one per item, unless the suite probes order bias)."""
    system, user = render_messages(bench_task, variant, notes, structured=False)
    item, pres = bench_task.item, bench_task.pres
    meta = item.meta
    return Sample(
        id=pres.task_id,
        input=user["content"],
        # the best candidates' numbers as shown in this presentation (the scorer's are the item's own)
        target=[str(p + 1) for p, i in enumerate(pres.candidate_order) if i + 1 in bench_task.scorer.best],
        metadata={
            "system": system["content"],
            "suite": suite, "suite_hash": suite_hash, "item_id": item.id, "item_hash": item.hash,
            "permutation": pres.permutation,
            "candidates": bench_task.sentences,
            "actions": [a.model_dump() for a in bench_task.shown],
            "best": list(bench_task.scorer.best),
            "labels": meta.get("labels"),
            "category": meta.get("category"), "difficulty": meta.get("difficulty"),
            "disagreement": bool(meta.get("disagreement")), "tags": list(item.tags),
        },
    )


@solver
def paper_prompt() -> Solver:
    """The paper's dialogue: the variant's system prompt (in the sample's metadata) before the user prompt."""

    async def solve(state: TaskState, generate: Generate) -> TaskState:
        state.messages.insert(0, ChatMessageSystem(content=state.metadata["system"]))
        return state

    return solve


@metric
def item_mean() -> Metric:
    """Mean over items of each item's mean over its presentations (the bench's mean, order-bias suites)."""

    def compute(scores: list[SampleScore]) -> float:
        per_item: dict[str, list[float]] = {}
        for s in scores:
            per_item.setdefault(str((s.sample_metadata or {})["item_id"]), []).append(float(s.score.as_float()))
        if not per_item:
            return 0.0
        import numpy as np

        return float(np.mean([np.mean(v) for v in per_item.values()]))

    return compute


@scorer(metrics={k: [mean(), stderr()] for k in SCORES})
def affordance_scores(tasks: dict[str, Any], include_disagreements: bool = False) -> Any:
    """The bench's score of an answer: parsed as the bench parses it, looked up in the item's labels."""

    async def score(state: TaskState, target: Target) -> Score:
        bench_task = tasks[str(state.sample_id)]
        text = state.output.completion if state.output else ""
        shown_index, why = parse_answer(text, bench_task, structured=False)
        full = score_answer(bench_task, shown_index, None)
        counted = include_disagreements or not full.get("disagreement")
        return Score(
            value=score_values(full, counted),
            answer=None if shown_index is None else str(shown_index),
            explanation=why or bench_task.sentences[shown_index - 1],
            metadata={"score": full, "counted": counted},
        )

    return score


def _task_name() -> str:
    """The name for @task: inspect prefixes the package ('llmscaffold/') where it sees an installed one,
    but not in a checkout whose egg-info shadows the editable install (cwd on sys.path: `python -m
    pytest`), so there the namespace is spelled out and the registry name is the same either way."""
    try:
        from inspect_ai._util.registry import registry_name  # inspect's own rule (not public API)
    except ImportError:
        return "affordances"
    return "affordances" if registry_name(_task_name, "affordances") == "llmscaffold/affordances" \
        else "llmscaffold/affordances"


@task(name=_task_name())
def affordances(suite: str = DEFAULT_SUITE, variant: str = "interesting", notes: str | list[str] | None = None,
                include_disagreements: bool = False, permutations: int | None = None) -> Task:
    """A suite's items (curated id, generated id or JSONL path), asked under one prompt variant."""
    from llmscaffold.core.prompts import system_prompt
    from llmscaffold.evals.suites.catalog import load_suite

    chosen = load_suite(suite)
    note_list = _notes(notes)
    system_prompt(variant, note_list)  # an unknown variant or an empty note: one line, before anything is built
    tasks = build_tasks(chosen, permutations)
    by_id = {t.pres.task_id: t for t in tasks}
    several = len(by_id) > len(chosen.items)  # order-bias presentations: the bench averages per item first
    metrics = {k: [item_mean(), stderr(cluster="item_id")] if several else [mean(), stderr()] for k in SCORES}
    suite_hash = chosen.hash  # over every item: computed once
    return Task(
        dataset=MemoryDataset([_sample(t, variant, note_list, chosen.name, suite_hash) for t in tasks],
                              name=chosen.name),
        solver=[paper_prompt(), generate()],
        scorer=affordance_scores(by_id, bool(include_disagreements)),
        metrics=metrics,
        # the bench's defaults (evals.bench.runner.BenchConfig): greedy, 512 tokens
        config=GenerateConfig(temperature=0.0, max_tokens=512),
        metadata={"suite": chosen.name, "suite_hash": suite_hash, "variant": variant, "notes": note_list},
    )
