"""LLMClient.complete_many with a batched cache: one lookup, misses only, same answers as per row."""

from __future__ import annotations

import threading
import time

import pytest
from llmscaffold.backends import (
    BackendError,
    Completion,
    LLMClient,
    MemoryCache,
    Request,
    ScriptedBackend,
    SQLiteCache,
    TransientBackendError,
)
from llmscaffold.backends.client import KEEP_EVERY_S
from llmscaffold.backends.fakes import RowOnlyCache


def _msgs(i: int) -> list[dict]:
    return [{"role": "system", "content": "sys"}, {"role": "user", "content": f"q{i}"}]


def _numbered():
    """A backend answering 'n<call number>:<question>' so order and repeats are visible."""
    n = {"i": 0}
    lock = threading.Lock()

    def reply(messages, params):
        with lock:
            n["i"] += 1
            return f"n{n['i']}:{messages[-1]['content']}:{params['sample_index']}"

    return ScriptedBackend([reply], cycle=True)


def _requests(n: int, k: int = 1, temperature: float = 0.7) -> list[Request]:
    return [Request(messages=_msgs(i), temperature=temperature, sample_index=s) for i in range(n) for s in range(k)]


@pytest.mark.parametrize("cache", ["memory", "sqlite"])
def test_batched_path_gives_what_the_per_row_path_gives(cache, tmp_path):
    batched_cache = MemoryCache() if cache == "memory" else SQLiteCache(tmp_path / "c.db")
    runs = {}
    for name, c in (("row", RowOnlyCache()), ("batch", batched_cache)):
        backend = _numbered()
        client = LLMClient("m", cache=c, backend=backend, max_concurrency=1)
        first = client.complete_many(_requests(3, k=2))
        mixed = client.complete_many(_requests(5, k=2))  # 6 hits, 4 misses
        runs[name] = (first, mixed, len(backend.calls))
    for a, b in zip(runs["row"][:2], runs["batch"][:2]):
        assert [(c.text, c.cached, c.sample_index, c.attempts, c.model) for c in a] == \
               [(c.text, c.cached, c.sample_index, c.attempts, c.model) for c in b]
    assert runs["row"][2] == runs["batch"][2] == 10
    first, mixed, _ = runs["batch"]
    assert [c.text for c in first] == [f"n{i * 2 + s + 1}:q{i}:{s}" for i in range(3) for s in range(2)]
    assert [c.cached for c in mixed] == [True] * 6 + [False] * 4
    assert [c.text for c in mixed[6:]] == ["n7:q3:0", "n8:q3:1", "n9:q4:0", "n10:q4:1"]


def test_only_misses_reach_the_backend_and_a_rerun_is_free(tmp_path):
    cache = SQLiteCache(tmp_path / "c.db")
    backend = _numbered()
    client = LLMClient("m", cache=cache, backend=backend, max_concurrency=4)
    client.complete_many(_requests(2))
    out = client.complete_many(_requests(6))
    assert [m[-1]["content"] for m, _ in backend.calls[2:]] == ["q2", "q3", "q4", "q5"]
    again = client.complete_many(_requests(6))
    assert len(backend.calls) == 6 and all(c.cached for c in again)
    assert [c.text for c in again] == [c.text for c in out]


def test_each_distinct_key_is_asked_once_per_batch():
    backend = _numbered()
    client = LLMClient("m", cache=MemoryCache(), backend=backend, max_concurrency=1)
    reqs = [Request(messages=_msgs(0)), Request(messages=_msgs(1)), Request(messages=_msgs(0))]
    out = client.complete_many(reqs)
    assert len(backend.calls) == 2
    assert out[2].text == out[0].text and out[2].cached and not out[0].cached
    # without a cache every request is its own call (samples at temperature > 0 stay independent)
    plain = LLMClient("m", backend=_numbered(), max_concurrency=1)
    assert len({c.text for c in plain.complete_many(reqs)}) == 3


def test_retries_and_failures_in_a_batch(monkeypatch, tmp_path):
    monkeypatch.setattr("llmscaffold.backends.client.time.sleep", lambda s: None)
    cache = SQLiteCache(tmp_path / "c.db")
    backend = ScriptedBackend([TransientBackendError("busy"), "a", BackendError("bad answer"), "c"])
    client = LLMClient("m", cache=cache, backend=backend, max_concurrency=1, retries=1)
    out = client.complete_many(_requests(3), return_errors=True)
    assert [c.text for c in out] == ["a", "", "c"]
    assert out[0].attempts == 2 and out[1].error == "bad answer" and out[1].sample_index == 0
    assert len(cache) == 2  # the failure is not cached
    backend.enqueue("b")
    again = client.complete_many(_requests(3))
    assert [c.text for c in again] == ["a", "b", "c"] and [c.cached for c in again] == [True, False, True]
    backend.enqueue(BackendError("still bad"))
    with pytest.raises(BackendError, match="still bad"):
        client.complete_many(_requests(4))
    assert len(cache) == 3  # raising still kept nothing wrong and lost nothing finished


