"""Each answer stored once (issue 23 item 8): the response cache, the step record and the bench row share one
copy of its text, a store written before is moved to that by its migration, and every reader returns the same."""

from __future__ import annotations

import itertools
import json
import sqlite3
from pathlib import Path

from llmscaffold.backends import LoopbackServer
from llmscaffold.core.cli.main import main
from llmscaffold.core.store import MIGRATIONS, RunStore

LONG = "Selected action is : 2 (" + "a long reason, " * 100 + ")"
RUN = ["run", "--objects", "3 cubes", "--mode", "symbolic", "--sessions", "1", "--no-progress"]


def _stored_bytes(db: Path) -> int:
    conn = sqlite3.connect(db)
    conn.execute("VACUUM")
    conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")  # the WAL's page copies are not what is kept
    conn.close()
    return sum(p.stat().st_size for p in db.parent.glob(db.name + "*"))


def test_two_1mb_answers_grow_the_store_by_2mb_not_4(tmp_path, monkeypatch):
    from llmscaffold.backends.client import MAX_ANSWER_CHARS

    monkeypatch.setenv("OPENAI_API_KEY", "sk-test")
    n = itertools.count()
    # two different answers just under the cap: nothing is cut, and the two are not one text
    reply = lambda messages: f"Selected action is : 1 ({next(n)}) " + "x" * (MAX_ANSWER_CHARS - 40)  # noqa: E731
    small, big = tmp_path / "small.db", tmp_path / "big.db"
    with LoopbackServer(reply="Selected action is : 1") as server:
        assert main([*RUN, "--steps", "2", "--model", "openai/m", "--api-base", server.url, "--db", str(small)]) == 0
    with LoopbackServer(reply=reply) as server:
        assert main([*RUN, "--steps", "2", "--model", "openai/m", "--api-base", server.url, "--db", str(big)]) == 0
    with RunStore(big) as store:
        (run,) = store.runs()
        texts = [s.decision.raw_response for s in store.steps(run.run_id)]
        cached = len(store.response_cache())
    assert len(texts) == 2 and len(set(texts)) == 2 and all(len(t) > 0.99 * MAX_ANSWER_CHARS for t in texts)
    assert cached == 2  # both are in the response cache too
    grown = _stored_bytes(big) - _stored_bytes(small)
    assert 1.9e6 < grown < 2.4e6, grown  # each answer once: about 2 MB, not about 4


def test_a_bench_answer_is_stored_once_with_its_cache_row(tmp_path, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test")
    n = itertools.count()
    reply = lambda messages: f"Selected action is : 1 ({next(n)}) " + "y" * 200_000  # noqa: E731
    db = tmp_path / "b.db"
    with LoopbackServer(reply=reply) as server:
        assert main(["bench", "sphere-top-v1", "--models", "openai/m", "--api-base", server.url, "--items", "3",
                     "--no-plot", "--db", str(db), "--out", str(tmp_path / "out")]) == 0
        asked = len(server.requests)
    with RunStore(db) as store:
        rows = store.bench_results()
    assert len(rows) == asked >= 3 and all(len(r["raw_response"]) > 200_000 for r in rows)
    assert _stored_bytes(db) < 1.25 * 200_000 * asked + 400_000  # once each (the cache's row holds no copy)


def _old_store(path: Path, source: RunStore) -> None:
    """A store as llmscaffold wrote it before answers were kept once (migrations 001-003, texts inline)."""
    conn = sqlite3.connect(path)
    conn.execute("CREATE TABLE migrations (id INTEGER PRIMARY KEY AUTOINCREMENT, name TEXT NOT NULL UNIQUE,"
                 " applied TEXT NOT NULL)")
    for number, (name, sql) in enumerate(MIGRATIONS[:3], start=1):
        conn.executescript(sql)
        conn.execute("INSERT INTO migrations (name, applied) VALUES (?, '2026-01-01')", (name,))
        conn.execute(f"PRAGMA user_version = {number}")
    old_cache = ("CREATE TABLE llm_responses (key TEXT PRIMARY KEY, model TEXT NOT NULL, sample_index INTEGER NOT NULL,"
                 " request TEXT NOT NULL, text TEXT NOT NULL, prompt_tokens INTEGER NOT NULL, completion_tokens"
                 " INTEGER NOT NULL, cost_usd REAL NOT NULL, latency_s REAL NOT NULL, finish_reason TEXT,"
                 " created REAL NOT NULL)")
    conn.execute(old_cache)
    for table in ("runs", "sessions", "model_calls"):
        cols = [r[1] for r in source.execute(f"PRAGMA table_info({table})")]
        rows = source.execute(f"SELECT {', '.join(cols)} FROM {table}").fetchall()
        conn.executemany(f"INSERT INTO {table} ({', '.join(cols)}) VALUES ({', '.join('?' * len(cols))})", rows)
    for run in source.runs():
        for rec in source.steps(run.run_id):  # the record whole, as the old add_step wrote it
            conn.execute("INSERT INTO steps (run_id, session_index, step, record, status, height_before, height_after,"
                         " fell, state_before, state_after, created) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                         (rec.run_id, rec.session_index, rec.step, rec.model_dump_json(), rec.status.value,
                          rec.height_before, rec.height_after, int(rec.fell), rec.state_before.state_id,
                          rec.state_after.state_id, "2026-01-01"))
    for r in source.bench_results():
        conn.execute("INSERT INTO bench_results (bench_id, suite, item_id, model, variant, sample_index, raw_response,"
                     " choice_index, parse_error, score, created) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                     (r["bench_id"], r["suite"], r["item_id"], r["model"], r["variant"], r["sample_index"],
                      r["raw_response"], r["choice_index"], r["parse_error"], json.dumps(r["score"], sort_keys=True),
                      r["created"]))
    conn.executemany("INSERT INTO llm_responses VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", source.execute(
        "SELECT r.key, r.model, r.sample_index, r.request, COALESCE(t.text, r.text), r.prompt_tokens,"
        " r.completion_tokens, r.cost_usd, r.latency_s, r.finish_reason, r.created"
        " FROM llm_responses r LEFT JOIN answer_texts t ON t.sha256 = r.text_sha"
    ).fetchall())
    conn.commit()
    conn.close()


