"""ExperimentConfig: everything that defines a run of exploration sessions."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from llmscaffold.core.base.shapes import parse_object_counts
from llmscaffold.core.base.types import (
    DEFAULT_DISPLACEMENT, DEFAULT_PHYSICS, SHAPE_NOUN, SHAPE_PLURAL, ObjectSpec, PhysicsName, Position, Record,
    UserError, WorldConfig, make_objects, short_error,
)

MAX_SEED = 2**63 - 1
"""The largest run seed: a signed 64-bit integer, as SQLite stores it."""
MAX_NAME = 200
"""The longest run name a user may give (run ids and file names derive from it)."""

Mode = Literal["arm", "kinematic", "symbolic"]
CandidateMode = Literal["paper", "unique", "no_noop", "all"]
ObjectOrder = Literal["random", "fixed"]

RELEASED_MAX_REASKS = 20
"""The released code re-asks up to 20 times when no number can be read (REFERENCE.md)."""
LEGACY = {"max_reasks": 3, "object_order": "fixed", "physics": "tuned-0.6"}
"""What runs recorded before these fields existed did: 3 re-asks, objects in the given order, the
project's earlier friction 0.6 (physics/constants.py)."""


class ExperimentConfig(Record):
    """A run: objects, action space, session shape, seed, policy and execution fidelity."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = "adhoc"
    """A preset name (exp1 ...) or a label for an ad-hoc run."""
    objects: tuple[ObjectSpec, ...] = Field(default_factory=lambda: make_objects(["cube"] * 5))
    """Objects on the table; also accepts text such as '4 cubes + 1 sphere'."""
    positions: tuple[Position, ...] = ("top", "next")
    """Placement positions the action space allows."""
    position_weights: dict[str, float] | None = None
    """Relative sampling weight per position, e.g. {"top": 2, "next": 1}: a weight > 0 for every
    allowed position (core.candidates.check_weights); None: top 2 : next 1 for the paper's two
    positions, equal weights otherwise (core.candidates.default_weights)."""
    steps: int = Field(10, ge=1, le=1000)
    """Interactions per session."""
    sessions: int = Field(40, ge=1, le=100_000)
    """Sessions in the run."""
    seed: int = Field(0, ge=0, le=MAX_SEED)
    """Run seed (0 to 2^63 - 1, what the store's integers hold); session and step seeds derive from it."""
    policy: str = "llm"
    """Policy name: llm, random, oracle, scripted (or a registered one)."""
    model: str = "local/smollm2"
    """Model name for the llm policy (any backend name)."""
    variant: str = "interesting"
    """System prompt variant: interesting, novel, tower (or a user file's)."""
    notes: tuple[str, ...] = ()
    """Notes appended to the system prompt."""
    mode: Mode = "kinematic"
    """Execution fidelity: arm, kinematic or symbolic."""
    candidates: int = Field(10, ge=1, le=1000)
    """Candidate actions offered per step (k)."""
    candidate_mode: CandidateMode = "paper"
    """paper (k with replacement), unique, no_noop or all."""
    temperature: float = Field(0.0, ge=0.0, le=2.0, allow_inf_nan=False)
    """Sampling temperature for the model."""
    max_tokens: int = Field(512, ge=1, le=32_768)
    """Completion token limit per model call."""
    displacement: float = Field(DEFAULT_DISPLACEMENT, gt=0.0, le=0.5, allow_inf_nan=False)
    """Offset of next/front placements, metres."""
    max_reasks: int = Field(RELEASED_MAX_REASKS, ge=0, le=100)
    """Re-asks of the llm policy after an answer selects nothing (the released code: 20); every
    attempt is recorded, and a step whose answers all failed ends with no action."""
    object_order: ObjectOrder = "random"
    """random: each session draws which object gets which index (and so colour) from its seed, as
    the authors' init_objects puts the sphere at a random index; fixed: the order given."""
    physics: PhysicsName = DEFAULT_PHYSICS
    """Physics constants by name (physics/constants.py): authors, the authors' BlocksWorld_v4 gravity and
    friction (default); tuned-0.6, this project's earlier ones (lateral friction 0.6, gravity 9.81)."""
    policy_options: dict[str, Any] = Field(default_factory=dict)
    """Extra keyword options passed to make_policy (e.g. actions for scripted, max_attempts); never
    credentials (api_key, token, headers...): the config is stored, so those are refused."""

    @model_validator(mode="before")
    @classmethod
    def _legacy_fields(cls, v: Any) -> Any:
        # Runs stored before `workers` left the config carry it: it never changed what a run
        # computes (run_experiment takes workers), so it is read and dropped. User-facing entry
        # points (make_config, --config files) refuse it instead (see refuse_workers).
        if isinstance(v, dict) and "workers" in v:
            v = {k: x for k, x in v.items() if k != "workers"}
        # A stored config is a whole dump: one with every field of its time but these ran with
        # the old behaviour, which a resume must keep (a user's partial config gets the defaults).
        if isinstance(v, dict) and _STORED_MARKERS <= v.keys():
            v = {**{k: x for k, x in LEGACY.items() if k not in v}, **v}
        return v

    @field_validator("seed", mode="before")
    @classmethod
    def _seed_range(cls, v: Any) -> Any:
        if isinstance(v, int) and not isinstance(v, bool) and not 0 <= v <= MAX_SEED:
            raise ValueError(f"must be between 0 and 2^63 - 1 ({MAX_SEED}), got {v if abs(v) < 10**30 else 'more'}")
        return v

    @field_validator("objects", mode="before")
    @classmethod
    def _objects_text(cls, v: Any) -> Any:
        if isinstance(v, str):
            return parse_object_counts(v)
        if isinstance(v, (list, tuple)) and v and all(isinstance(s, str) for s in v):
            return make_objects(list(v))
        return v

    @field_validator("positions", mode="before")
    @classmethod
    def _positions_text(cls, v: Any) -> Any:
        return _positions(v) if isinstance(v, str) else v

    @field_validator("position_weights", mode="before")
    @classmethod
    def _weights_text(cls, v: Any) -> Any:
        if isinstance(v, str):
            from llmscaffold.core.candidates import parse_weights

            return parse_weights(v)
        return v

    @field_validator("notes", mode="before")
    @classmethod
    def _notes_text(cls, v: Any) -> Any:
        return (v,) if isinstance(v, str) else v

    @field_validator("policy_options")
    @classmethod
    def _json_options(cls, v: dict[str, Any]) -> dict[str, Any]:
        import json

        try:  # a run records its config as JSON; anything else could not be resumed or audited
            return json.loads(json.dumps(v, default=_jsonable))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"policy options must be JSON values: {exc}") from None

    @field_validator("policy_options", mode="after")
    @classmethod
    def _redacted_server(cls, v: dict[str, Any]) -> dict[str, Any]:
        # runs.config is stored and printed: a password in --api-base's user-info stays in this
        # process's memory (the client gets it back there), the config holds user:***@host
        client = v.get("client_options")
        if isinstance(client, dict) and isinstance(client.get("api_base"), str):
            from llmscaffold.backends.scrub import redact_url

            redacted = redact_url(client["api_base"])
            if redacted != client["api_base"]:
                v = {**v, "client_options": {**client, "api_base": redacted}}
        return v

    @field_validator("policy_options", mode="after")
    @classmethod
    def _no_secrets(cls, v: dict[str, Any]) -> dict[str, Any]:
        # runs.config is stored verbatim and exported: a credential here would be written to disk
        where = _secret_key(v) if v else None
        if where is not None:
            raise ValueError(
                f"{where!r} looks like a credential, and the config is recorded in the run store; "
                "set the provider's environment variable instead (e.g. OPENAI_API_KEY, ANTHROPIC_API_KEY)"
            )
        return v

    @model_validator(mode="after")
    def _consistent(self) -> "ExperimentConfig":
        if not self.positions:
            raise ValueError("positions: give at least one of top, next, front")
        if len(set(self.positions)) != len(self.positions):
            raise ValueError(f"positions: {list(self.positions)} repeats a position")
        if len(self.objects) < 2:
            raise ValueError("objects: need at least two objects")
        if self.position_weights is not None:
            from llmscaffold.core.candidates import check_weights

            check_weights(self.positions, self.position_weights)  # the one rule, shared with describe
        WorldConfig(objects=self.objects, displacement=self.displacement)  # colours unique, >= 2 objects
        return self

    def weights(self) -> dict[str, float]:
        """The sampling weight of every allowed position (None given: the sampler's defaults)."""
        from llmscaffold.core.candidates import check_weights, default_weights

        if self.position_weights is None:
            return default_weights(self.positions)
        return check_weights(self.positions, self.position_weights)

    def world_config(self) -> WorldConfig:
        """The physics world's config for this experiment."""
        return WorldConfig(objects=self.objects, displacement=self.displacement, object_order=self.object_order,
                           physics=self.physics)

    def objects_text(self) -> str:
        """'4 cubes + 1 sphere'."""
        counts: dict[str, int] = {}
        for o in self.objects:
            counts[o.shape] = counts.get(o.shape, 0) + 1
        return " + ".join(f"{n} {SHAPE_PLURAL[s] if n != 1 else SHAPE_NOUN[s]}" for s, n in counts.items())


