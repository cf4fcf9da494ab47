"""Run a frozen-state benchmark: render, query every model (cached, concurrent), parse, score.

Results go to the run store's bench_results table, keyed by (bench_id, task, model, variant,
sample_index); a re-run skips what is recorded, and the response cache makes repeated
questions free. The bench id hashes what changes the answers' meaning (suite content,
temperature, token limit, notes, verification, permutations), not the model list, so adding
a model to a finished bench only runs that model. The stored model is the client's identity
(see model_key): the same name behind another server (--api-base) is another row. So is an
observation with the scene's picture (observed_key): text and image answers to the same items
are rows of one bench, compared side by side (evals.bench.observation). So are score mode's rows
('KEY [score]'), SayCan's ('saycan/KEY') and feasibility alone ('feasible'): evals.bench.score_mode.
"""

from __future__ import annotations

import hashlib
import json
import time
from typing import Any, Callable, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from llmscaffold.core.base.types import UserError
from llmscaffold.core.observation import IMAGE_SIZE, ImageSize
from llmscaffold.evals.bench.keys import model_key, observed_key, split_observed, stored_key  # noqa: F401 (re-exported)
from llmscaffold.evals.bench.order_bias import Presentation, presentation_fields, presentations
from llmscaffold.evals.bench.references import is_reference
from llmscaffold.evals.scoring import ItemScorer, PhysicsVerifier, reasoning_fields, scorer_for
from llmscaffold.evals.suites.catalog import load_suite
from llmscaffold.evals.suites.format import Suite, SuiteItem


class BenchConfig(BaseModel):
    """What to benchmark: a suite, models, prompt variants, sampling and verification."""

    model_config = ConfigDict(extra="forbid")

    suite: str
    """Curated suite id or path to a JSONL suite file."""
    models: list[str] = Field(min_length=1)
    """Model names (any backend name)."""
    variants: list[str] = Field(default_factory=lambda: ["interesting"])
    """System prompt variants."""
    samples: int = Field(1, ge=1, le=1000)
    """Samples per (item, model, variant); > 1 makes sense at temperature > 0."""
    temperature: float = Field(0.0, ge=0.0, le=2.0)
    """Sampling temperature."""
    max_tokens: int = Field(512, ge=1, le=32_768)
    """Completion token limit."""
    notes: list[str] = Field(default_factory=list)
    """Notes appended to the system prompt."""
    verify: Literal["none", "physics"] = "none"
    """physics: re-execute each chosen action in PyBullet (kinematic mode)."""
    permutations: int | None = Field(None, ge=0, le=120)
    """Order-bias presentations per item; None: the item's meta['permutations'] (else 1)."""
    chunk: int = Field(64, ge=1)
    """Requests per complete_many batch; results are stored after each batch."""
    observations: list[Literal["text", "image", "text+image"]] = Field(default_factory=lambda: ["text"], min_length=1)
    """What each model is shown: text (the paper's prompt), image, text+image; several compare them on
    the same items (a picture's rows are stored under observed_key's model name)."""
    image_size: ImageSize = IMAGE_SIZE
    """Width and height of the pictures (when an observation includes them)."""
    items: int | None = Field(None, ge=1)
    """Ask only a stratified sample of this many items (evals.suites.sampling); None: every item. The bench id
    is the full suite's, so a later full run finds the sample's rows already stored."""
    sample_seed: int = Field(0, ge=0)
    """Seed of that sample: the same items for the same seed on every machine."""
    choices: list[Literal["generate", "score"]] = Field(default_factory=lambda: ["generate"], min_length=1)
    """How each model is asked: generate (sample and parse an answer, the paper) and/or score (its
    candidate distribution; rows under 'KEY [score]'). saycan/<model> and feasible always score."""
    saycan_floor: float = Field(0.01, ge=0.0, le=1.0)
    """P_feasible of a candidate the effect model finds infeasible (saycan/<model> rows)."""

    @field_validator("observations", "choices")
    @classmethod
    def _distinct(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v):
            raise ValueError(f"{v} names a mode twice")
        return v

    @field_validator("models", "variants")
    @classmethod
    def _unique(cls, v: list[str]) -> list[str]:
        v = [s.strip() for s in v if s.strip()]
        if not v:
            raise ValueError("give at least one name")
        if len(set(v)) != len(v):
            raise ValueError(f"names repeat: {v}")
        return v


