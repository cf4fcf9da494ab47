"""The LLM policy: offer numbered candidates in the paper's prompt, parse the answer, re-ask.

Each attempt is a fresh dialogue [system, user]. When an answer selects nothing valid it is
recorded (Decision.failures) and the model is asked again, with fresh candidates (`fresh`,
the released code's way), the same ones first (`same_then_fresh`) or always the same
(`same`); after `max_reasks` re-asks the step ends with no action (`fallback="none"`) or a
random candidate (`fallback="random"`), recorded. Backend failures (BackendError) propagate.

With a variant that invites it (tower_ask_new_set; or `new_set=True`), an answer may ask for a
different set of actions instead (core.parsing.parse_answer): fresh candidates are drawn, up to
`max_new_sets` times per step, and each request is recorded (Decision.new_sets). A request
beyond that is recorded too (granted False): a JSON answer's number is then taken, a free-text
request counts as an unusable answer (a re-ask).

With `choice="score"` the model is asked no answer: the probability of each candidate number after
the prompt and an answer prefix (core.choice_score) is read from the backend's score method, and the
argmax (or a seeded draw at temperature > 0) is taken; the Decision keeps the distribution.
"""

from __future__ import annotations

import time
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from llmscaffold.core import prompts
from llmscaffold.core import choice_score
from llmscaffold.core.base.records import Decision, ModelCall, NewSetRequest, Observation, ParseFailure
from llmscaffold.core.base.types import Action, Choice, Position, UserError, short_error
from llmscaffold.core.candidates import ActionSampler, CandidateMode, make_candidates, order_candidates
from llmscaffold.core.observation import IMAGE_SIZE, ImageSize
from llmscaffold.core.parsing import NewSet, ParseError, choice_schema, parse_answer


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
    new_set: bool | None = None
    """Read requests for a different set of actions; None: if the variant invites them (tower_ask_new_set)."""
    max_new_sets: int = Field(3, ge=0, le=100)
    """Fresh candidate sets drawn per step on the model's request, at most 100 (default 3)."""
    fallback: Literal["none", "random"] = "none"
    """When every answer failed: no action, or a random candidate (recorded as fallback)."""
    sample_index: int = Field(0, ge=0)
    """Base sample index (for K samples of a step at temperature > 0)."""
    client_options: dict[str, Any] = Field(default_factory=dict)
    """Extra options for the LLMClient (api_base, retries, ...)."""
    observation: Literal["text", "image", "text+image"] = "text"
    """What the model is shown: text (the paper), image (the scene's picture with the instructions and
    candidates, no state description) or text+image (the paper's prompt plus the picture)."""
    image_size: ImageSize = IMAGE_SIZE
    """Width and height of the picture (pixels, 16..4096) when the observation includes it."""
    choice: choice_score.ChoiceMode = "generate"
    """generate: sample and parse an answer (the paper); score: choose from the candidate numbers' probabilities."""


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
        self._imager: Any = None
        self._images_checked = False

    @property
    def client(self) -> Any:
        """The LLMClient (built on first use, so constructing the policy needs no backend).

        With an image observation, a model that takes no images fails here, in one line."""
        if self._client is None:
            from llmscaffold.backends import LLMClient

            self._client = LLMClient(self.config.model, cache=self._cache, **self.config.client_options)
            if self.config.choice == "score":  # a model that cannot score: one line, before any step
                self._client.check_score()
        if self.config.observation != "text" and not self._images_checked:
            check = getattr(self._client, "check_images", None)
            if callable(check):
                check()
            self._images_checked = True
        return self._client

    def _image(self, obs: Observation) -> Any:
        """The picture of the observed state (None for a text observation); rendered once per state."""
        if self.config.observation == "text":
            return None
        if self._imager is None:
            from llmscaffold.core.observation import SceneImager

            self._imager = SceneImager(self.config.image_size)
        return self._imager.image(obs.state)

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

    def offer(self, obs: Observation) -> tuple[list[int] | None, list[Action]]:
        """The object order and the candidates the first prompt for obs shows (drawn as choose draws them)."""
        rng = np.random.default_rng(obs.seed)
        order = self._object_order(rng, len(obs.state.objects))
        return order, self._candidates(rng, obs)

    def asks_new_sets(self) -> bool:
        """Whether answers may ask for a different set (the option, else the variant)."""
        if self.config.new_set is not None:
            return self.config.new_set
        return prompts.invites_new_set(self.config.variant)

    def choose(self, obs: Observation) -> Decision:
        """Ask, parse, re-ask on failure or draw a new set on request; the Decision records every attempt."""
        t0 = time.perf_counter()
        cfg = self.config
        rng = np.random.default_rng(obs.seed)
        structured, new_set = self.structured(), self.asks_new_sets()
        objects = obs.state.objects
        relations = _relations(obs.state)
        order = self._object_order(rng, len(objects))
        candidates = self._candidates(rng, obs)
        if cfg.choice == "score":
            return self._scored(obs, rng, candidates, order, relations, structured, t0)
        image = self._image(obs)  # of the state the prompt describes, before any model is asked
        seen = {"observation": cfg.observation, "image": image.ref() if image is not None else None}
        calls: list[ModelCall] = []
        failures: list[ParseFailure] = []
        asked: list[NewSetRequest] = []
        msgs: list[dict[str, Any]] = []
        text, attempt = "", 0
        while len(failures) <= cfg.max_reasks:
            attempt += 1
            msgs = prompts.messages(obs.state, obs.history, candidates, cfg.variant, cfg.notes,
                                    object_order=order, relations=relations, variants=self.variants,
                                    structured=structured, new_set=new_set, observation=cfg.observation,
                                    image=image.png if image is not None else None)
            # a repeated prompt needs a new sample index, or the response cache repeats the answer
            repeat = sum(1 for f in [*failures, *asked] if f.candidates == candidates)
            completion = self.client.complete(
                msgs, temperature=cfg.temperature, max_tokens=cfg.max_tokens,
                sample_index=cfg.sample_index + repeat,
                json_schema=choice_schema(len(candidates), new_set) if structured else None,
            )
            calls.append(_model_call(completion))
            _raise_if_failed(completion)
            text = completion.text
            sentences = [a.sentence(objects) for a in candidates]
            try:
                answer = parse_answer(text, len(candidates), sentences, structured=structured, new_set=new_set)
            except ParseError as exc:
                reason = str(exc)
                if getattr(completion, "finish_reason", None) == "length":
                    reason += f" (the answer was cut at max_tokens={cfg.max_tokens})"
                answer = None
            if isinstance(answer, NewSet):
                granted = sum(1 for a in asked if a.granted) < cfg.max_new_sets
                asked.append(NewSetRequest(attempt=attempt, raw_response=text, phrase=answer.phrase,
                                           candidates=list(candidates), granted=granted))
                if granted:
                    candidates = self._candidates(rng, obs)
                    order = self._fresh_order(rng, len(objects), order)
                    continue
                reason = f"asks for another set after the {cfg.max_new_sets} new sets allowed per step"
                # a JSON answer beyond the limit still names a number: take it, or a model that always
                # sets new_set (SmolLM2 under the grammar does) would spend every re-ask of the step
                answer = _number_anyway(text, candidates, sentences, structured)
            if answer is None:
                failures.append(ParseFailure(attempt=attempt, raw_response=text, parse_error=reason,
                                             candidates=list(candidates)))
                if len(failures) <= cfg.max_reasks:
                    fresh = cfg.reask == "fresh" or (cfg.reask == "same_then_fresh" and len(failures) > 1)
                    if fresh:
                        candidates = self._candidates(rng, obs)
                        order = self._fresh_order(rng, len(objects), order)
                continue
            return Decision(action=candidates[answer.index - 1], candidates=list(candidates),
                            messages=by_hash(msgs), raw_response=text, choice=answer, attempts=attempt, calls=calls,
                            policy_s=time.perf_counter() - t0, failures=failures, new_sets=asked, **seen)
        action, fallback = None, None
        last = failures[-1].candidates
        if cfg.fallback == "random":
            action, fallback = last[int(rng.integers(len(last)))], "random"
        return Decision(action=action, candidates=list(last), messages=by_hash(msgs), raw_response=text,
                        parse_error=failures[-1].parse_error, attempts=attempt, calls=calls,
                        policy_s=time.perf_counter() - t0, failures=failures, fallback=fallback, new_sets=asked,
                        **seen)

    def weigh(self, obs: Observation, candidates: list[Action]) -> list[float] | None:
        """Per-candidate weights multiplied into the model's distribution (None: none; SayCan's hook)."""
        return None

    def _scored(self, obs: Observation, rng: np.random.Generator, candidates: list[Action], order: list[int] | None,
                relations: list[Any], structured: bool, t0: float) -> Decision:
        """The choice read from the model's probabilities of the candidate numbers (score mode)."""
        cfg = self.config
        image = self._image(obs)
        msgs = prompts.messages(obs.state, obs.history, candidates, cfg.variant, cfg.notes, object_order=order,
                                relations=relations, variants=self.variants, structured=structured,
                                observation=cfg.observation, image=image.png if image is not None else None)
        prefix = choice_score.answer_prefix(structured)
        scores = self.client.score(msgs, len(candidates), prefix)
        _raise_if_failed(scores)
        weights = self.weigh(obs, candidates)
        dist = choice_score.normalised(scores.probs)
        if weights is not None:
            dist = choice_score.normalised([p * w for p, w in zip(dist, weights)])
        chosen = choice_score.pick(dist, cfg.temperature, rng)
        record = choice_score.distribution(scores.probs, chosen, prefix, cfg.temperature > 0, weights)
        call = ModelCall(**scores.model_dump(include=set(ModelCall.model_fields)))
        return Decision(action=candidates[chosen - 1], candidates=list(candidates), messages=by_hash(msgs),
                        raw_response=f"{prefix}{chosen}", choice=Choice(index=chosen), calls=[call],
                        policy_s=time.perf_counter() - t0, scores=record, observation=cfg.observation,
                        image=image.ref() if image is not None else None)

    def _fresh_order(self, rng: np.random.Generator, n: int, order: list[int] | None) -> list[int] | None:
        return self._object_order(rng, n) if self.config.object_order == "shuffled" else order


def by_hash(messages: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The messages as recorded: each image named by its sha256, never its base64."""
    from llmscaffold.backends.images import by_hash as refs

    return refs(messages)


def _number_anyway(text: str, candidates: list[Action], sentences: list[str], structured: bool) -> Any:
    """The choice in an answer read as if asking were not allowed (JSON only), else None."""
    if not structured:
        return None
    try:
        return parse_answer(text, len(candidates), sentences, structured=True)
    except ParseError:
        return None


def _relations(state: Any) -> list[Any]:
    from llmscaffold.symbolic import relations

    return relations(state)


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