# fields every stored config since the first release holds (a user rarely writes them all)
_STORED_MARKERS = frozenset({"name", "objects", "positions", "position_weights", "steps", "sessions", "seed",
                             "policy", "model", "variant", "notes", "mode", "candidates", "candidate_mode",
                             "temperature", "max_tokens", "displacement", "policy_options"})


def _secret_key(v: Any, path: str = "") -> str | None:
    """The dotted path of the first credential-like key in nested options, or None."""
    # the backends' word-wise rule (api_key, extra_headers, azure_ad_token; not max_tokens)
    from llmscaffold.backends.cache import is_secret

    if isinstance(v, dict):
        for k, x in v.items():
            here = f"{path}.{k}" if path else str(k)
            if is_secret(str(k)):
                return here
            found = _secret_key(x, here)
            if found is not None:
                return found
    elif isinstance(v, list):
        for i, x in enumerate(v):
            found = _secret_key(x, f"{path}[{i}]")
            if found is not None:
                return found
    return None


def _jsonable(v: Any) -> Any:
    if isinstance(v, BaseModel):  # e.g. Action objects in a scripted policy's list
        return v.model_dump(mode="json")
    raise TypeError(f"{type(v).__name__} is not JSON-serialisable")


def make_config(base: ExperimentConfig | None = None, **overrides: Any) -> ExperimentConfig:
    """A validated config from a base (or the defaults) and overrides; UserError on bad values.

    Overrides of None are not given. New positions without new position_weights drop the
    base's weights for the defaults of the new positions (default_weights): the base's were
    chosen for its positions, and kept they would leave a new position at weight 0 or name
    one no longer allowed.
    """
    refuse_workers(overrides, "make_config")
    data = base.model_dump() if base is not None else {}
    given = {k: v for k, v in overrides.items() if v is not None}
    check_user_fields(given)
    new_positions = "positions" in given and (base is None or _positions(given["positions"]) != base.positions)
    if new_positions and "position_weights" not in given:
        data["position_weights"] = None
    data.update(given)
    try:
        return ExperimentConfig.model_validate(data)
    except ValidationError as exc:
        raise UserError(f"invalid experiment config: {short_error(exc)}") from None


