"""The LLM policy: offer numbered candidates in the paper's prompt, parse the answer, re-ask.

Each attempt is a fresh dialogue [system, user]. When an answer selects nothing valid it is
recorded (Decision.failures) and the model is asked again, with fresh candidates (`fresh`,
the released code's way), the same ones first (`same_then_fresh`) or always the same
(`same`); after `max_reasks` re-asks the step ends with no action (`fallback="none"`) or a
random candidate (`fallback="random"`), recorded. Backend failures (BackendError) propagate.
"""

from __future__ import annotations

import time
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from llmscaffold.core import prompts
from llmscaffold.core.candidates import ActionSampler, CandidateMode, make_candidates, order_candidates
from llmscaffold.core.parsing import ParseError, choice_schema, parse_choice, parse_structured
from llmscaffold.core.records import Decision, ModelCall, Observation, ParseFailure
from llmscaffold.core.types import Action, Choice, Position, UserError, short_error


class LLMPolicyConfig(BaseModel):
    """Options of the llm policy (unknown keys are refused)."""

    model_config = ConfigDict(extra="forbid")

    model: str = "local/smollm2"
    """Backend model name (gpt-3.5-turbo, openai/x, local/smollm2, scripted, echo, ...)."""
    variant: str = "interesting"
    """System prompt variant: interesting, novel, tower, a name from variants_file, or a file."""
    variants_file: str | None = None
    """File of user-defined variants (.txt/.md/.json/.toml; see prompts.load_variants)."""
    variants: dict[str, str] = Field(default_factory=dict)
    """Variant texts by name (or file path), pinned in a run's config so a resume rereads no file."""
    variant_files: dict[str, str] = Field(default_factory=dict)
    """sha256 of each variant file whose text is pinned in `variants` (provenance)."""
    notes: list[str] = Field(default_factory=list)
    """Notes appended to the system prompt: 'colors', 'sphere', or free sentences."""
    positions: tuple[Position, ...] = ("top", "next")
    """Positions candidates may use."""
    weights: dict[str, float] | None = None
    """Position weights of the candidate sampler (None: top 2 : next 1, else equal)."""
    candidate_mode: CandidateMode = "paper"
    """paper (with replacement), unique, no_noop or all."""
    k: int = Field(10, ge=1)
    """Number of candidates (ignored by mode all)."""
    object_order: list[int] | Literal["canonical", "reversed", "shuffled"] = "canonical"
    """Order of objects in the scene sentence: canonical, reversed, shuffled (per step) or a permutation."""
    candidate_order: Literal["sampled", "shuffled", "reversed", "sorted"] = "sampled"
    """Order of the numbered candidates."""
    structured: bool | None = None
    """Ask for JSON-schema output; None: if the backend prefers it."""
    temperature: float = Field(0.0, ge=0.0, le=2.0)
    """Sampling temperature (paper: 0)."""
    max_tokens: int = Field(512, ge=1)
    """Cap on generated tokens per answer."""
    max_reasks: int = Field(20, ge=0, le=100)
    """Re-asks after unparseable answers, at most 100 (default 20, as the released code)."""
    reask: Literal["fresh", "same_then_fresh", "same"] = "fresh"
    """Candidates for a re-ask: fresh ones, the same once then fresh, or always the same."""
    fallback: Literal["none", "random"] = "none"
    """When every answer failed: no action, or a random candidate (recorded as fallback)."""
    sample_index: int = Field(0, ge=0)
    """Base sample index (for K samples of a step at temperature > 0)."""
    client_options: dict[str, Any] = Field(default_factory=dict)
    """Extra options for the LLMClient (api_base, retries, ...)."""


def _config_error(exc: ValidationError) -> UserError:
    return UserError(f"llm policy option {short_error(exc)}")


