"""One rate limit per model shared by every caller: requests and tokens per sliding minute.

A provider limits the key, not the process, so the window's state lives in one place: this
process (`local_limiter`), a multiprocessing manager every pool worker reaches
(`shared_limiter`), or an executor's own holder (core's Ray executor wraps `WindowLimits` in
an actor). `RateLimiter` is what LLMClient talks to; it only needs an object with the
`reserve`, `settle` and `throttle` methods of `WindowLimits`. A 429 from the provider halves
the model's limit for a window and pauses its callers; the client records the 429 in the
call's retry errors.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any, Protocol

log = logging.getLogger("llmscaffold.backends")


@dataclass(frozen=True)
class RateLimit:
    """Requests and tokens per window for each model (None: no limit of that kind)."""

    rpm: int | None = None
    """Requests per window per model."""
    tpm: int | None = None
    """Prompt + completion tokens per window per model."""
    window_s: float = 60.0
    """The window (a minute, as providers count)."""

    def __post_init__(self) -> None:
        for name in ("rpm", "tpm"):
            value = getattr(self, name)
            if value is not None and value < 1:
                raise ValueError(f"--{name} must be at least 1, got {value}")


class _Model:
    """One model's window: its requests (in flight or answered), 429 state, counts."""

    def __init__(self) -> None:
        self.calls: dict[int, list] = {}  # ticket -> [time, tokens, answered]
        self.throttles: deque[float] = deque()
        self.paused_until = 0.0
        self.requests = 0
        self.rate_limited = 0


class WindowLimits:
    """The shared state: sliding-window counts per model; every method is thread-safe.

    A request holds its place from its grant until one window after its answer: it has reached
    the provider by then, so however late it left, no window at the provider holds more than
    the limit. One never settled (its worker died) leaves after STUCK_S.
    """

    STUCK_S = 600.0

    def __init__(self, limit: RateLimit, clock: Any = time.monotonic) -> None:
        self.limit = limit
        self._clock = clock
        self._lock = threading.Lock()
        self._models: dict[str, _Model] = {}
        self._next_ticket = 0

    def reserve(self, model: str, tokens: int) -> tuple[float, int]:
        """(0, ticket) when a request of ~tokens may go now, else (seconds to wait, -1)."""
        with self._lock:
            now = self._clock()
            m = self._models.setdefault(model, _Model())
            self._expire(m, now)
            factor = 0.5 ** len(m.throttles)
            wait = max(0.0, m.paused_until - now)
            leaves = sorted(self._leaves(c) for c in m.calls.values())
            if self.limit.rpm is not None:
                cap = max(1, int(self.limit.rpm * factor))
                if len(leaves) >= cap:  # enough must leave the window to make room for one more
                    wait = max(wait, leaves[len(leaves) - cap] - now)
            if self.limit.tpm is not None and m.calls:
                cap_t = max(1, int(self.limit.tpm * factor))
                if sum(c[1] for c in m.calls.values()) + tokens > cap_t:  # wait for the first to leave
                    wait = max(wait, leaves[0] - now)
            if wait > 0:
                return wait, -1
            m.requests += 1
            self._next_ticket += 1
            m.calls[self._next_ticket] = [now, max(0, int(tokens)), False]
            return 0.0, self._next_ticket

    def settle(self, model: str, ticket: int, tokens: int) -> None:
        """A granted request was answered (or failed) now, using `tokens`."""
        with self._lock:
            m = self._models.get(model)
            if m is not None and ticket in m.calls:
                m.calls[ticket] = [self._clock(), max(0, int(tokens)), True]

    def throttle(self, model: str, pause_s: float = 1.0) -> float:
        """A 429: halve the model's limits for a window, pause its callers; return the new rpm cap."""
        with self._lock:
            now = self._clock()
            m = self._models.setdefault(model, _Model())
            m.throttles.append(now)
            m.rate_limited += 1
            m.paused_until = max(m.paused_until, now + pause_s * 2 ** min(len(m.throttles) - 1, 5))
            rpm = self.limit.rpm
            return float(max(1, int(rpm * 0.5 ** len(m.throttles)))) if rpm else 0.0

    def stats(self) -> dict[str, dict[str, int]]:
        """Per model: requests granted and 429s seen."""
        with self._lock:
            return {k: {"requests": m.requests, "rate_limited": m.rate_limited} for k, m in self._models.items()}

    def _leaves(self, call: list) -> float:
        return call[0] + self.limit.window_s + (0.0 if call[2] else self.STUCK_S)

    def _expire(self, m: _Model, now: float) -> None:
        while m.throttles and m.throttles[0] <= now - self.limit.window_s:
            m.throttles.popleft()
        for ticket in [k for k, c in m.calls.items() if self._leaves(c) <= now]:
            del m.calls[ticket]


class LimitState(Protocol):
    """Where the window lives: WindowLimits itself or a proxy to it in another process."""

    def reserve(self, model: str, tokens: int) -> tuple[float, int]: ...
    def settle(self, model: str, ticket: int, tokens: int) -> None: ...
    def throttle(self, model: str, pause_s: float = 1.0) -> float: ...


class RateLimiter:
    """What LLMClient calls around each request to the model: wait for a slot, settle, throttle."""

    def __init__(self, state: LimitState, sleep: Any = time.sleep) -> None:
        self.state = state
        self._sleep = sleep

    def acquire(self, model: str, tokens: int) -> int:
        """Block until the model may be asked (~tokens); return the ticket to settle."""
        while True:
            wait, ticket = self.state.reserve(model, int(tokens))
            if wait <= 0:
                return ticket
            self._sleep(min(wait, 5.0))  # re-ask: a 429 elsewhere may have changed the window

    def settle(self, model: str, ticket: int, tokens: int) -> None:
        """Record what a granted request used."""
        self.state.settle(model, ticket, int(tokens))

    def rate_limited(self, model: str) -> None:
        """The provider answered 429: slow every caller of this model down."""
        cap = self.state.throttle(model)
        log.warning("model %s: rate limited by the provider; the shared limit is now %s requests per minute",
                    model, int(cap) if cap else "paused")


def local_limiter(limit: RateLimit) -> RateLimiter:
    """A limiter for the callers in this process."""
    return RateLimiter(WindowLimits(limit))


def shared_limiter(limit: RateLimit) -> tuple[RateLimiter, Any]:
    """(a limiter every process forked or spawned from here may use, the manager to shut down)."""
    from multiprocessing.managers import BaseManager

    class _Manager(BaseManager):
        pass

    _Manager.register("WindowLimits", WindowLimits)
    manager = _Manager()
    manager.start()
    return RateLimiter(manager.WindowLimits(limit)), manager  # type: ignore[attr-defined]


_CURRENT: RateLimiter | None = None


def install(limiter: RateLimiter | None) -> None:
    """Make limiter the one every LLMClient built afterwards in this process uses (None: no limit)."""
    global _CURRENT
    _CURRENT = limiter


def current() -> RateLimiter | None:
    """The limiter installed in this process, if any."""
    return _CURRENT


def estimate_tokens(messages: list[dict[str, Any]], max_tokens: int) -> int:
    """A request's token estimate before it is sent: ~4 characters a token, plus the completion cap."""
    return sum(len(str(m.get("content", ""))) for m in messages) // 4 + int(max_tokens)
