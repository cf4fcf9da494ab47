"""`llmscaffold reproduce`: every preset with the policies its provenance compares, then the report.

Each run is recorded in the store and resumed by a re-run (run_experiment(resume=True) continues
the latest run with the same config), so an interrupted reproduction continues where it stopped.
The plan (runs, model calls, cost where LiteLLM knows the price) is the same for --dry-run.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Callable

from pydantic import BaseModel, ConfigDict

from llmscaffold.core.base.types import UserError
from llmscaffold.core.config import ExperimentConfig, make_config
from llmscaffold.core.presets import PRESETS

PAPER_MODEL = "gpt-3.5-turbo"
"""The model the paper used."""
EMBEDDED_MODEL = "local/smollm2"
"""The embedded model, used without an OpenAI key."""
COMPLETION_TOKENS = 150
"""Generated tokens assumed per call for the cost estimate (reasoning plus the selection line)."""


class PlannedRun(BaseModel):
    """One run of the reproduction: a preset with one policy."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    preset: str
    """The preset's name."""
    policy: str
    """llm or random."""
    config: ExperimentConfig
    """The run's config."""
    calls: int
    """Model calls at least (one per step; re-asks and new sets add more)."""
    prompt_tokens: int
    """Prompt tokens of those calls, estimated from a rendered prompt of the preset."""


def default_model() -> str:
    """The paper's model when an OpenAI key is set, else the embedded one."""
    return PAPER_MODEL if os.environ.get("OPENAI_API_KEY") else EMBEDDED_MODEL


def is_embedded(model: str) -> bool:
    """Whether a model name runs in-process (the embedded llama.cpp backend)."""
    return model == "local" or model.startswith("local/")


def plan(model: str | None = None, sessions: int | None = None, mode: str | None = None,
         steps: int | None = None, client: dict[str, Any] | None = None) -> list[PlannedRun]:
    """The runs: each preset with the llm policy, and random where its provenance compares with random.

    client: the model's server options (api_base, timeout), for the llm runs.
    """
    model = model or default_model()
    runs = []
    for name, preset in PRESETS.items():
        policies = ["llm"] + (["random"] if "random" in preset.provenance.compare_with else [])
        for policy in policies:
            options = None
            if client and policy == "llm":
                options = {**preset.config.policy_options, "client_options": {
                    **preset.config.policy_options.get("client_options", {}), **client}}
            cfg = make_config(preset.config, model=model, sessions=sessions, mode=mode, steps=steps, policy=policy,
                              name=name if policy == "llm" else f"{name}-{policy}", policy_options=options)
            calls = cfg.sessions * cfg.steps if policy == "llm" else 0
            runs.append(PlannedRun(preset=name, policy=policy, config=cfg, calls=calls,
                                   prompt_tokens=calls * _prompt_tokens(cfg) if calls else 0))
    return runs


def _prompt_tokens(cfg: ExperimentConfig) -> int:
    """Tokens of a mid-session prompt of the preset (objects apart, 5 actions of history), ~4 characters each."""
    import numpy as np

    from llmscaffold.core import prompts
    from llmscaffold.core.base.types import Pose, SceneState
    from llmscaffold.core.candidates import ActionSampler

    state = SceneState(objects=cfg.objects, poses=tuple(
        Pose(position=(0.5 + 0.1 * i, -0.3 + 0.15 * i, 0.425)) for i in range(len(cfg.objects))))
    sampler = ActionSampler(positions=cfg.positions, weights=cfg.weights())
    rng = np.random.default_rng(0)
    actions = [sampler.sample(rng, len(cfg.objects)) for _ in range(5 + cfg.candidates)]
    msgs = prompts.messages(state, actions[:5], actions[5:], cfg.variant, cfg.notes,
                            relations=[], new_set=prompts.invites_new_set(cfg.variant))
    return sum(len(m["content"]) for m in msgs) // 4