class LLMPolicy:
    """Asks a model to choose among numbered candidates, as in the paper."""

    name = "llm"

    def __init__(self, client: Any = None, cache: Any = None, effect_model: Any = None,
                 **options: Any) -> None:
        try:
            self.config = LLMPolicyConfig(**options)
            """The validated options."""
        except ValidationError as exc:
            raise _config_error(exc) from None
        cfg = self.config
        self.sampler = ActionSampler(positions=cfg.positions, weights=cfg.weights)
        """Where candidates come from."""
        loaded = prompts.load_variants(cfg.variants_file) if cfg.variants_file else {}
        self.variants = {**loaded, **cfg.variants} or None
        # fail now, not at step 1, on an unknown variant or empty note
        prompts.system_prompt(cfg.variant, cfg.notes, variants=self.variants)
        self._client = client
        self._cache = cache
        self._effect_model = effect_model

    @property
    def client(self) -> Any:
        """The LLMClient (built on first use, so constructing the policy needs no backend)."""
        if self._client is None:
            from llmscaffold.backends import LLMClient

            self._client = LLMClient(self.config.model, cache=self._cache, **self.config.client_options)
        return self._client

    def structured(self) -> bool:
        """Whether answers are asked for as JSON (the option, else the backend's preference)."""
        if self.config.structured is not None:
            return self.config.structured
        # LLMClient.prefers_structured already falls back to its backend's flag
        return bool(getattr(self.client, "prefers_structured", False))

    def _object_order(self, rng: np.random.Generator, n: int) -> list[int] | None:
        order = self.config.object_order
        if order == "canonical":
            return None
        if order == "reversed":
            return list(range(n))[::-1]
        if order == "shuffled":
            return [int(i) for i in rng.permutation(n)]
        return prompts.check_order(order, n)

    def _candidates(self, rng: np.random.Generator, obs: Observation) -> list[Action]:
        cands = make_candidates(rng, obs.state, self.sampler, k=self.config.k,
                                mode=self.config.candidate_mode, effect_model=self._effect_model)
        return order_candidates(rng, cands, self.config.candidate_order)

    def choose(self, obs: Observation) -> Decision:
        """Ask, parse, re-ask on failure; the Decision records every attempt."""
        t0 = time.perf_counter()
        cfg = self.config
        rng = np.random.default_rng(obs.seed)
        structured = self.structured()
        objects = obs.state.objects
        relations = _relations(obs.state)
        order = self._object_order(rng, len(objects))
        candidates = self._candidates(rng, obs)
        calls: list[ModelCall] = []
        failures: list[ParseFailure] = []
        msgs: list[dict[str, Any]] = []
        text = ""
        for attempt in range(1, cfg.max_reasks + 2):
            if attempt > 1 and (cfg.reask == "fresh" or (cfg.reask == "same_then_fresh" and attempt > 2)):
                candidates = self._candidates(rng, obs)
                if cfg.object_order == "shuffled":
                    order = self._object_order(rng, len(objects))
            msgs = prompts.messages(obs.state, obs.history, candidates, cfg.variant, cfg.notes,
                                    object_order=order, relations=relations, variants=self.variants,
                                    structured=structured)
            # a repeated prompt needs a new sample index, or the response cache repeats the answer
            repeat = sum(1 for f in failures if f.candidates == candidates)
            completion = self.client.complete(
                msgs, temperature=cfg.temperature, max_tokens=cfg.max_tokens,
                sample_index=cfg.sample_index + repeat,
                json_schema=choice_schema(len(candidates)) if structured else None,
            )
            calls.append(_model_call(completion))
            _raise_if_failed(completion)
            text = completion.text
            try:
                choice = _parse(text, candidates, objects, structured)
            except ParseError as exc:
                reason = str(exc)
                if getattr(completion, "finish_reason", None) == "length":
                    reason += f" (the answer was cut at max_tokens={cfg.max_tokens})"
                failures.append(ParseFailure(attempt=attempt, raw_response=text, parse_error=reason,
                                             candidates=list(candidates)))
                continue
            return Decision(action=candidates[choice.index - 1], candidates=list(candidates), messages=msgs,
                            raw_response=text, choice=choice, attempts=attempt, calls=calls,
                            policy_s=time.perf_counter() - t0, failures=failures)
        action, fallback = None, None
        if cfg.fallback == "random":
            action, fallback = candidates[int(rng.integers(len(candidates)))], "random"
        return Decision(action=action, candidates=list(candidates), messages=msgs, raw_response=text,
                        parse_error=failures[-1].parse_error, attempts=len(failures), calls=calls,
                        policy_s=time.perf_counter() - t0, failures=failures, fallback=fallback)


def _relations(state: Any) -> list[Any]:
    from llmscaffold.symbolic import relations

    return relations(state)


def _parse(text: str, candidates: list[Action], objects: Any, structured: bool) -> Choice:
    sentences = [a.sentence(objects) for a in candidates]
    if not structured:
        return parse_choice(text, len(candidates), sentences)
    try:
        return parse_structured(text, len(candidates))
    except ParseError as exc:
        # a model may ignore the schema and answer in the paper's free-text format
        try:
            return parse_choice(text, len(candidates), sentences)
        except ParseError:
            raise exc from None


def _model_call(completion: Any) -> ModelCall:
    to_call = getattr(completion, "to_model_call", None)
    if callable(to_call):
        return to_call()
    return ModelCall(**{f: getattr(completion, f) for f in ModelCall.model_fields if hasattr(completion, f)})


def _raise_if_failed(completion: Any) -> None:
    error = getattr(completion, "error", None)
    if error:
        from llmscaffold.backends.types import BackendError

        model = getattr(completion, "model", "?")
        raise BackendError(f"model {model!r} did not answer: {error}", model=model, completion=completion)
