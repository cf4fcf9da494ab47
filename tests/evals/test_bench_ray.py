"""`bench --executor ray`: the same rows as a local bench, a killed worker, one rate limit, the CLI."""

from __future__ import annotations

import os
import signal
import time

import pytest

from llmscaffold.backends import LoopbackServer
from llmscaffold.backends.ratelimit import RateLimit
from llmscaffold.core.cli.main import main
from llmscaffold.core.store import RunStore
from llmscaffold.evals.bench.runner import BenchConfig, make_clients, run_bench
from record_helpers import KillingReplies

pytest.importorskip("ray")

from llmscaffold.evals.bench.ray_bench import RayBench  # noqa: E402



def _sphere_on_top(messages) -> str:
    """An answer that depends on the question: the sphere-on-top candidate, or (for some) no choice."""
    if len(messages[-1]["content"]) % 3 == 0:
        return "I would rather not choose"  # unparsable: a parse-error row is compared too
    for line in messages[-1]["content"].splitlines():
        if "sphere on top of" in line and " ) " in line:
            return "Selected action is : " + line.split(" )")[0]
    return "Selected action is : 1"


def _rows(store, bench_id) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "created"} for r in store.bench_results(bench_id)]


def _paid(rows) -> list[dict]:
    """Rows without score.cached: an answer a killed worker had sent is a cache hit when its shard is asked again."""
    return [{**r, "score": {k: v for k, v in r["score"].items() if k != "cached"}} for r in rows]


def _reused(rows, local_rows) -> int:
    """How many rows came from the cache where the uninterrupted local bench paid (never the other way)."""
    flips = [(r["score"]["cached"], lr["score"]["cached"]) for r, lr in zip(rows, local_rows)
             if r["score"]["cached"] != lr["score"]["cached"]]
    assert all(ray for ray, _ in flips), flips
    return len(flips)


def _bench(path, url, executor=None):
    config = BenchConfig(suite="sphere-top-v1", models=["openai/loopback"], chunk=16)
    with RunStore(path) as store:
        clients = make_clients(config.models, cache=store.response_cache(), api_base=url)
        result = run_bench(config, store, clients=clients, executor=executor)
        return result, _rows(store, result.bench_id)