def price(model: str) -> tuple[float, float] | None:
    """(input, output) US dollars per token from LiteLLM's local price map, or None if it has none."""
    if is_embedded(model):
        return (0.0, 0.0)
    os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")  # else litellm fetches the map at import
    try:
        import litellm
    except ImportError:
        return None
    entry = litellm.model_cost.get(model) or litellm.model_cost.get(model.split("/", 1)[-1])
    if not entry or "input_cost_per_token" not in entry:
        return None
    return float(entry["input_cost_per_token"]), float(entry.get("output_cost_per_token", 0.0))


def plan_lines(runs: list[PlannedRun]) -> list[str]:
    """The plan as printed by --dry-run: one line per run, then the totals and the cost."""
    model = next((r.config.model for r in runs if r.policy == "llm"), "?")
    lines = [preface(model)[0].replace("llmscaffold reproduce: run on", "plan: runs on", 1)]
    for r in runs:
        c = r.config
        who = f"llm {c.model}, {c.variant}" if r.policy == "llm" else "random"
        lines.append(f"{c.name}: {c.objects_text()}; {', '.join(c.positions)}; {who}; {c.sessions} sessions x "
                     f"{c.steps} steps, mode {c.mode}; {r.calls} model calls")
    calls = sum(r.calls for r in runs)
    tokens = sum(r.prompt_tokens for r in runs)
    lines.append(f"total: {len(runs)} runs, {calls} model calls at least (re-asks and new sets add more), "
                 f"about {tokens} prompt + {calls * COMPLETION_TOKENS} generated tokens")
    cost = price(model)
    if is_embedded(model):
        lines.append(f"cost: none, {model} is the embedded model (runs on this machine)")
    elif cost is None:
        lines.append(f"cost: unknown, LiteLLM has no price for {model}")
    else:
        usd = tokens * cost[0] + calls * COMPLETION_TOKENS * cost[1]
        lines.append(f"cost: about ${usd:.2f} for {model} at LiteLLM's prices (more with re-asks)")
    problem = missing(runs)
    if problem:
        lines.append(f"missing: {problem}; the run would fail")
    return lines


def missing(runs: list[PlannedRun]) -> str | None:
    """Why the planned model cannot be asked (a key not set, an unknown model), or None."""
    from llmscaffold.backends import LLMClient

    llm = next((r.config for r in runs if r.policy == "llm"), None)
    if llm is None or is_embedded(llm.model):  # the embedded model needs no key (and loading it is slow)
        return None
    try:
        LLMClient(llm.model, **llm.policy_options.get("client_options", {}))
    except UserError as exc:  # BackendError: the one line the run would end with
        return str(exc)
    return None


def preface(model: str) -> tuple[str, list[str]]:
    """The report's title (its first line) and first paragraph, naming the model it ran on."""
    if is_embedded(model):
        why = "no OPENAI_API_KEY was set" if not os.environ.get("OPENAI_API_KEY") else "it was asked for"
        title = (f"llmscaffold reproduce: run on the embedded model {model} ({why}), not the paper's "
                 f"{PAPER_MODEL}")
    else:
        title = f"llmscaffold reproduce: run on {model} (the paper used {PAPER_MODEL})"
    return title, ["Every preset with the policies its provenance compares; the paper's reported outcomes "
                   "are in the table 'The paper's reported outcomes beside ours'."]


def reproduce(runs: list[PlannedRun], db: str | Path, out: str | Path, progress: bool = True,
              say: Callable[[str], None] = print, **report_options: Any) -> Any:
    """Run (or resume) every planned run in db, then write the report of those runs under out."""
    from llmscaffold.core.runtime.experiment import run_experiment
    from llmscaffold.core.store import RunStore
    from llmscaffold.evals.report.build import ReportOptions, build_report

    if not runs:
        raise UserError("nothing to reproduce")
    ids = []
    with RunStore(db) as store:
        for i, r in enumerate(runs, 1):
            say(f"[{i}/{len(runs)}] {r.config.name} ({r.policy})")
            ids.append(run_experiment(r.config, store, resume=True, progress=progress))
    model = next((r.config.model for r in runs if r.policy == "llm"), EMBEDDED_MODEL)
    title, lines = preface(model)
    return build_report(db, out, ReportOptions(run_ids=ids, title=title, preface=lines, **report_options))
