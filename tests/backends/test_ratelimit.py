"""The shared rate limit: sliding windows per model, 429s slow it, processes share one window."""

from __future__ import annotations

import multiprocessing

import pytest

from llmscaffold.backends import LLMClient, ScriptedBackend, TransientBackendError
from llmscaffold.backends.ratelimit import RateLimit, RateLimiter, WindowLimits, shared_limiter
from llmscaffold.backends.types import Completion


class Clock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        self.t += s


def _windows_ok(times: list[float], cap: int, window: float) -> bool:
    times = sorted(times)
    return all(sum(1 for u in times if t <= u < t + window) <= cap for t in times)


def test_no_window_carries_more_than_rpm():
    clock = Clock()
    limiter = RateLimiter(WindowLimits(RateLimit(rpm=10, window_s=60.0), clock=clock), sleep=clock.sleep)
    times = []
    for _ in range(35):
        ticket = limiter.acquire("m", 1)
        times.append(clock.t)
        clock.t += 0.5  # the answer takes half a second
        limiter.settle("m", ticket, 1)
    assert _windows_ok(times, 10, 60.0)
    assert times[-1] - times[0] >= 3 * 60  # 35 requests at 10 a minute need three more windows


def test_models_have_their_own_windows():
    clock = Clock()
    limits = WindowLimits(RateLimit(rpm=1), clock=clock)
    assert limits.reserve("a", 1)[0] == 0
    assert limits.reserve("b", 1)[0] == 0
    assert limits.reserve("a", 1)[0] > 59


def test_a_late_request_counts_from_its_answer():
    clock = Clock()
    limits = WindowLimits(RateLimit(rpm=1, window_s=60.0), clock=clock)
    _, ticket = limits.reserve("m", 1)
    clock.t += 30  # in flight for 30 s (it may reach the provider at any time until answered)
    assert limits.reserve("m", 1)[0] > 60
    limits.settle("m", ticket, 1)
    clock.t += 59.9
    assert limits.reserve("m", 1)[0] > 0
    clock.t += 0.2
    assert limits.reserve("m", 1)[0] == 0


def test_tokens_per_minute_counts_what_was_used():
    clock = Clock()
    limits = WindowLimits(RateLimit(tpm=1000), clock=clock)
    wait, ticket = limits.reserve("m", 900)
    assert wait == 0
    assert limits.reserve("m", 200)[0] > 0  # 900 + 200 > 1000
    limits.settle("m", ticket, 100)  # it used far less than estimated
    assert limits.reserve("m", 200)[0] == 0


def test_a_429_halves_the_limit_and_pauses():
    clock = Clock()
    limits = WindowLimits(RateLimit(rpm=10), clock=clock)
    assert limits.throttle("m") == 5
    assert limits.reserve("m", 1)[0] > 0  # paused
    clock.t += 2
    granted = 0
    while limits.reserve("m", 1)[0] == 0:
        granted += 1
    assert granted == 5
    assert limits.stats()["m"]["rate_limited"] == 1


def test_client_waits_for_the_limiter_and_reports_a_429():
    clock = Clock()
    limits = WindowLimits(RateLimit(rpm=2), clock=clock)
    limiter = RateLimiter(limits, sleep=clock.sleep)

    class Flaky:
        prefers_structured = False

        def __init__(self) -> None:
            self.calls = 0

        def complete(self, messages, params):
            self.calls += 1
            if self.calls == 1:
                raise TransientBackendError("429 Too Many Requests", kind="rate_limit")
            return Completion(text="ok", model="m", prompt_tokens=3, completion_tokens=1)

    client = LLMClient("m", backend=Flaky(), rate_limiter=limiter, backoff_s=0.0)
    out = client.complete([{"role": "user", "content": "hi"}])
    assert out.text == "ok" and out.attempts == 2
    assert "429" in out.retry_errors[0]  # recorded with the call
    assert limits.stats()["m"] == {"requests": 2, "rate_limited": 1}


def _ask(limiter: RateLimiter, n: int, out) -> None:
    import time

    for _ in range(n):
        ticket = limiter.acquire("m", 1)
        out.put(time.monotonic())
        limiter.settle("m", ticket, 1)


def test_processes_share_one_window():
    limiter, manager = shared_limiter(RateLimit(rpm=6, window_s=1.5))
    try:
        ctx = multiprocessing.get_context("fork")
        q = ctx.Queue()
        procs = [ctx.Process(target=_ask, args=(limiter, 5, q)) for _ in range(2)]
        for p in procs:
            p.start()
        times = [q.get(timeout=30) for _ in range(10)]
        for p in procs:
            p.join(timeout=30)
    finally:
        manager.shutdown()
    assert _windows_ok(times, 6, 1.5)
    assert max(times) - min(times) >= 1.5  # 10 requests at 6 per window needed a second window


def test_bad_limits_are_refused():
    with pytest.raises(ValueError, match="--rpm"):
        RateLimit(rpm=0)


def test_scripted_client_without_limiter_is_unchanged():
    client = LLMClient("scripted", backend=ScriptedBackend(["a"]))
    assert client.rate_limiter is None and client.complete([{"role": "user", "content": "x"}]).text == "a"