class BenchResult(BaseModel):
    """What a bench run did: its id, the rows it covers and any model failures."""

    model_config = ConfigDict(extra="forbid")

    bench_id: str
    suite: str
    """Suite name."""
    rows: list[dict[str, Any]]
    """Stored results for the configured models, variants and samples."""
    new: int = 0
    """Results computed in this call (the rest were already recorded)."""
    failures: dict[str, str] = Field(default_factory=dict)
    """model -> why its calls failed (its finished results are kept)."""
    failed_calls: int = 0
    """Calls that returned an error (not stored; a re-run retries them)."""
    physics_executed: int = 0
    """Distinct (state, action) pairs executed in PyBullet."""
    expected: int = 0
    """Answers the bench asks for (presentations x variants x samples x models x observations)."""
    wall_s: float = 0.0
    sample: str | None = None
    """With BenchConfig.items: which items were asked ('stratified sample of 40 of 250 items (seed 0)')."""


def sampled(suite: Suite, config: BenchConfig) -> Suite:
    """The suite, or its stratified sample of config.items items (evals.suites.sampling)."""
    if config.items is None or config.items >= len(suite.items):
        return suite
    from llmscaffold.evals.suites.sampling import sample_ids

    keep = set(sample_ids(suite.items, config.items, config.sample_seed, suite.name))
    return suite.model_copy(update={"items": tuple(i for i in suite.items if i.id in keep)})


def bench_id(suite: Suite, config: BenchConfig) -> str:
    """Deterministic id of a bench: suite content plus the settings that change answers."""
    ident = {
        "suite": suite.hash, "temperature": config.temperature, "max_tokens": config.max_tokens,
        "notes": config.notes, "verify": config.verify, "permutations": config.permutations,
    }
    blob = json.dumps(ident, sort_keys=True, separators=(",", ":")).encode()
    return f"{suite.name}-{hashlib.sha256(blob).hexdigest()[:10]}"


def make_clients(models: list[str], cache: Any = None, max_concurrency: int = 4,
                 api_base: str | None = None, timeout: float | None = None) -> dict[str, Any]:
    """One LLMClient per model; an unknown model fails here, before anything is asked.

    api_base and timeout (one call's deadline, seconds) go to the LiteLLM models only (a provider
    or an OpenAI-compatible server: llama.cpp, vLLM).
    """
    from llmscaffold.backends import LLMClient
    from llmscaffold.backends.registry import through_litellm

    models = [m for m in models if not is_reference(m)]  # references ask no model (evals.bench.references)
    # LLMClient builds its backend now: an unknown model or a missing key is a BackendError
    # (a UserError naming the model and the fix) before any model is asked anything.
    def options(model: str) -> dict[str, Any]:
        if not through_litellm(model):  # the embedded model, fakes, a user's own backend
            return {}
        server = {"api_base": api_base} if api_base else {}
        return {**server, "timeout": timeout} if timeout is not None else server

    from llmscaffold.evals.bench.score_mode import asked_model

    # saycan/<m> asks m; feasible asks no model (None)
    return {m: LLMClient(asked_model(m), cache=cache, max_concurrency=max_concurrency, **options(asked_model(m)))
            if asked_model(m) else None for m in models}


class _Task:
    """One presentation of one item: the candidates as shown, their sentences, the scorer."""

    __slots__ = ("item", "pres", "scorer", "shown", "sentences", "relations")

    def __init__(self, item: SuiteItem, pres: Presentation, scorer: ItemScorer, relations: list) -> None:
        self.item, self.pres, self.scorer, self.relations = item, pres, scorer, relations
        self.shown = pres.shown(item)
        self.sentences = [a.sentence(item.state.objects) for a in self.shown]


