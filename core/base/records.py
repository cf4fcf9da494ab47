"""Typed records that flow between policies, the session runner, the store and evals."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import ConfigDict, Field

from llmscaffold.core.base.types import Action, Choice, OutcomeStatus, Record, Relation, SceneState


class ModelCall(Record):
    """One call to a model, as recorded in the store (never an API key)."""

    model_config = ConfigDict(extra="forbid")

    model: str
    """Model name as the user gave it (e.g. gpt-3.5-turbo, local/smollm2)."""
    prompt_tokens: int = 0
    """Tokens in the prompt."""
    completion_tokens: int = 0
    """Tokens generated."""
    cost_usd: float = 0.0
    """Cost in US dollars (LiteLLM's completion_cost; 0 for local models)."""
    latency_s: float = 0.0
    """Wall seconds the call took (0 when served from the cache)."""
    cached: bool = False
    """True if served from our response cache."""
    sample_index: int = 0
    """Which of K samples this was (temperature > 0)."""
    error: str | None = None
    """Why the call failed, if it did."""
    attempts: int = 1
    """Tries made (1 + retries after transient faults; 0 for a cache hit)."""
    retry_errors: list[str] = Field(default_factory=list)
    """The fault of each try that was retried, oldest first (a success after two HTTP 500s has two)."""
    finish_reason: str | None = None
    """Why the answer ended: stop, length (hit max_tokens), truncated (cut at the client's size cap), ...
    when known."""
    response_format: str | None = None
    """The response_format type sent for structured output: json_schema, or json_object where the
    server refused json_schema (the schema then went in the prompt); None for free text, the
    embedded model (its grammar) and cache hits."""


class Seen(Record):
    """One transition the robot saw earlier in its run: the scene, what it did, what followed."""

    model_config = ConfigDict(extra="forbid")

    state_before: SceneState
    """The scene before the action."""
    relations_before: list[Relation]
    """Relations of state_before."""
    action: Action
    """The action executed."""
    status: OutcomeStatus
    """How executing it ended."""
    fell: bool = False
    """True if the placed object did not stay where released."""
    state_after: SceneState
    """The settled scene afterwards."""
    relations_after: list[Relation]
    """Relations of state_after."""
    height_before: int = 0
    """Tallest tower before."""
    height_after: int = 0
    """Tallest tower afterwards."""


class Observation(Record):
    """What a policy sees at one step."""

    model_config = ConfigDict(extra="forbid", arbitrary_types_allowed=True)

    state: SceneState
    """The current scene."""
    history: list[Action] = Field(default_factory=list)
    """Actions executed earlier in this session, oldest first."""
    step: int = 0
    """0-based step index within the session."""
    seed: int = 0
    """Seed for this step's randomness (candidates, random choices), derived from the session seed."""
    seen: list[Seen] = Field(default_factory=list)
    """Transitions seen earlier in this run, oldest first: the earlier sessions' steps in session order,
    then this session's. Filled only for a policy whose `learns_from_run` is true (empty otherwise)."""


class ParseFailure(Record):
    """One answer that selected no valid candidate, kept for the audit trail."""

    model_config = ConfigDict(extra="forbid")

    attempt: int
    """1-based attempt number within the step."""
    raw_response: str
    """The model's raw answer."""
    parse_error: str
    """Why it could not be parsed."""
    candidates: list[Action] = Field(default_factory=list)
    """The candidates that attempt offered."""


class NewSetRequest(Record):
    """One answer that asked for a different set of actions instead of choosing."""

    model_config = ConfigDict(extra="forbid")

    attempt: int
    """1-based attempt number within the step."""
    raw_response: str
    """The model's raw answer."""
    phrase: str
    """The words that asked ('new_set: true' for a JSON answer)."""
    candidates: list[Action] = Field(default_factory=list)
    """The candidates the model turned down."""
    granted: bool = True
    """True if fresh candidates were drawn; False beyond max_new_sets (a JSON answer's number is then taken, a free-text request is a re-ask)."""


class ImageRef(Record):
    """A picture sent to a model, as recorded: its content hash and size, never its bytes."""

    model_config = ConfigDict(extra="forbid")

    sha256: str
    """sha256 hex of the PNG bytes (what the response cache keys on)."""
    width: int
    """Width in pixels."""
    height: int
    """Height in pixels."""


class ChoiceDistribution(Record):
    """A choice read from the model's probabilities of the candidate numbers (score mode, SayCan)."""

    model_config = ConfigDict(extra="forbid")

    probs: list[float]
    """P(number i) for i = 1..n as the model gives it (unnormalised; sums to mass)."""
    dist: list[float]
    """probs normalised to sum to 1: the distribution the choice is read from."""
    mass: float
    """The probability the model gives to any candidate number (sum of probs, <= 1)."""
    entropy: float
    """Entropy of dist, in nats."""
    chosen: int
    """The chosen 1-based candidate (argmax, or a seeded draw at temperature > 0)."""
    sampled: bool = False
    """True if chosen was drawn (temperature > 0) rather than the argmax."""
    prefix: str = ""
    """The answer prefix the numbers were scored after."""
    feasibility: list[float] | None = None
    """SayCan only: P_feasible of each candidate (1, or the floor), multiplied into dist to choose."""


class Decision(Record):
    """What a policy chose, and everything needed to audit the choice."""

    model_config = ConfigDict(extra="forbid")

    action: Action | None
    """The chosen action; None if the policy could not choose (e.g. every parse failed)."""
    candidates: list[Action] = Field(default_factory=list)
    """The numbered candidate actions offered (empty for policies that need none)."""
    messages: list[dict[str, Any]] | None = None
    """The prompt messages sent (LLM policy only)."""
    raw_response: str | None = None
    """The model's raw answer (the last one, if it re-asked)."""
    choice: Choice | None = None
    """The parsed choice."""
    parse_error: str | None = None
    """Why the last answer could not be parsed, if it could not."""
    attempts: int = 1
    """How many times the model was asked for this step (re-asks after parse failures)."""
    calls: list[ModelCall] = Field(default_factory=list)
    """Every model call made for this step."""
    policy_s: float = 0.0
    """Wall seconds spent choosing."""
    failures: list[ParseFailure] = Field(default_factory=list)
    """Every answer of this step that could not be parsed, oldest first."""
    fallback: str | None = None
    """How the action was chosen when no answer could be parsed (e.g. 'random'), else None."""
    new_sets: list[NewSetRequest] = Field(default_factory=list)
    """Every request for a different set of actions in this step, oldest first."""
    observation: Literal["text", "image", "text+image"] = "text"
    """What the model was shown: the scene described in text (the paper), its picture, or both."""
    image: ImageRef | None = None
    """The picture of state_before sent with the prompt (messages name it by 'sha256:<hex>'), if any."""
    scores: ChoiceDistribution | None = None
    """The candidate distribution the action was chosen from (score mode and SayCan), else None."""


class StepRecord(Record):
    """One executed step of a session: the full audit trail, as stored."""

    model_config = ConfigDict(extra="forbid")

    run_id: str
    """Id of the run this step belongs to."""
    session_index: int
    """0-based session number within the run."""
    step: int
    """0-based step number within the session."""
    state_before: SceneState
    """Scene before the action."""
    relations_before: list[Relation]
    """Relations derived from state_before."""
    height_before: int
    """Tallest tower before the action."""
    decision: Decision
    """What the policy chose and why."""
    status: OutcomeStatus
    """Outcome status of executing the action."""
    state_after: SceneState
    """Settled scene after the action."""
    relations_after: list[Relation]
    """Relations derived from state_after."""
    height_after: int
    """Tallest tower standing after the action."""
    fell: bool = False
    """True if the placed object did not stay where released."""
    moved: list[int] = Field(default_factory=list)
    """Objects whose pose changed."""
    mode: Literal["arm", "kinematic", "symbolic"] = "kinematic"
    """Execution fidelity used."""
    exec_s: float = 0.0
    """Wall seconds spent executing the action."""


def seen_of(record: StepRecord) -> Seen | None:
    """The transition a step record shows the robot (None for a step where nothing was chosen)."""
    if record.decision.action is None:
        return None
    return Seen(state_before=record.state_before, relations_before=record.relations_before,
                action=record.decision.action, status=record.status, fell=record.fell,
                state_after=record.state_after, relations_after=record.relations_after,
                height_before=record.height_before, height_after=record.height_after)