def test_concurrency_limit_holds_for_the_misses(tmp_path):
    class Slow:
        prefers_structured = False

        def __init__(self):
            self.now = self.peak = 0
            self.lock = threading.Lock()

        def complete(self, messages, params):
            with self.lock:
                self.now += 1
                self.peak = max(self.peak, self.now)
            time.sleep(0.02)
            with self.lock:
                self.now -= 1
            return Completion(text=messages[-1]["content"], model="slow")

    slow = Slow()
    client = LLMClient("m", cache=SQLiteCache(tmp_path / "c.db"), backend=slow, max_concurrency=3)
    out = client.complete_many(_requests(12))
    assert [c.text for c in out] == [f"q{i}" for i in range(12)]
    assert slow.peak == 3 == client.peak_concurrency


def test_one_lookup_per_batch_and_each_answer_stored_before_the_next_is_asked(tmp_path):
    import sqlite3

    cache = SQLiteCache(tmp_path / "c.db")
    seen: list[int] = []

    def reply(messages, params):  # what another process would find in the file at this moment
        with sqlite3.connect(tmp_path / "c.db") as conn:
            seen.append(conn.execute("SELECT COUNT(*) FROM llm_responses").fetchone()[0])
        time.sleep(KEEP_EVERY_S * 1.5)  # a model slower than a commit (any paid one)
        return "x"

    client = LLMClient("m", cache=cache, backend=ScriptedBackend([reply], cycle=True), max_concurrency=1)
    log: list[str] = []
    cache._conn().set_trace_callback(log.append)
    client.complete_many(_requests(10, k=2))
    assert seen == list(range(20))  # a kill -9 at any call loses that call only
    assert sum(s.startswith("SELECT") for s in log) == 1 and sum(s.startswith("COMMIT") for s in log) == 20


def test_instant_answers_share_commits(tmp_path):
    cache = SQLiteCache(tmp_path / "c.db")
    client = LLMClient("m", cache=cache, backend=_numbered(), max_concurrency=1)
    log: list[str] = []
    cache._conn().set_trace_callback(log.append)
    client.complete_many(_requests(100, k=3))
    assert len(cache) == 300 and sum(s.startswith("COMMIT") for s in log) < 100  # commits would cost more


def test_concurrent_answers_are_stored_as_they_arrive(tmp_path):
    import sqlite3

    cache = SQLiteCache(tmp_path / "c.db")
    lock, seen = threading.Lock(), []

    def reply(messages, params):
        i = int(messages[-1]["content"][1:])
        time.sleep(0.05 * (i % 4))  # four at a time, finishing in turn
        with lock, sqlite3.connect(tmp_path / "c.db") as conn:
            seen.append(conn.execute("SELECT COUNT(*) FROM llm_responses").fetchone()[0])
        return "x"

    client = LLMClient("m", cache=cache, backend=ScriptedBackend([reply], cycle=True), max_concurrency=4)
    client.complete_many(_requests(16))
    assert len(cache) == 16
    assert max(seen) >= 16 - 4 - 4  # by the last answers, all but those in flight were in the file


def test_bad_requests_are_still_clear():
    client = LLMClient("m", cache=MemoryCache(), backend=_numbered())
    bad = Request.model_construct(messages=[{"role": "robot", "content": "x"}], temperature=0.0, max_tokens=5,
                                  sample_index=0, json_schema=None)
    with pytest.raises(BackendError, match="message 0"):
        client.complete_many([bad])
    with pytest.raises(BackendError, match="bad request"):
        client.complete_many([{"messages": _msgs(0), "temprature": 0.5}])


def test_score_answers_are_stored_as_they_arrive(tmp_path):
    import sqlite3

    from llmscaffold.backends import LoopbackServer
    from llmscaffold.backends.loopback import positions
    from llmscaffold.core.choice_score import FREE_TEXT_PREFIX

    seen: list[int] = []

    def logprobs(messages):  # what another process would find in the file as each request arrives
        with sqlite3.connect(tmp_path / "c.db") as conn:
            seen.append(conn.execute("SELECT COUNT(*) FROM llm_responses").fetchone()[0])
        return positions({"1": 0.6, "2": 0.4})

    with LoopbackServer(reply="1", logprobs=logprobs, latency_s=KEEP_EVERY_S * 1.5) as server:
        client = LLMClient("openai/loop", cache=SQLiteCache(tmp_path / "c.db"), api_base=server.url, max_concurrency=1)
        client.score_many([(_msgs(i), 2, FREE_TEXT_PREFIX) for i in range(5)])
    assert seen == [0, 1, 2, 3, 4]  # a kill at any request repays that one only
