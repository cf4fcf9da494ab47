"""llama.cpp's own OpenAI-compatible server (python -m llama_cpp.server, serving SmolLM2) driven through
LiteLLM from the CLI: run in JSON mode, a cached re-run, bench, and a server killed mid-run then resumed."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from llmscaffold.core.store import RunStore
from record_helpers import strip_timings

pytestmark = [pytest.mark.slow, pytest.mark.local_model]
pytest.importorskip("uvicorn", reason="llama.cpp's server needs llama-cpp-python[server] (the dev extra)")

MODEL = "openai/smollm2"
POSTED = re.compile(r'"POST /v1/chat/completions HTTP/1\.1" (\d+)')


class LlamaServer:
    """python -m llama_cpp.server on a loopback port, its log in a file; killed and restarted at will."""

    def __init__(self, gguf: Path, log: Path) -> None:
        self.gguf, self.log = gguf, log
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            self.port = s.getsockname()[1]
        self.url = f"http://127.0.0.1:{self.port}/v1"
        self.proc: subprocess.Popen | None = None

    def start(self) -> None:
        out = open(self.log, "a")
        self.proc = subprocess.Popen([sys.executable, "-m", "llama_cpp.server", "--model", str(self.gguf),
                                      "--host", "127.0.0.1", "--port", str(self.port)], stdout=out, stderr=out)
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline:
            assert self.proc.poll() is None, self.log.read_text()[-2000:]
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=1):
                    return
            except OSError:
                time.sleep(0.3)
        raise AssertionError("llama.cpp's server did not start in 180 s")

    def kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait(timeout=30)

    def statuses(self) -> list[int]:
        """The HTTP status of every chat-completions request the server answered, in order."""
        return [int(m.group(1)) for m in POSTED.finditer(self.log.read_text(errors="replace"))]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    from llmscaffold.backends.local import resolve_model_path

    srv = LlamaServer(resolve_model_path("local/smollm2"), tmp_path_factory.mktemp("llama-server") / "server.log")
    srv.start()
    yield srv
    srv.kill()


def run_args(server: LlamaServer, db: Path) -> list[str]:
    # one short session of exp1's real prompts, the answers asked for as JSON
    return ["run", "exp1", "--model", MODEL, "--api-base", server.url, "--sessions", "1", "--steps", "3",
            "--mode", "symbolic", "--policy-option", "structured=true", "--db", str(db), "--no-progress"]


def cli(args: list[str], cwd: Path, wait: bool = True):
    argv = [sys.executable, "-m", "llmscaffold.core.cli.main", *args]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    if not wait:
        return subprocess.Popen(argv, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=900)


def records(db: Path, which: int = -1) -> tuple[str, list[dict]]:
    """A run's id and its step records without ids and timings (the latest run by default)."""
    with RunStore(db) as store:
        run = store.runs()[which]
        return run.run_id, [strip_timings(json.loads(s.model_dump_json())) for s in store.steps(run.run_id)]


@pytest.fixture(scope="module")
def reference(server, tmp_path_factory):
    """An uninterrupted run through the server: (its store, the process)."""
    db = tmp_path_factory.mktemp("reference") / "ref.db"
    proc = cli(run_args(server, db), db.parent)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return db, proc


def test_run_in_json_mode_falls_back_to_json_object_and_records_it(server, reference):
    db, proc = reference
    assert "refused response_format json_schema" in proc.stderr and "Traceback" not in proc.stderr
    _, steps = records(db)
    assert len(steps) == 3
    calls = [c for s in steps for c in s["decision"]["calls"]]
    assert calls and all(c["response_format"] == "json_object" and c["error"] is None for c in calls)
    assert all(s["decision"]["action"] is not None for s in steps)
    # the server refused json_schema once, then answered every call asked with json_object
    assert server.statuses()[:1] == [500] and server.statuses()[1:].count(500) == 0


def test_a_cached_rerun_asks_the_server_nothing(server, reference):
    db, _ = reference
    before = len(server.statuses())
    proc = cli(run_args(server, db), db.parent)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert len(server.statuses()) == before
    _, steps = records(db)
    assert all(c["cached"] for s in steps for c in s["decision"]["calls"])


def test_bench_through_the_server(server, reference, tmp_path):
    db, _ = reference
    run_id, _ = records(db)
    suite = tmp_path / "suite.jsonl"
    frozen = cli(["bench", "--freeze", str(suite), "--db", str(db), "--run", run_id, "--limit", "2"], tmp_path)
    assert frozen.returncode == 0, frozen.stderr[-3000:]
    before = len(server.statuses())
    proc = cli(["bench", str(suite), "--models", MODEL, "--api-base", server.url, "--db", str(tmp_path / "b.db"),
                "--out", str(tmp_path / "report"), "--no-plot"], tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert MODEL in proc.stdout and "2 new answers" in proc.stdout
    assert server.statuses()[before:] == [200, 200]


def test_server_killed_mid_run_then_resumed_gives_the_uninterrupted_records(server, reference, tmp_path):
    db = tmp_path / "killed.db"
    proc = cli(run_args(server, db), tmp_path, wait=False)
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            with sqlite3.connect(db) as conn:
                if conn.execute("SELECT COUNT(*) FROM steps").fetchone()[0] >= 1:
                    break
        except sqlite3.Error:  # the store is not made yet
            pass
        time.sleep(0.2)
    server.kill()  # after the first step, while the run goes on
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 2 and "cannot reach the server" in err and "--resume" in err, err[-3000:]
    run_id, partial = records(db)
    assert 1 <= len(partial) < 3
    server.start()
    resumed = cli(["run", "--resume", "--run", run_id, "--db", str(db), "--no-progress"], tmp_path)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert records(db)[1] == records(reference[0], which=0)[1]  # the first run there, before the cached one
