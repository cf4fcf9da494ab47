"""The backend contract: Completion, the one-method Backend protocol (and the optional score method),
requests and errors."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

from pydantic import BaseModel, ConfigDict, Field

from llmscaffold.core.base.records import ModelCall
from llmscaffold.core.base.types import UserError


class Completion(ModelCall):
    """One model answer with its accounting: the store's ModelCall fields plus the text."""

    model_config = ConfigDict(extra="forbid")

    text: str
    """The answer text ('' when the call failed)."""

    def to_model_call(self) -> ModelCall:
        """The store's ModelCall record for this completion (no text, never a key)."""
        return ModelCall(**self.model_dump(include=set(ModelCall.model_fields)))


@runtime_checkable
class Backend(Protocol):
    """Something that completes a chat: the one method every backend implements.

    A backend that takes OpenAI image_url parts says so with `accepts_images = True` (absent: text
    only, and the client refuses a picture in one line, naming `text_only_reason` when it is set).
    """

    prefers_structured: bool
    """True if free-text answers do not follow formats and JSON-schema output should be asked."""

    def complete(self, messages: list[dict[str, Any]], params: dict[str, Any]) -> Completion:
        """Answer the messages. params: temperature, max_tokens, json_schema, sample_index, seed.

        Raise TransientBackendError for faults worth retrying (rate limit, timeout, server
        error, connection refused) and BackendError for ones that are not.
        """
        ...


class ScoreOptions(BaseModel):
    """What a score call asks: the probability of each candidate number 1..n after an answer prefix."""

    model_config = ConfigDict(extra="forbid")

    n: int = Field(ge=1, le=999)
    """Candidates numbered 1..n."""
    prefix: str
    """The start of the assistant's answer, right before the number (see core.prompts.answer_prefix)."""


class Scores(ModelCall):
    """A score answer: P(number i) for i in 1..n after the prompt and prefix, with its accounting."""

    model_config = ConfigDict(extra="forbid")

    probs: list[float] = Field(default_factory=list)
    """Unnormalised P(candidate i), i = 1..n, in order; their sum (mass) is at most 1."""

    @property
    def mass(self) -> float:
        """The probability the model gives to any candidate number at all (sum of probs)."""
        return float(sum(self.probs))

    def normalised(self) -> list[float]:
        """probs divided by their mass (uniform if the mass is 0): the distribution over candidates."""
        m = self.mass
        return [p / m for p in self.probs] if m > 0 else [1.0 / len(self.probs)] * len(self.probs)


@runtime_checkable
class ScoringBackend(Protocol):
    """A backend that can also score: its optional second method (LLMClient.score refuses others)."""

    def score(self, messages: list[dict[str, Any]], options: ScoreOptions) -> Scores:
        """P(i) for each candidate number 1..n as the start of the answer after options.prefix.

        Raise BackendError (one line) where this model cannot give probabilities.
        """
        ...


class Request(BaseModel):
    """One completion request for LLMClient.complete_many."""

    model_config = ConfigDict(extra="forbid")

    messages: list[dict[str, Any]]
    """Chat messages: [{"role": "system"|"user"|"assistant", "content": str}, ...]."""
    temperature: float = Field(0.0, ge=0.0, le=2.0, allow_inf_nan=False)
    """Sampling temperature; the paper's default is 0."""
    max_tokens: int = Field(256, ge=1)
    """Cap on generated tokens."""
    sample_index: int = Field(0, ge=0)
    """Which of K samples this request is."""
    json_schema: dict[str, Any] | None = None
    """If given, ask for JSON output following this schema (constrained decoding where supported)."""


class BackendError(UserError):
    """A model cannot be used or did not answer: names the model and what to set or do."""

    def __init__(self, message: str, model: str | None = None, completion: Completion | None = None):
        super().__init__(message)
        self.model = model
        """The model concerned."""
        self.completion = completion
        """The failed call's record (latency, attempts, error), for the store."""


class TransientBackendError(Exception):
    """A fault worth retrying (rate limit, timeout, 5xx, connection refused); kind says which."""

    def __init__(self, message: str, kind: str = "server"):
        super().__init__(message)
        self.kind = kind
        """rate_limit, timeout, server or connection."""
