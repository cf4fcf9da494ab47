"""Deterministic fake backends shipped with the package: scripted, echo and failing."""

from __future__ import annotations

import json
import threading
from collections import deque
from typing import Any, Callable, Iterable

from llmscaffold.backends.images import decode_data_uri, image_ref, png_info, text_of
from llmscaffold.backends.types import BackendError, Completion, TransientBackendError

ScriptItem = str | BaseException | Callable[[list[dict[str, Any]], dict[str, Any]], str]


def _words(messages: list[dict[str, Any]]) -> int:
    return sum(len(text_of(m.get("content", "")).split()) for m in messages)


def _last_user_message(messages: list[dict[str, Any]]) -> dict[str, Any]:
    for m in reversed(messages):
        if m.get("role") == "user":
            return m
    return messages[-1] if messages else {}


def _last_user(messages: list[dict[str, Any]]) -> str:
    return text_of(_last_user_message(messages).get("content", ""))


def _image_lines(content: Any) -> list[str]:
    """'[image sha256:<hex> WxH]' for each PNG image part of a content (what the echo fake says it saw)."""
    out = []
    for p in content if isinstance(content, list) else ():
        if isinstance(p, dict) and p.get("type") == "image_url":
            try:
                info = png_info(decode_data_uri(p["image_url"]["url"]))
            except ValueError:  # not a PNG (a JPEG, an http address): named by its reference
                out.append(f"[image {image_ref(p['image_url']['url'])}]")
                continue
            out.append(f"[image sha256:{info.sha256} {info.width}x{info.height}]")
    return out


class ScriptedBackend:
    """Replies from a queue: strings are answers, exceptions are raised, callables are called."""

    prefers_structured = False

    def __init__(self, replies: Iterable[ScriptItem] = (), model: str = "scripted",
                 prefers_structured: bool = False, cycle: bool = False, accepts_images: bool = True) -> None:
        self.model = model
        """The name reported on completions."""
        self.prefers_structured = prefers_structured
        self.accepts_images = bool(accepts_images)
        """Take image parts (False: a text-only model, for the refusal's tests)."""
        self.cycle = cycle
        """Put each reply back at the end of the queue after use (never runs out)."""
        self.calls: list[tuple[list[dict[str, Any]], dict[str, Any]]] = []
        """Every (messages, params) received, in order."""
        self._queue: deque[ScriptItem] = deque(replies)
        self._lock = threading.Lock()

    def enqueue(self, *replies: ScriptItem) -> None:
        """Add replies to the end of the queue."""
        with self._lock:
            self._queue.extend(replies)

    def complete(self, messages: list[dict[str, Any]], params: dict[str, Any]) -> Completion:
        """Pop the next scripted item and answer with it."""
        with self._lock:
            self.calls.append((messages, dict(params)))
            if not self._queue:
                raise BackendError(
                    f"model {self.model!r}: the scripted backend ran out of replies after "
                    f"{len(self.calls) - 1} calls; enqueue more or pass replies=[...]",
                    model=self.model,
                )
            item = self._queue.popleft()
            if self.cycle:
                self._queue.append(item)
        if isinstance(item, BaseException):
            raise item
        text = item(messages, params) if callable(item) else str(item)
        return Completion(text=text, model=self.model, prompt_tokens=_words(messages),
                          completion_tokens=len(text.split()), finish_reason="stop")


class EchoBackend:
    """Answers with the last user message (as JSON {"echo": ...} when a schema is asked); each image
    it was sent is echoed as a line '[image sha256:<hex> WxH]' after the text."""

    prefers_structured = False

    def __init__(self, model: str = "echo", accepts_images: bool = True) -> None:
        self.model = model
        self.accepts_images = bool(accepts_images)
        """Take image parts (False: a text-only model)."""

    def complete(self, messages: list[dict[str, Any]], params: dict[str, Any]) -> Completion:
        """Echo the last user message (its text, then a line per image)."""
        content = _last_user_message(messages).get("content", "")
        text = "\n".join([text_of(content), *_image_lines(content)])
        if params.get("json_schema") is not None:
            text = json.dumps({"echo": text})
        return Completion(text=text, model=self.model, prompt_tokens=_words(messages),
                          completion_tokens=len(text.split()), finish_reason="stop")


_KINDS = ("rate_limit", "timeout", "server", "connection", "garbage", "auth")


class FailingBackend:
    """Fails on purpose, for fault tests: the first `times` calls (or all) fail with `kind`.

    rate_limit, timeout, server and connection are transient (the client retries them);
    garbage and auth are not. After `times` failures it answers `reply`.
    """

    prefers_structured = False

    def __init__(self, kind: str = "server", times: int | None = None,
                 reply: str = "Selected action is : 1", model: str = "failing") -> None:
        if kind not in _KINDS:
            raise BackendError(f"failing backend: unknown kind {kind!r}; use one of {', '.join(_KINDS)}", model=model)
        self.kind = kind
        """Which fault to inject."""
        self.times = times
        """How many calls fail before it answers (None: every call fails)."""
        self.reply = reply
        """The answer once the failures are used up."""
        self.model = model
        self.calls = 0
        """Calls received so far."""
        self._lock = threading.Lock()

    def complete(self, messages: list[dict[str, Any]], params: dict[str, Any]) -> Completion:
        """Fail as configured, or answer once the failures are used up."""
        with self._lock:
            self.calls += 1
            failing = self.times is None or self.calls <= self.times
        if not failing:
            return Completion(text=self.reply, model=self.model, prompt_tokens=_words(messages),
                              completion_tokens=len(self.reply.split()), finish_reason="stop")
        if self.kind == "garbage":
            raise BackendError(f"model {self.model!r} answered garbage (injected fault)", model=self.model)
        if self.kind == "auth":
            raise BackendError(f"model {self.model!r} refused the credentials (injected fault)", model=self.model)
        raise TransientBackendError(f"injected {self.kind} fault", kind=self.kind)


class RowOnlyCache:
    """A response cache with only get and put (no batch methods), in memory: it makes
    LLMClient take its request-by-request path, for tests that compare it with batching."""

    def __init__(self) -> None:
        from llmscaffold.backends.cache import MemoryCache

        self.inner = MemoryCache()

    def get(self, *args: Any) -> Any:
        """Look an answer up, as MemoryCache.get."""
        return self.inner.get(*args)

    def put(self, *args: Any) -> None:
        """Store an answer, as MemoryCache.put."""
        self.inner.put(*args)
