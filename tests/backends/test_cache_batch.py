"""Batched cache paths: get_many / put_many agree with get / put, in one transaction, no keys stored."""

from __future__ import annotations

import hashlib
import json

import pytest

from llmscaffold.backends import Completion, MemoryCache, SQLiteCache, cache_key
from llmscaffold.backends.cache import CacheEntry, cache_entries

SYS = {"role": "system", "content": "Tu es un robot — choisis « une » action."}


def _msgs(i: int) -> list[dict]:
    return [SYS, {"role": "user", "content": f"state {i}: which one?"}]


def _reference_key(model, messages, params, k) -> str:
    # The documented formula, written out independently of the module's assembly from parts.
    public = {p: v for p, v in params.items() if p not in ("api_key", "timeout")}
    payload = {"model": model, "messages": messages, "params": public, "sample_index": k}
    blob = json.dumps(payload, sort_keys=True, separators=(",", ":"), ensure_ascii=False, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


@pytest.mark.parametrize("params", [
    {"temperature": 0.0, "max_tokens": 5},
    {"temperature": 0.7, "max_tokens": 512, "json_schema": {"type": "object", "b": [1, 2], "a": None}},
    {"temperature": 1, "api_base": "http://x", "api_key": "sk-secret", "timeout": 3, "stop": ("\n", 2)},
])
def test_keys_match_the_documented_formula(params):
    requests = [(_msgs(i % 2), params, k) for i in range(3) for k in range(2)]
    entries = cache_entries("m/ü", requests)
    for (messages, p, k), e in zip(requests, entries):
        assert e.key == cache_key("m/ü", messages, p, k) == _reference_key("m/ü", messages, p, k)
        assert "api_key" not in e.params and "timeout" not in e.params
    assert len({e.key for e in entries}) == 4  # two prompts x two samples; the repeats agree


def test_unhashable_message_values_still_key_correctly():
    messages = [{"role": "user", "content": "x", "meta": {"a": [1]}}]
    (e,) = cache_entries("m", [(messages, {}, 0)])
    assert e.key == _reference_key("m", messages, {}, 0)


@pytest.fixture(params=["memory", "sqlite"])
def make_cache(request, tmp_path):
    return (lambda: MemoryCache()) if request.param == "memory" else (lambda: SQLiteCache(tmp_path / "c.db"))


def _entries(n: int, params=None) -> list[CacheEntry]:
    return cache_entries("m", [(_msgs(i), params or {"temperature": 0.5}, i % 3) for i in range(n)])


def test_get_many_and_put_many_agree_with_get_and_put(make_cache):
    cache = make_cache()
    entries = _entries(6)
    comps = [Completion(text=f"a{i}", model="m", prompt_tokens=i, completion_tokens=2, finish_reason="stop",
                        sample_index=i % 3, cost_usd=0.1, latency_s=1.0) for i in range(6)]
    # even rows by the per-row path, odd rows batched
    for e, c in list(zip(entries, comps))[::2]:
        cache.put(e.model, e.messages, {"temperature": 0.5}, e.sample_index, c)
    cache.put_many(list(zip(entries, comps))[1::2])
    many = cache.get_many(entries)
    one = [cache.get(e.model, e.messages, {"temperature": 0.5}, e.sample_index) for e in entries]
    assert [c.text for c in many] == [c.text for c in one] == [f"a{i}" for i in range(6)]
    for c, e in zip(many, entries):
        assert c.cached and c.attempts == 0 and c.cost_usd == 0.0 and c.latency_s == 0.0
        assert c.sample_index == e.sample_index and c.prompt_tokens == int(c.text[1:])
    assert [m.model_dump() for m in many] == [o.model_dump() for o in one]


def test_misses_failures_and_order(make_cache):
    cache = make_cache()
    entries = _entries(5)
    ok = Completion(text="fine", model="m")
    bad = Completion(text="", model="m", error="server down")
    cache.put_many([(entries[3], ok), (entries[1], bad)])
    got = cache.get_many([entries[3], entries[0], entries[1], entries[3]])
    assert [g.text if g else None for g in got] == ["fine", None, None, "fine"]
    assert cache.get_many([]) == []
    cache.put_many([])


def test_put_many_is_one_transaction_and_get_many_few_queries(tmp_path):
    cache = SQLiteCache(tmp_path / "c.db")
    entries = _entries(1200)  # more keys than one IN (...) query takes
    log: list[str] = []
    cache._conn().set_trace_callback(log.append)
    cache.put_many([(e, Completion(text=str(i), model="m")) for i, e in enumerate(entries)])
    assert [s for s in log if s.split()[0].upper() in ("BEGIN", "COMMIT")] == ["BEGIN ", "COMMIT"]
    log.clear()
    got = cache.get_many(entries)
    assert [g.text for g in got] == [str(i) for i in range(1200)]
    assert len(log) == 3  # 1200 keys in chunks of 500
    assert len(cache) == 1200


def test_stored_request_is_the_same_by_either_path_and_has_no_key(tmp_path):
    cache = SQLiteCache(tmp_path / "c.db")
    params = {"temperature": 0.0, "api_key": "sk-never-stored", "extra_headers": {"x": "sk-never-stored"},
              "json_schema": {"type": "object"}}
    cache.put("m", _msgs(0), params, 0, Completion(text="a", model="m"))
    (e,) = cache_entries("m", [(_msgs(0), params, 1)])
    cache.put_many([(e, Completion(text="b", model="m"))])
    rows = cache._conn().execute("SELECT sample_index, request FROM llm_responses ORDER BY sample_index").fetchall()
    assert rows[0][1] == rows[1][1]
    expected = json.dumps({"model": "m", "messages": _msgs(0), "params": {"temperature": 0.0,
                          "json_schema": {"type": "object"}}}, sort_keys=True, ensure_ascii=False)
    assert rows[0][1] == expected
    cache.close()
    assert b"sk-never-stored" not in (tmp_path / "c.db").read_bytes()
    wal = tmp_path / "c.db-wal"
    assert not wal.exists() or b"sk-never-stored" not in wal.read_bytes()
