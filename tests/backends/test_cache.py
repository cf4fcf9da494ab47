"""The response cache: hits, misses, K samples, SQLite persistence, and no keys stored."""

from __future__ import annotations

import sqlite3
import threading

import pytest

from llmscaffold.backends import BackendError, Completion, LLMClient, MemoryCache, SQLiteCache, cache_key
from llmscaffold.backends.cache import is_secret, public_params

MSG = [{"role": "system", "content": "sys"}, {"role": "user", "content": "which one?"}]


def counter_backend():
    from llmscaffold.backends import ScriptedBackend

    n = {"i": 0}

    def reply(messages, params):
        n["i"] += 1
        return f"answer {n['i']}"

    return ScriptedBackend([reply], cycle=True), n


def test_key_depends_on_every_part_but_not_secrets_or_transport():
    base = cache_key("m", MSG, {"temperature": 0.0, "max_tokens": 5}, 0)
    assert base == cache_key("m", MSG, {"max_tokens": 5, "temperature": 0.0}, 0)  # order-free
    assert base != cache_key("m2", MSG, {"temperature": 0.0, "max_tokens": 5}, 0)
    assert base != cache_key("m", MSG[:1], {"temperature": 0.0, "max_tokens": 5}, 0)
    assert base != cache_key("m", MSG, {"temperature": 0.0, "max_tokens": 6}, 0)
    assert base != cache_key("m", MSG, {"temperature": 0.0, "max_tokens": 5}, 1)
    same = cache_key("m", MSG, {"temperature": 0.0, "max_tokens": 5, "api_key": "sk-1", "timeout": 3}, 0)
    assert same == base


@pytest.mark.parametrize("name, secret", [
    ("api_key", True), ("aws_secret_access_key", True), ("azure_ad_token", True),
    ("extra_headers", True), ("vertex_credentials", True), ("max_tokens", False),
    ("api_base", False), ("temperature", False), ("top_k", False),
])
def test_secret_names(name, secret):
    assert is_secret(name) is secret
    assert (name in public_params({name: 1})) is (not secret)


@pytest.mark.parametrize("make_cache", [lambda p: MemoryCache(), lambda p: SQLiteCache(p / "run.sqlite")])
def test_hit_miss_and_k_samples(tmp_path, make_cache):
    cache = make_cache(tmp_path)
    backend, n = counter_backend()
    client = LLMClient("scripted", backend=backend, cache=cache)
    first = client.complete(MSG)
    again = client.complete(MSG)
    assert (first.cached, again.cached) == (False, True)
    assert again.text == first.text and again.latency_s == 0.0 and again.cost_usd == 0.0
    assert n["i"] == 1
    assert client.complete(MSG, max_tokens=100).text == "answer 2"  # other params: a miss
    samples = [client.complete(MSG, temperature=0.8, sample_index=k).text for k in range(3)]
    assert len(set(samples)) == 3  # each sample kept apart
    assert [client.complete(MSG, temperature=0.8, sample_index=k).text for k in range(3)] == samples
    assert n["i"] == 5


def test_sqlite_cache_persists_across_instances_and_shares_the_store_file(tmp_path):
    path = tmp_path / "store.sqlite"
    conn = sqlite3.connect(path)
    conn.execute("CREATE TABLE runs (run_id TEXT)")  # another owner's table in the same file
    conn.commit()
    conn.close()
    backend, n = counter_backend()
    LLMClient("scripted", backend=backend, cache=SQLiteCache(path)).complete(MSG)
    cache2 = SQLiteCache(path)
    hit = cache2.get("scripted", MSG, {"temperature": 0.0, "max_tokens": 256}, 0)
    assert hit is not None and hit.cached and hit.text == "answer 1"
    assert len(cache2) == 1
    conn = sqlite3.connect(path)
    tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    mode = conn.execute("PRAGMA journal_mode").fetchone()[0]
    conn.close()
    assert {"runs", "llm_responses"} <= tables and mode == "wal"


def test_sqlite_cache_is_thread_safe(tmp_path):
    cache = SQLiteCache(tmp_path / "c.sqlite")
    errors = []

    def work(t):
        try:
            for i in range(30):
                msgs = [{"role": "user", "content": f"{t}-{i}"}]
                cache.put("m", msgs, {}, 0, Completion(text=f"{t}-{i}", model="m"))
                got = cache.get("m", msgs, {}, 0)
                assert got is not None and got.text == f"{t}-{i}"
        except Exception as exc:  # collected: assertions in threads do not fail the test
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(t,)) for t in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == [] and len(cache) == 180
    cache.close()


def test_api_key_never_reaches_the_sqlite_file(tmp_path, monkeypatch):
    secret = "sk-test-SECRET-0123456789abcdef"
    monkeypatch.setenv("OPENAI_API_KEY", secret)
    path = tmp_path / "store.sqlite"
    client = LLMClient("gpt-3.5-turbo", cache=SQLiteCache(path), api_key=secret,
                       mock_response="Selected action is : 2")
    assert client.complete(MSG).text == "Selected action is : 2"
    assert client.complete(MSG).cached
    client.cache.close()
    blob = b"".join(p.read_bytes() for p in tmp_path.iterdir() if p.name.startswith("store.sqlite"))
    assert b"Selected action is : 2" in blob  # the answer is there, so we did read the data
    assert secret.encode() not in blob
    assert b"api_key" not in blob


def test_cache_folder_missing_is_clear(tmp_path):
    with pytest.raises(BackendError, match="does not exist"):
        SQLiteCache(tmp_path / "nope" / "c.sqlite")


def test_not_a_sqlite_file_is_clear(tmp_path):
    bad = tmp_path / "bad.sqlite"
    bad.write_bytes(b"this is not a database" * 100)
    with pytest.raises(BackendError, match="SQLite"):
        SQLiteCache(bad)
