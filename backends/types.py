"""The backend contract: Completion, the one-method Backend protocol, requests and errors."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

from pydantic import BaseModel, ConfigDict, Field

from llmscaffold.core.records import ModelCall
from llmscaffold.core.types import UserError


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
