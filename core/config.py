"""ExperimentConfig: everything that defines a run of exploration sessions."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from llmscaffold.core.types import (
    DEFAULT_DISPLACEMENT, POSITIONS, ObjectSpec, Position, UserError, WorldConfig, make_objects,
    parse_object_counts,
)

Mode = Literal["arm", "kinematic", "symbolic"]
CandidateMode = Literal["paper", "unique", "no_noop", "all"]


class ExperimentConfig(BaseModel):
    """A run: objects, action space, session shape, seed, policy and execution fidelity."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = "adhoc"
    """A preset name (exp1 ...) or a label for an ad-hoc run."""
    objects: tuple[ObjectSpec, ...] = Field(default_factory=lambda: make_objects(["cube"] * 5))
    """Objects on the table; also accepts text such as '4 cubes + 1 sphere'."""
    positions: tuple[Position, ...] = ("top", "next")
    """Placement positions the action space allows."""
    position_weights: dict[str, float] | None = None
    """Relative sampling weight per position, e.g. {"top": 2, "next": 1}; None: top 2 : next 1
    for the paper's two positions, equal weights otherwise (core.candidates.default_weights)."""
    steps: int = Field(10, ge=1, le=1000)
    """Interactions per session."""
    sessions: int = Field(40, ge=1, le=100_000)
    """Sessions in the run."""
    seed: int = Field(0, ge=0)
    """Run seed; session and step seeds derive from it."""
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
    temperature: float = Field(0.0, ge=0.0, le=2.0)
    """Sampling temperature for the model."""
    max_tokens: int = Field(512, ge=1, le=32_768)
    """Completion token limit per model call."""
    displacement: float = Field(DEFAULT_DISPLACEMENT, gt=0.0, le=0.5)
    """Offset of next/front placements, metres."""
    policy_options: dict[str, Any] = Field(default_factory=dict)
    """Extra keyword options passed to make_policy (e.g. actions for scripted, max_attempts)."""
    workers: int = Field(1, ge=1, le=256)
    """Worker processes (does not change results, nor the run's identity)."""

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
        if isinstance(v, str):
            v = [p.strip() for p in v.split(",") if p.strip()]
        return v

    @field_validator("position_weights", mode="before")
    @classmethod
    def _weights_text(cls, v: Any) -> Any:
        return parse_position_weights(v) if isinstance(v, str) else v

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

    @model_validator(mode="after")
    def _consistent(self) -> "ExperimentConfig":
        if not self.positions:
            raise ValueError("positions: give at least one of top, next, front")
        if len(set(self.positions)) != len(self.positions):
            raise ValueError(f"positions: {list(self.positions)} repeats a position")
        if len(self.objects) < 2:
            raise ValueError("objects: need at least two objects")
        if self.position_weights is not None:
            extra = sorted(set(self.position_weights) - set(self.positions))
            if extra:
                raise ValueError(f"position_weights: {extra} not among positions {list(self.positions)}")
            bad = {k: w for k, w in self.position_weights.items() if not (w >= 0 and w < float("inf"))}
            if bad or sum(self.position_weights.get(p, 0.0) for p in self.positions) <= 0:
                raise ValueError("position_weights: weights must be finite, >= 0, and not all zero")
        WorldConfig(objects=self.objects, displacement=self.displacement)  # colours unique, >= 2 objects
        return self

    def weights(self) -> dict[str, float]:
        """The sampling weight of every allowed position (missing ones 0; None: the sampler's default)."""
        if self.position_weights is None:
            from llmscaffold.core.candidates import default_weights

            return default_weights(self.positions)
        return {p: float(self.position_weights.get(p, 0.0)) for p in self.positions}

    def world_config(self) -> WorldConfig:
        """The physics world's config for this experiment."""
        return WorldConfig(objects=self.objects, displacement=self.displacement)

    def objects_text(self) -> str:
        """'4 cubes + 1 sphere'."""
        counts: dict[str, int] = {}
        for o in self.objects:
            counts[o.shape] = counts.get(o.shape, 0) + 1
        return " + ".join(f"{n} {s}{'s' if n != 1 else ''}" for s, n in counts.items())


def _jsonable(v: Any) -> Any:
    if isinstance(v, BaseModel):  # e.g. Action objects in a scripted policy's list
        return v.model_dump(mode="json")
    raise TypeError(f"{type(v).__name__} is not JSON-serialisable")


def parse_position_weights(text: str) -> dict[str, float]:
    """'top=2,next=1' -> {"top": 2.0, "next": 1.0}; UserError on anything else."""
    out: dict[str, float] = {}
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        name, sep, value = part.partition("=")
        name = name.strip()
        if not sep or name not in POSITIONS:
            raise UserError(
                f"cannot read position weights {text!r}: write e.g. 'top=2,next=1' "
                f"(positions: {', '.join(POSITIONS)})"
            )
        try:
            out[name] = float(value)
        except ValueError:
            raise UserError(f"position weight for {name!r} must be a number, got {value.strip()!r}") from None
    if not out:
        raise UserError(f"cannot read position weights {text!r}: write e.g. 'top=2,next=1'")
    return out


def make_config(base: ExperimentConfig | None = None, **overrides: Any) -> ExperimentConfig:
    """A validated config from a base (or the defaults) and overrides; UserError on bad values."""
    data = base.model_dump() if base is not None else {}
    data.update({k: v for k, v in overrides.items() if v is not None})
    try:
        return ExperimentConfig.model_validate(data)
    except ValidationError as exc:
        raise UserError(f"invalid experiment config: {_first_error(exc)}") from None


def load_config(data: Any, source: str = "config") -> ExperimentConfig:
    """Parse a stored or user-written config dict; UserError naming the first problem."""
    try:
        return ExperimentConfig.model_validate(data)
    except ValidationError as exc:
        raise UserError(f"invalid {source}: {_first_error(exc)}") from None


def _first_error(exc: ValidationError) -> str:
    err = exc.errors()[0]
    loc = ".".join(str(p) for p in err.get("loc", ()))
    msg = str(err.get("msg", "")).removeprefix("Value error, ")
    return f"{loc}: {msg}" if loc else msg
