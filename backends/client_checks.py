"""What LLMClient checks and guards: messages, options, answer size, and a breaker for failure storms."""

from __future__ import annotations

import logging
import re
import threading
from typing import Any

from llmscaffold.backends.images import part_problem
from llmscaffold.backends.scrub import check_api_base, redact_url, register_secret, reveal_url, scrub
from llmscaffold.backends.types import BackendError, Completion

log = logging.getLogger("llmscaffold.backends")

_ROLES = {"system", "user", "assistant"}

MAX_ANSWER_CHARS = 1_000_000
"""The longest answer kept, in characters (about 1 MB); a longer one is cut there, finish_reason 'truncated'."""


REPEATS_TO_STOP = 3
"""After the same failure this many calls in a row, a client asks no more (a storm of identical failures)."""
IMAGES_HINT = ("the server may not take images (llama.cpp's server, for one, does not): use --observation text, "
               "or a vision model")


class Breaker:
    """Counts one client's calls failing in a row with the same error; trips after REPEATS_TO_STOP."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._last: str | None = None
        self._count = 0

    def tripped(self) -> str | None:
        """The message to fail with when tripped (the repeated error, how often), else None."""
        with self._lock:
            if self._count < REPEATS_TO_STOP:
                return None
            return f"stopped asking after the same error {self._count} times in a row: {self._last}"

    def failed(self, error: str) -> None:
        """One call failed (all its retries spent) with this error."""
        key = _GAVE_UP.sub("", error)
        with self._lock:
            self._count = self._count + 1 if key == self._last else 1
            self._last = key

    def succeeded(self) -> None:
        """One call succeeded: the streak ends."""
        with self._lock:
            self._last, self._count = None, 0


_GAVE_UP = re.compile(r" \(gave up after \d+ tries\)")


def with_hint(message: str, images: bool) -> str:
    """message, plus the likely cause when a request with pictures failed on the server's side."""
    if images and "server error" in message and IMAGES_HINT not in message:
        return f"{message}; {IMAGES_HINT}"
    return message


def cap_answer(c: Completion) -> Completion:
    """c with its text cut at MAX_ANSWER_CHARS and marked truncated (c itself when it fits)."""
    if len(c.text) <= MAX_ANSWER_CHARS:
        return c
    # a server that ignores max_tokens must not fill the memory, the store and every page showing answers
    log.warning("model %s: its answer of %d characters was cut at %d (recorded as finish_reason 'truncated')",
                c.model, len(c.text), MAX_ANSWER_CHARS)
    return c.model_copy(update={"text": c.text[:MAX_ANSWER_CHARS], "finish_reason": "truncated"})


def scrub_completion(c: Completion) -> Completion:
    """c with every credential scrubbed from its text, error and retry errors (c itself if none)."""
    text, error = scrub(c.text), scrub(c.error)
    retried = [scrub(e) for e in c.retry_errors]
    if text is c.text and error is c.error and all(a is b for a, b in zip(retried, c.retry_errors)):
        return c
    return c.model_copy(update={"text": text, "error": error, "retry_errors": retried})


def client_options(model: str, options: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(what the backend is built with, what may be stored) of a client's options."""
    # (what the backend is built with, what may be stored): the real api_base goes to the
    # backend only; its redacted form (user-info password masked) is what keys and rows see.
    real, public = dict(options), dict(options)
    for name in ("api_key", "key", "token"):
        register_secret(options.get(name))
    if "api_base" in options:
        try:
            given = check_api_base(options["api_base"], f"model {model!r}: api_base")
            real["api_base"] = reveal_url(given)
        except BackendError as exc:
            raise BackendError(str(exc), model=model) from None
        public["api_base"] = redact_url(real["api_base"])
    return real, public


def check_messages(model: str, messages: Any, copy: bool = True) -> list[dict[str, Any]]:
    """The messages (copied unless copy=False) if they are a valid chat, else BackendError."""
    if not isinstance(messages, list) or not messages:
        raise BackendError(f"model {model!r}: messages must be a non-empty list of "
                           '{"role": ..., "content": ...} dicts', model=model)
    for i, m in enumerate(messages):
        if not isinstance(m, dict) or m.get("role") not in _ROLES or not isinstance(m.get("content"), (str, list)):
            raise BackendError(f"model {model!r}: message {i} must be a dict with role in "
                               f"{sorted(_ROLES)} and string content (or content parts), got {m!r:.80}", model=model)
        if isinstance(m["content"], list):  # OpenAI content parts: text and image_url
            problem = next((why for why in map(part_problem, m["content"]) if why), None)
            if problem or not m["content"]:
                raise BackendError(f"model {model!r}: message {i}: {problem or 'its content list is empty'}",
                                   model=model)
    return [dict(m) for m in messages] if copy else messages