def build_tasks(suite: Suite, permutations: int | None) -> list[_Task]:
    """Every presentation of every item, each item scored once by the effect model."""
    from llmscaffold.symbolic import EffectModel, relations

    model = EffectModel()
    tasks = []
    for item in suite.items:
        scorer = scorer_for(item.state, item.candidates, item.meta, model)  # physics labels if generated
        rels = relations(item.state)
        p = permutations if permutations is not None else int(item.meta.get("permutations", 1))
        tasks += [_Task(item, pres, scorer, rels) for pres in presentations(item, p)]
    return tasks


def render_messages(task: _Task, variant: str, notes: list[str], structured: bool, observation: str = "text",
                    image: bytes | None = None) -> list[dict[str, Any]]:
    """The [system, user] messages of one task, as every model of the bench is asked them."""
    from llmscaffold.core import prompts

    msgs = prompts.messages(
        task.item.state, task.item.history, task.shown, variant, notes,
        object_order=task.pres.object_order, relations=task.relations, structured=structured,
        observation=observation, image=image,
    )
    note = task.item.meta.get("scene_note")  # what relations cannot say (a generated item's offsets)
    if note and isinstance(msgs[-1].get("content"), str):
        text = msgs[-1]["content"]
        head, sep, tail = text.rpartition("\n\nPossible actions:")  # after the scene, before the actions
        msgs[-1] = {**msgs[-1], "content": f"{head}\n\n{note}{sep}{tail}" if sep else f"{text}\n{note}"}
    elif note and observation == "text+image":  # the text part describes the scene; image shows it
        first, *rest = msgs[-1]["content"]
        msgs[-1] = {**msgs[-1], "content": [{**first, "text": f"{first['text']}\n{note}"}, *rest]}
    return msgs


def parse_answer(text: str, task: _Task, structured: bool) -> tuple[int | None, str | None]:
    """The answer's choice: (1-based shown number, None) or (None, why the answer selects no candidate)."""
    from llmscaffold.core.parsing import ParseError, parse_choice, parse_structured

    n = len(task.shown)
    try:
        choice = parse_structured(text, n) if structured else parse_choice(text, n, task.sentences)
    except ParseError as exc:
        return None, str(exc) or "unparsable answer"
    if not 1 <= choice.index <= n:  # the parser checks this; a wrong index must not score anyway
        return None, f"selected action {choice.index} is not among 1..{n}"
    return choice.index, None


def score_answer(task: _Task, shown_index: int | None, verifier: PhysicsVerifier | None) -> dict[str, Any]:
    """Score of one parsed answer (shown_index is the number the model gave, 1-based)."""
    original = task.pres.original(shown_index) if shown_index is not None else None
    score = task.scorer.score(original)
    score.update(presentation_fields(task.item, task.pres, shown_index))
    if verifier is not None and score["parse_ok"]:
        action = task.item.candidates[original - 1]
        score["physics"] = verifier.verify(task.item.state, action, score)
    return score


