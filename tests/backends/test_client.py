"""LLMClient: retries with backoff, the concurrency limit, fan-out order, request checks."""

from __future__ import annotations

import threading
import time

import pytest

from llmscaffold.backends import (
    BackendError, Completion, FailingBackend, LLMClient, MemoryCache, Request, ScriptedBackend,
    TransientBackendError,
)

MSG = [{"role": "user", "content": "pick one"}]


class Slow:
    """Sleeps, counting how many calls overlap."""

    prefers_structured = False

    def __init__(self, delay: float) -> None:
        self.delay = delay
        self.now = 0
        self.peak = 0
        self.lock = threading.Lock()

    def complete(self, messages, params):
        with self.lock:
            self.now += 1
            self.peak = max(self.peak, self.now)
        time.sleep(self.delay)
        with self.lock:
            self.now -= 1
        return Completion(text=messages[-1]["content"], model="slow")


def test_retries_transient_faults_with_exponential_backoff(monkeypatch):
    sleeps = []
    monkeypatch.setattr("llmscaffold.backends.client.time.sleep", sleeps.append)
    backend = FailingBackend(kind="server", times=3, reply="ok now")
    client = LLMClient("failing", backend=backend, retries=3, backoff_s=0.1, max_backoff_s=0.3)
    out = client.complete(MSG)
    assert out.text == "ok now" and out.attempts == 4 and out.error is None
    assert sleeps == pytest.approx([0.1, 0.2, 0.3])  # doubled, then capped


def test_gives_up_after_retries_with_a_record_of_the_failure(monkeypatch):
    monkeypatch.setattr("llmscaffold.backends.client.time.sleep", lambda s: None)
    client = LLMClient("failing", kind="rate_limit", retries=2)
    with pytest.raises(BackendError) as info:
        client.complete(MSG)
    assert "gave up after 3 tries" in str(info.value)
    rec = info.value.completion
    assert rec is not None and rec.error and rec.attempts == 3 and rec.text == ""
    assert rec.to_model_call().error == rec.error
    assert client.backend.calls == 3


def test_non_transient_faults_are_not_retried():
    client = LLMClient("failing", kind="auth", retries=5, backoff_s=10)
    with pytest.raises(BackendError, match="credentials"):
        client.complete(MSG)
    assert client.backend.calls == 1


def test_unexpected_exception_in_a_backend_becomes_backend_error():
    client = LLMClient("scripted", backend=ScriptedBackend([KeyError("oops")]))
    with pytest.raises(BackendError, match="KeyError"):
        client.complete(MSG)


def test_concurrency_limit_holds_and_is_used():
    slow = Slow(0.05)
    client = LLMClient("slow", backend=slow, max_concurrency=3)
    reqs = [{"messages": [{"role": "user", "content": str(i)}]} for i in range(12)]
    t0 = time.perf_counter()
    out = client.complete_many(reqs)
    wall = time.perf_counter() - t0
    assert [c.text for c in out] == [str(i) for i in range(12)]  # order kept
    assert slow.peak == 3 and client.peak_concurrency == 3
    assert wall < 12 * 0.05 * 0.7  # it did overlap


def test_limit_also_binds_callers_in_many_threads():
    slow = Slow(0.03)
    client = LLMClient("slow", backend=slow, max_concurrency=2)
    threads = [threading.Thread(target=client.complete, args=([{"role": "user", "content": str(i)}],))
               for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert slow.peak == 2


def test_complete_many_errors_raise_or_come_back(monkeypatch):
    monkeypatch.setattr("llmscaffold.backends.client.time.sleep", lambda s: None)
    backend = ScriptedBackend(["a", BackendError("bad answer"), "c"])
    client = LLMClient("scripted", backend=backend, max_concurrency=1, retries=0)
    reqs = [Request(messages=MSG, sample_index=i) for i in range(3)]
    out = client.complete_many(reqs, return_errors=True)
    assert [c.text for c in out] == ["a", "", "c"]
    assert out[1].error == "bad answer" and out[1].sample_index == 1
    backend.enqueue("a", BackendError("bad answer"), "c")
    with pytest.raises(BackendError, match="bad answer"):
        client.complete_many(reqs)
    assert client.complete_many([]) == []


def test_sample_index_and_params_reach_the_backend():
    backend = ScriptedBackend(["x"])
    client = LLMClient("scripted", backend=backend)
    out = client.complete(MSG, temperature=0.7, max_tokens=12, sample_index=4, json_schema={"type": "object"})
    assert out.sample_index == 4
    params = backend.calls[0][1]
    assert params == {"temperature": 0.7, "max_tokens": 12, "json_schema": {"type": "object"}, "sample_index": 4}


@pytest.mark.parametrize("messages, match", [
    ([], "non-empty list"),
    ("hello", "non-empty list"),
    ([{"role": "robot", "content": "x"}], "message 0"),
    ([{"role": "user", "content": 3}], "message 0"),
])
def test_bad_messages_are_clear(messages, match):
    with pytest.raises(BackendError, match=match):
        LLMClient("echo").complete(messages)


def test_bad_parameters_are_clear():
    client = LLMClient("echo")
    with pytest.raises(BackendError, match="temperature"):
        client.complete(MSG, temperature=-1)
    with pytest.raises(BackendError, match="max_tokens"):
        client.complete(MSG, max_tokens=0)
    with pytest.raises(BackendError, match="bad request"):
        client.complete_many([{"messages": MSG, "temprature": 0.5}])
    with pytest.raises(BackendError, match="max_concurrency"):
        LLMClient("echo", max_concurrency=0)


def test_failed_calls_are_not_cached(monkeypatch):
    monkeypatch.setattr("llmscaffold.backends.client.time.sleep", lambda s: None)
    cache = MemoryCache()
    backend = ScriptedBackend([TransientBackendError("x"), "fine"])
    client = LLMClient("scripted", backend=backend, cache=cache, retries=0)
    with pytest.raises(BackendError):
        client.complete(MSG)
    assert len(cache) == 0
    assert client.complete(MSG).text == "fine"
    assert client.complete(MSG).cached


def test_prefers_structured_comes_from_the_backend():
    assert LLMClient("scripted", prefers_structured=True).prefers_structured
    assert not LLMClient("echo").prefers_structured
