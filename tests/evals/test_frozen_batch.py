"""Bench runner on the batched paths: same rows as per row, a transaction per batch, resume, no keys."""

from __future__ import annotations

from llmscaffold.backends import LLMClient, ScriptedBackend
from llmscaffold.backends.fakes import RowOnlyCache
from llmscaffold.core.store import RunStore
from llmscaffold.evals.bench.runner import BenchConfig, run_bench

REPLIES = ["Selected action is : 1", "<reasoning>x</reasoning>\nSelected action is : 3", "no idea"]


def _rows(res):
    keep = ("item_id", "model", "variant", "sample_index", "raw_response", "choice_index", "parse_error", "score")
    return sorted((tuple(str(r[k]) for k in keep) for r in res.rows))


def test_batched_run_stores_what_the_per_row_run_stores(tmp_path):
    cfg = BenchConfig(suite="sphere-top-v1", models=["m"], variants=["interesting", "tower"], samples=2,
                      temperature=0.7, chunk=10)
    results = {}
    for name in ("row", "batch"):
        with RunStore(tmp_path / f"{name}.db") as store:
            cache = RowOnlyCache() if name == "row" else store.response_cache()
            backend = ScriptedBackend(REPLIES, model="m", cycle=True)
            client = LLMClient("m", cache=cache, backend=backend, max_concurrency=1)
            log: list[str] = []
            store._conn.set_trace_callback(log.append)
            res = run_bench(cfg, store, clients={"m": client})
            store._conn.set_trace_callback(None)
            results[name] = (res, len(backend.calls), sum(s.startswith("COMMIT") for s in log))
    (row, row_calls, _), (batch, batch_calls, commits) = results["row"], results["batch"]
    assert row.new == batch.new == len(batch.rows) == 24 * 2 * 2
    assert row_calls == batch_calls == 96
    assert _rows(row) == _rows(batch)
    assert commits == -(-96 // 10)  # one store transaction per batch of 10, not one per answer


def test_resume_skips_stored_rows_and_the_cache_answers_a_new_bench(tmp_path):
    with RunStore(tmp_path / "b.db") as store:
        backend = ScriptedBackend(REPLIES, model="m", cycle=True)
        client = LLMClient("m", cache=store.response_cache(), backend=backend, max_concurrency=2)
        half = BenchConfig(suite="sphere-top-v1", models=["m"], variants=["interesting"])
        first = run_bench(half, store, clients={"m": client})
        assert first.new == 24 and len(backend.calls) == 24
        both = half.model_copy(update={"variants": ["interesting", "tower"]})
        second = run_bench(both, store, clients={"m": client})
        assert second.new == 24 and len(second.rows) == 48 and len(backend.calls) == 48
        stored = {(r["item_id"], r["variant"]): r["raw_response"] for r in first.rows}
        assert all(stored[(r["item_id"], r["variant"])] == r["raw_response"]
                   for r in second.rows if r["variant"] == "interesting")  # resumed rows were not rewritten
        other = both.model_copy(update={"notes": []})  # same bench: nothing to do
        assert run_bench(other, store, clients={"m": client}).new == 0
        fresh = both.model_copy(update={"permutations": 1})  # these items default to 1: a new id, same questions
        res = run_bench(fresh, store, clients={"m": client})
        assert res.bench_id != second.bench_id and res.new == 48 and len(backend.calls) == 48
        assert all(r["score"]["cached"] for r in res.rows)


def test_no_key_reaches_the_store_file(tmp_path):
    path = tmp_path / "b.db"
    with RunStore(path) as store:
        cache = store.response_cache()
        client = LLMClient("m", cache=cache, backend=ScriptedBackend(REPLIES, model="m", cycle=True),
                           api_key="sk-do-not-store-me", extra_headers={"Authorization": "Bearer sk-do-not-store-me"})
        res = run_bench(BenchConfig(suite="sphere-top-v1", models=["m"]), store, clients={"m": client})
        assert res.new == 24 and len(cache) == 24
        cache.close()
    for p in (path, tmp_path / "b.db-wal"):
        assert not p.exists() or b"sk-do-not-store-me" not in p.read_bytes()