def test_a_store_written_before_reads_back_the_same_after_its_migration(tmp_path, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test")
    n = itertools.count()
    # every third answer chooses nothing: parse failures (their answers are in the record too) and re-asks;
    # a short answer stays in its rows, a long one is kept once
    reply = lambda messages: "no idea" if next(n) % 3 == 0 else LONG  # noqa: E731
    new = tmp_path / "new.db"
    with LoopbackServer(reply=reply) as server:
        assert main([*RUN, "--steps", "3", "--model", "openai/m", "--api-base", server.url, "--db", str(new)]) == 0
        assert main(["bench", "sphere-top-v1", "--models", "openai/m", "--api-base", server.url, "--items", "2",
                     "--no-plot", "--db", str(new), "--out", str(tmp_path / "o1")]) == 0
    with RunStore(new) as store:
        (run,) = store.runs()
        records = [s.model_dump_json() for s in store.steps(run.run_id)]
        bench = store.bench_results()
        _old_store(tmp_path / "old.db", store)
    assert any(json.loads(r)["decision"]["failures"] for r in records)
    with sqlite3.connect(tmp_path / "old.db") as conn:  # the old layout holds every answer twice or more
        assert conn.execute("SELECT COUNT(*) FROM sqlite_master WHERE name = 'answer_texts'").fetchone()[0] == 0
    for db in (new, tmp_path / "old.db"):
        assert main(["export", "--db", str(db), "--run", run.run_id, "--out", str(db.with_suffix(".jsonl"))]) == 0
    with RunStore(tmp_path / "old.db") as old:  # opening it applies the migration: the answers move out
        assert [s.model_dump_json() for s in old.steps(run.run_id)] == records  # byte for byte
        assert old.last_step(run.run_id, 0).model_dump_json() == records[-1]
        assert [{**r, "api_base": None} for r in bench] == [{**r, "api_base": None} for r in old.bench_results()]
        inline = old.execute("SELECT COUNT(*) FROM steps WHERE record LIKE ?", (f"%{LONG[-40:]}%",)).fetchone()[0]
        raw = {r[0] for r in old.execute("SELECT raw_response FROM bench_results")}
        cache_text = {r[0] for r in old.execute("SELECT text FROM llm_responses")}
        distinct = [r[0] for r in old.execute("SELECT text FROM answer_texts")]
    assert inline == 0 and raw <= {None, "no idea"} and cache_text <= {"", "no idea"} and distinct == [LONG]
    assert (tmp_path / "old.jsonl").read_bytes() == new.with_suffix(".jsonl").read_bytes()
    assert _cached(tmp_path / "old.db") == _cached(new) and len(_cached(new)) >= 5  # the cache answers the same


def _cached(db: Path) -> dict[str, tuple]:
    """Every response-cache row as the cache reads it back: key -> (text, tokens, finish reason)."""
    from llmscaffold.backends.cache import CacheEntry

    with RunStore(db) as store:
        keys = store.execute("SELECT key, model, sample_index FROM llm_responses").fetchall()
        cache = store.response_cache()
        hits = cache.get_many([CacheEntry(k, m, [], {}, i) for k, m, i in keys])
        cache.close()
    return {k: (c.text, c.prompt_tokens, c.completion_tokens, c.finish_reason) for (k, _, _), c in zip(keys, hits)}


def test_a_cache_file_made_before_the_store_opens_as_a_store(tmp_path):
    from llmscaffold.backends import Completion, SQLiteCache

    msgs = [{"role": "user", "content": "hi"}]
    cache = SQLiteCache(tmp_path / "c.db")  # its tables (answer_texts too) come before the store's migrations
    cache.put("m", msgs, {}, 0, Completion(text="Selected action is : 2", model="m"))
    cache.close()
    with RunStore(tmp_path / "c.db") as store:
        assert store.response_cache().get("m", msgs, {}, 0).text == "Selected action is : 2"