def check_user_fields(data: dict[str, Any]) -> None:
    """UserError for user-given values that stored runs may hold but new runs may not (one line each).

    A name is non-empty, at most MAX_NAME characters, one line, and does not begin with '-' (a run
    id begins with it, and argparse reads '-...' as a flag); an api_base is an http(s) URL.
    """
    name = data.get("name")
    if name is not None:
        if not isinstance(name, str) or not name.strip():
            raise UserError("the run name is empty: give --name a label such as 'exp3-gpt4', or leave it out")
        if name.lstrip().startswith("-"):
            raise UserError(f"the run name {name[:40]!r} begins with '-'; a run id begins with the name, "
                            "and '-...' reads as an option: start it with a letter or digit")
        if len(name) > MAX_NAME:
            raise UserError(f"the run name is {len(name)} characters long; at most {MAX_NAME}")
        if any(ord(c) < 32 or ord(c) == 127 for c in name):
            raise UserError(f"the run name {name[:40]!r} holds control characters (a newline, a tab); "
                            "give a one-line name")
    client = (data.get("policy_options") or {}).get("client_options") if isinstance(
        data.get("policy_options"), dict) else None
    if isinstance(client, dict) and "api_base" in client:
        from llmscaffold.backends.scrub import check_api_base

        check_api_base(client["api_base"], "api_base")


def refuse_workers(data: dict[str, Any], source: str) -> None:
    """UserError if user-given config data names workers (an argument of the run, not the config)."""
    if data.get("workers") is not None:
        raise UserError(f"{source}: workers is not part of an experiment config (it does not change the "
                        "results); give --workers to `llmscaffold run` (run_experiment(workers=...))")


def _positions(v: Any) -> tuple[str, ...]:
    if isinstance(v, str):
        return tuple(p.strip() for p in v.split(",") if p.strip())
    return tuple(v)


def load_config(data: Any, source: str = "config") -> ExperimentConfig:
    """Parse a stored or user-written config dict; UserError naming the first problem."""
    try:
        return ExperimentConfig.model_validate(data)
    except ValidationError as exc:
        raise UserError(f"invalid {source}: {short_error(exc)}") from None