def run_bench(
    config: BenchConfig,
    store: Any,
    clients: dict[str, Any] | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    verifier: PhysicsVerifier | None = None,
    executor: Any = None,
) -> BenchResult:
    """Run (or resume) a bench; every answer is stored as soon as its batch returns.

    executor: where the models are asked (evals.bench.ray_bench.RayBench: Ray workers); None: here.
    """
    t0 = time.perf_counter()
    suite = load_suite(config.suite)  # a malformed file fails here, before any model is called
    from llmscaffold.core.prompts import system_prompt

    for variant in config.variants:
        system_prompt(variant, config.notes)  # unknown variant / bad note: UserError now
    from llmscaffold.evals.bench.score_mode import asks, check_scored, run_scored

    check_scored(config, executor)
    if clients is None:
        clients = make_clients(config.models, cache=store.response_cache())
    missing = [m for m in config.models if m not in clients and not is_reference(m)]
    if missing:
        raise UserError(f"no client for model(s) {', '.join(missing)}")
    own_verifier = config.verify == "physics" and verifier is None and executor is None
    make_run = executor.bench_run if executor is not None else _Run  # Ray workers verify with their own
    run = make_run(config, store, suite, PhysicsVerifier("kinematic") if own_verifier else verifier, progress)
    try:
        for model in config.models:
            for observation in config.observations:
                for kind in asks(model, config.choices, clients.get(model)):
                    name = model if observation == "text" else f"{model} ({observation})"
                    name += " [score]" if kind == "score" else ""
                    try:
                        if kind == "generate":
                            run.model(model, clients.get(model), observation)
                        else:
                            key = stored_key(model, clients.get(model), kind, observation, config.image_size)
                            run_scored(run, model, clients.get(model), key, observation, kind, score_answer)
                    except UserError as exc:  # BackendError included: keep what is stored, go on with the others
                        run.result.failures[name] = str(exc)
    finally:
        if own_verifier and run.verifier is not None:
            run.verifier.close()
        run.close()
    result = run.result
    models = {stored_key(m, clients.get(m), kind, o, config.image_size) for m in config.models
              for o in config.observations for kind in asks(m, config.choices, clients.get(m))}
    variants = set(config.variants)
    asked = {t.pres.task_id for t in run.tasks} if config.items is not None else None
    result.rows = [
        r for r in store.bench_results(result.bench_id)
        if r["model"] in models and r["variant"] in variants and r["sample_index"] < config.samples
        and (asked is None or r["item_id"] in asked)
    ]
    if config.items is not None:
        from llmscaffold.evals.suites.sampling import counted, describe

        result.sample = describe(len({t.item.id for t in run.tasks}), len(suite.items), config.sample_seed,
                                 len(counted(suite.items)))
    # a reference answers the text observation only (it reads no picture)
    shown = sum(("text" in config.observations) if is_reference(m) else len(config.observations) for m in config.models)
    result.expected = len(run.tasks) * len(config.variants) * config.samples * shown
    result.physics_executed = run.verifier.executed if run.verifier else 0
    result.wall_s = time.perf_counter() - t0
    return result