@pytest.fixture
def server(ray_cluster, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test")
    log = KillingReplies(_sphere_on_top)
    with LoopbackServer(reply=log.reply) as srv:
        srv.log = log
        yield srv


@pytest.mark.slow  # a local Ray cluster, and workers started again after the kill
def test_ray_bench_rows_equal_the_local_bench_under_one_rate_limit_with_killed_workers(server, tmp_path):
    local, local_rows = _bench(tmp_path / "local.db", server.url)
    assert local.new == 24 and not local.failures
    assert {r["parse_error"] is None for r in local_rows} == {True, False}  # both kinds of rows compared
    log = server.log
    log.arrivals.clear()
    # 12 requests per 1.5-second window across both workers (the minute scaled down; the same check)
    with RayBench(workers=2, api_base=server.url, rate_limit=RateLimit(rpm=12, window_s=1.5)) as bench:
        log.workers, log.kill_at = bench, 6
        on_ray, ray_rows = _bench(tmp_path / "ray.db", server.url, executor=bench)
    assert log.killed and bench.retried >= 1  # workers died mid-shard; their shards were asked again
    assert on_ray.new == 24 and not on_ray.failures and on_ray.bench_id == local.bench_id
    # same rows, same order: only ids and timings differ, and the answers the killed workers had sent are hits
    assert _paid(ray_rows) == _paid(local_rows)
    _reused(ray_rows, local_rows)
    t = sorted(log.arrivals)
    assert len(t) >= 24 and max(sum(1 for u in t if a <= u < a + 1.5) for a in t) <= 12  # every window
    assert t[-1] - t[0] >= 1.5  # the limit made the workers wait
    with RunStore(tmp_path / "ray.db") as store:  # the workers' answers reached the driver's cache
        cached = len(store.response_cache())
    with RunStore(tmp_path / "local.db") as store:
        assert cached == len(store.response_cache()) >= 12


@pytest.mark.slow
def test_the_cli_runs_a_physics_verified_bench_on_ray_as_locally_and_resumes(server, capsys):
    base = ["bench", "sphere-top-v1", "--models", "openai/loopback", "--api-base", server.url, "--no-plot",
            "--verify", "physics"]
    assert main(base + ["--db", "l.db", "--out", "local"]) == 0
    local = capsys.readouterr().out
    server.log.arrivals.clear()
    ray_argv = base + ["--db", "c.db", "--out", "out", "--executor", "ray", "--workers", "2", "--rpm", "600"]
    assert main(ray_argv) == 0
    on_ray = capsys.readouterr().out
    assert "24 new answers" in on_ray
    # the same report (table, best model) and the same physics count, the workers' counts summed
    assert on_ray.split("\n24 new answers")[0] == local.split("\n24 new answers")[0].replace("local/", "out/")
    physics = [ln for ln in local.splitlines() if ln.startswith("physics:")]
    assert physics and physics == [ln for ln in on_ray.splitlines() if ln.startswith("physics:")]
    assert main(ray_argv) == 0
    assert "0 new answers, 24 already recorded" in capsys.readouterr().out
    assert len(server.log.arrivals) == 24  # the second run asked nothing


def test_bench_executor_flags_are_checked(capsys):
    base = ["bench", "sphere-top-v1", "--models", "echo", "--db", "f.db"]
    assert main(base + ["--workers", "2"]) == 2
    assert "--workers is for --executor ray" in capsys.readouterr().err
    assert main(base + ["--address", "auto"]) == 2
    assert "--executor ray" in capsys.readouterr().err
    assert main(base + ["--executor", "ray", "--address", "127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "cannot reach the Ray cluster at 127.0.0.1:1" in err


@pytest.mark.slow
def test_a_bench_that_loses_its_cluster_is_one_line_and_the_same_command_continues(server, head_node, tmp_path):
    import subprocess
    import sys

    head, address = head_node
    local, local_rows = _bench(tmp_path / "local.db", server.url)
    log = server.log
    log.arrivals.clear()

    def kill_head(messages):  # at the 20th request: the second batch (the first one's 16 rows are stored)
        with log._lock:
            log.arrivals.append(time.monotonic())
            n = len(log.arrivals)
        if n == 20:
            os.killpg(head.pid, signal.SIGKILL)  # the whole cluster: head, raylet, workers
        return _sphere_on_top(messages)

    server.reply = kill_head
    db = tmp_path / "b.db"
    argv = [sys.executable, "-m", "llmscaffold.core.cli.main", "bench", "sphere-top-v1", "--models", "openai/loopback",
            "--api-base", server.url, "--db", str(db), "--out", str(tmp_path / "out"), "--no-plot",
            "--executor", "ray", "--address", address, "--concurrency", "1"]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=180,
                          env=dict(os.environ, OPENAI_API_KEY="sk-test", RAY_USAGE_STATS_ENABLED="0"))
    assert done.returncode == 2, done.stderr
    (line,) = done.stderr.strip().splitlines()  # one line, no traceback
    assert f"lost the Ray cluster at {address}" in line and "run the same command again" in line
    with RunStore(db) as store:
        assert len(store.bench_results(local.bench_id)) == 16  # the first batch is kept
    server.reply = log.reply
    log.arrivals.clear()
    with RayBench(workers=2, api_base=server.url) as bench:  # again, on another cluster (this session's)
        again, rows = _bench(db, server.url, executor=bench)
    assert again.new == 8 and len(log.arrivals) <= 8  # only what was not stored is asked
    assert _paid(rows) == _paid(local_rows)
    assert _reused(rows, local_rows) == 8 - len(log.arrivals)  # the lost batch's answers that arrived were kept


def _count(db, table: str) -> int:
    import sqlite3

    try:
        with sqlite3.connect(db) as conn:
            return conn.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0]
    except sqlite3.OperationalError:  # not made yet
        return 0


@pytest.mark.slow  # a local Ray cluster
def test_a_ray_shard_commits_each_answer_as_it_arrives_so_a_kill_repays_only_the_calls_in_flight(
        ray_cluster, tmp_path, monkeypatch):
    import itertools
    import threading

    monkeypatch.setenv("OPENAI_API_KEY", "sk-test")
    release, seen = threading.Event(), itertools.count()

    def reply(messages) -> str:
        if next(seen) == 0:  # the shard's first question is in flight until the test has looked
            release.wait(120)
        return "Selected action is : 1"

    db, done = tmp_path / "s.db", {}
    config = BenchConfig(suite="sphere-top-v1", models=["openai/loopback"], chunk=16)
    with LoopbackServer(reply=reply) as server, RayBench(workers=1, api_base=server.url) as bench:
        def drive() -> None:
            with RunStore(db) as store:
                clients = make_clients(config.models, cache=store.response_cache(), api_base=server.url)
                done["result"] = run_bench(config, store, clients=clients, executor=bench)

        driver = threading.Thread(target=drive)
        driver.start()
        try:
            deadline = time.monotonic() + 30  # within the 60 s read timeout, after which it would be asked again
            while _count(db, "llm_responses") < 15 and time.monotonic() < deadline:
                time.sleep(0.05)
            cached, rows = _count(db, "llm_responses"), _count(db, "bench_results")
        finally:
            release.set()
            driver.join(120)
    # one shard of 16 questions: the 15 answered are stored while the 16th is still asked
    assert cached == 15 and rows == 0, (cached, rows)
    assert done["result"].new == 24 and not done["result"].failures
