"""Sessions on Ray: records as local, killed workers and driver lose nothing, a lost cluster, one rate limit."""

from __future__ import annotations

import contextlib
import os
import signal
import sqlite3
import subprocess
import sys
import time

import pytest

from llmscaffold.backends import LoopbackServer
from llmscaffold.backends.ratelimit import RateLimit
from llmscaffold.core.base.types import UserError
from llmscaffold.core.config import make_config
from llmscaffold.core.runtime.executors import make_executor
from llmscaffold.core.runtime.experiment import run_experiment
from llmscaffold.core.store import RunStore
from record_helpers import KillingReplies, strip_timings

ray = pytest.importorskip("ray")

from llmscaffold.core.runtime.ray_executor import RayExecutor  # noqa: E402



@pytest.fixture
def cluster(ray_cluster):
    """The session's local Ray cluster (tests/conftest.py)."""
    return ray_cluster


def _records(path, run_id) -> list[dict]:
    with RunStore(path) as store:
        assert store.run(run_id).status == "done"
        return [strip_timings(r.model_dump(mode="json")) for r in store.steps(run_id)]


def _run(path, config, **kw) -> str:
    with RunStore(path) as store:
        return run_experiment(config, store, progress=False, **kw)


def test_an_unreachable_cluster_is_one_line_and_records_nothing(tmp_path):
    config = make_config(None, policy="random", sessions=1, steps=1, mode="symbolic")
    with RunStore(tmp_path / "x.db") as store:
        ex = RayExecutor(address="127.0.0.1:1")
        with pytest.raises(UserError, match="cannot reach the Ray cluster at 127.0.0.1:1"):
            run_experiment(config, store, executor=ex, progress=False)
        assert store.runs() == []


def test_executor_flags_are_checked():
    with pytest.raises(UserError, match="--executor ray"):
        make_executor("local", 2, address="auto")
    with pytest.raises(UserError, match="HOST:PORT"):
        RayExecutor(address="nonsense").prepare()


@pytest.mark.slow  # a local Ray cluster (shared by the session's Ray tests) and its workers
def test_same_records_as_a_single_process_and_the_local_pool(cluster, tmp_path):
    config = make_config(None, policy="random", sessions=4, steps=4, mode="symbolic", seed=7)
    one = _records(tmp_path / "one.db", _run(tmp_path / "one.db", config))
    pool = _records(tmp_path / "pool.db", _run(tmp_path / "pool.db", config, workers=2))
    on_ray = _records(tmp_path / "ray.db", _run(tmp_path / "ray.db", config, executor=RayExecutor(workers=2)))
    assert len(one) == 16
    assert on_ray == one == pool


def _llm_config(url: str, sessions: int = 3, steps: int = 4):
    return make_config(None, policy="llm", model="openai/loopback", sessions=sessions, steps=steps,
                       mode="symbolic", seed=1, candidates=4,
                       policy_options={"client_options": {"api_base": url, "retries": 0}})


def windows_ok(times: list[float], cap: int, window: float) -> bool:
    """No sliding window of `window` seconds, starting at any arrival, holds more than cap."""
    return all(sum(1 for u in times if t <= u < t + window) <= cap for t in times)


@pytest.mark.slow
def test_a_ray_run_against_a_loopback_server_under_one_rate_limit_survives_killed_workers(
        cluster, tmp_path, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test")
    ex = RayExecutor(workers=2)
    log = KillingReplies(lambda messages: "Selected action is : 2", workers=ex)
    with LoopbackServer(reply=log.reply) as server:
        config = _llm_config(server.url)
        plain = _records(tmp_path / "plain.db", _run(tmp_path / "plain.db", config))
        log.arrivals.clear()
        log.kill_at = 3
        # a 1.5 s window stands in for the minute: 6 requests per window across both workers
        killed = _records(tmp_path / "killed.db", _run(tmp_path / "killed.db", config, executor=ex,
                                                       rate_limit=RateLimit(rpm=6, window_s=1.5)))
    assert log.killed and ex.retried >= 1  # a worker died mid-session and its session ran again
    assert len(plain) == 12
    assert killed == plain  # nothing lost, nothing repeated, same answers
    assert len(log.arrivals) >= 12 and windows_ok(log.arrivals, 6, 1.5)
    assert max(log.arrivals) - min(log.arrivals) >= 1.5  # the limit made the workers wait
    with RunStore(tmp_path / "killed.db") as store:  # the workers' answers reached the driver's cache
        assert len(store.response_cache()) >= 1


def _steps(db) -> int:
    try:
        with contextlib.closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True)) as conn:
            return conn.execute("SELECT COUNT(*) FROM steps").fetchone()[0]
    except sqlite3.Error:  # not created yet
        return 0


def _until(proc, db, n: int) -> None:
    """Wait until the store holds n steps (the driver must still be running then)."""
    deadline = time.monotonic() + 120
    while _steps(db) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.05)


@pytest.mark.slow
def test_a_killed_driver_resumes_and_a_lost_cluster_is_one_line_and_resumable(cluster, head_node, tmp_path):
    head, address = head_node
    db = tmp_path / "k.db"
    config = make_config(None, policy="random", sessions=12, steps=4, mode="kinematic", seed=5)
    cli = [sys.executable, "-m", "llmscaffold.core.cli.main", "run", "--db", str(db), "--no-progress",
           "--executor", "ray", "--address", address]
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    first = subprocess.Popen(cli + ["--policy", "random", "--sessions", "12", "--steps", "4", "--mode", "kinematic",
                                    "--seed", "5"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    _until(first, db, 4)
    first.kill()  # kill -9 of the driver mid-run
    first.wait()
    with RunStore(db) as store:
        (run,) = store.runs()
    second = subprocess.Popen(cli + ["--resume", "--run", run.run_id], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=env)
    _until(second, db, _steps(db) + 4)  # it took the dead driver's lease over and went on
    os.killpg(head.pid, signal.SIGKILL)  # the whole cluster goes: head, raylet, workers
    _, err = second.communicate(timeout=120)
    assert second.returncode == 2
    (line,) = err.strip().splitlines()  # one line, no traceback
    assert f"lost the Ray cluster at {address}" in line and f"--resume --run {run.run_id}" in line
    kept = _steps(db)
    assert 8 <= kept < 48
    # resumed on another cluster (this session's), the records are those of an uninterrupted run
    resumed = _records(db, _run(db, None, run_id=run.run_id, executor=RayExecutor(workers=2)))
    assert resumed == _records(tmp_path / "plain.db", _run(tmp_path / "plain.db", config))


def test_help_does_not_import_ray():
    code = ("import sys; from llmscaffold.core.cli.main import build_parser; build_parser().format_help();"
            "import llmscaffold.core.runtime.executors; print('ray' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