class _Run:
    """State of one bench run: tasks, what is already stored, prompts shared by the models."""

    def __init__(self, config: BenchConfig, store: Any, suite: Suite, verifier: PhysicsVerifier | None,
                 progress: Callable[[str, int, int], None] | None) -> None:
        self.config, self.store, self.suite, self.verifier, self.progress = config, store, suite, verifier, progress
        self.result = BenchResult(bench_id=bench_id(suite, config), suite=suite.name, rows=[])
        self.tasks = build_tasks(sampled(suite, config), config.permutations)
        self.done = store.bench_keys(self.result.bench_id)
        self._rendered: dict[tuple[str, str, bool, str], list[dict[str, Any]]] = {}
        self._schemas: dict[int, dict[str, Any]] = {}
        self.imager: Any = None
        """Renders the items' states when an observation includes a picture (core.observation)."""
        self.image_sha: dict[str, str] = {}
        """sha256 of each item state's picture (by state id), recorded with its rows."""

    def messages(self, task: _Task, variant: str, structured: bool, observation: str = "text") -> list[dict[str, Any]]:
        """The prompt of one task, rendered once per (task, variant, format, observation)."""
        key = (task.pres.task_id, variant, structured, observation)
        if key not in self._rendered:
            image = None
            if observation != "text":  # rendered only when a picture is asked, once per item state
                if self.imager is None:
                    from llmscaffold.core.observation import SceneImager

                    self.imager = SceneImager(self.config.image_size, keep=len(self.suite.items) or 1)
                shown = self.imager.image(task.item.state)
                self.image_sha[task.item.state.state_id] = shown.sha256
                image = shown.png
            self._rendered[key] = render_messages(task, variant, self.config.notes, structured, observation, image)
        return self._rendered[key]

    def close(self) -> None:
        """Release the renderer's physics client, if one was started."""
        if self.imager is not None:
            self.imager.close()
            self.imager = None

    def _requests(self, batch: list[tuple[_Task, str, int]], structured: bool, observation: str) -> list[Any]:
        """The requests of (task, variant, sample) triples, as the local run and a Ray worker send them."""
        from llmscaffold.backends.types import Request

        cfg = self.config
        # The config already bounds temperature, max_tokens and samples, and the client checks
        # the messages: built without re-validation (it copied every prompt per request).
        return [
            Request.model_construct(
                messages=self.messages(task, variant, structured, observation), temperature=cfg.temperature,
                max_tokens=cfg.max_tokens, sample_index=k,
                json_schema=self._schema(len(task.shown)) if structured else None,
            )
            for task, variant, k in batch
        ]

    def _schema(self, n: int) -> dict[str, Any]:
        from llmscaffold.core.parsing import choice_schema

        if n not in self._schemas:
            self._schemas[n] = choice_schema(n)
        return self._schemas[n]

    def model(self, model: str, client: Any, observation: str = "text") -> None:
        """Ask one model everything not yet stored, batch by batch; stop at a failing batch."""
        if client is None and is_reference(model):  # no model call: scored and stored the same way (text only)
            if observation == "text":
                from llmscaffold.evals.bench.references import reference_rows

                reference_rows(self, model, score_answer)
            return
        # LLMClient.prefers_structured already falls back to its backend's preference
        cfg, structured = self.config, bool(getattr(client, "prefers_structured", False))
        key = observed_key(model_key(model, client), observation, cfg.image_size)
        if observation != "text" and callable(getattr(client, "check_images", None)):
            client.check_images()  # a text-only model: one line, before anything is rendered or asked
        pending = [
            (task, variant, k)
            for variant in cfg.variants for task in self.tasks for k in range(cfg.samples)
            if (task.pres.task_id, key, variant, k) not in self.done
        ]
        for start in range(0, len(pending), cfg.chunk):
            batch = pending[start : start + cfg.chunk]
            completions = client.complete_many(self._requests(batch, structured, observation), return_errors=True)
            failed = False
            rows = []
            for (task, variant, k), comp in zip(batch, completions):
                if comp.error:
                    self.result.failed_calls += 1
                    self.result.failures.setdefault(model, comp.error)
                    failed = True
                    continue
                rows.append(self._row(key, task, variant, k, comp, structured,
                                      self.image_sha.get(task.item.state.state_id) if observation != "text" else None,
                                      api_base=getattr(client, "address", None)))
            self.result.new += sum(self.store.add_bench_results(rows))  # one transaction per batch
            if self.progress:
                label = model if observation == "text" else f"{model} ({observation})"
                self.progress(label, min(start + cfg.chunk, len(pending)), len(pending))
            if failed:  # the model is failing (its retries were spent): stop asking, keep what we have
                return

    def _row(self, model: str, task: _Task, variant: str, k: int, comp: Any, structured: bool,
             image: str | None = None, api_base: str | None = None) -> dict[str, Any]:
        shown_index, perr = parse_answer(comp.text, task, structured)
        score = score_answer(task, shown_index, self.verifier)
        score.update(reasoning_fields(comp.text, task.item.state, task.shown, shown_index))
        score["cached"] = bool(comp.cached)
        if image is None and split_observed(model)[1] != "text":  # a row asked by another executor's worker
            image = self.image_sha.get(task.item.state.state_id)
        if image is not None:  # the picture the model was shown: its hash, never its bytes
            score["image_sha256"] = image
        return dict(
            bench_id=self.result.bench_id, suite=self.suite.name, item_id=task.pres.task_id, model=model,
            variant=variant, sample_index=k, raw_response=comp.text, choice_index=shown_index, parse_error=perr,
            score=score, api_base=api_base,
        )
