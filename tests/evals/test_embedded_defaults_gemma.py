"""Gemma 3 270M at its defaults, as a new user meets it: `run` and `bench` as CLI commands (issue 22's floor)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from llmscaffold.core.store import RunStore

GEMMA = "local/gemma3-270m"
pytestmark = [pytest.mark.slow, pytest.mark.local_model(GEMMA)]


def cli(*args: str, cwd) -> subprocess.CompletedProcess:
    """llmscaffold ARGS in a fresh interpreter, as a shell would run it."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.run([sys.executable, "-m", "llmscaffold.core.cli.main", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=1200)


def test_run_exp1_one_session_on_gemma_exits_0(tmp_path):
    db = tmp_path / "runs.db"
    proc = cli("run", "exp1", "--model", GEMMA, "--sessions", "1", "--db", str(db), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr and "llama_" not in proc.stderr  # no llama.cpp chatter either
    with RunStore(db) as store:
        (run,) = store.runs()
        steps = list(store.steps(run.run_id))
        calls = [c for _, _, c in store.model_calls(run.run_id)]
    assert run.config["model"] == GEMMA and run.config["max_tokens"] == 512 and run.config["mode"] == "arm"
    assert len(steps) == run.config["steps"] == 10
    assert calls and all(c.completion_tokens > 0 and c.error is None for c in calls)
    assert all(s.decision.action is not None for s in steps)  # the grammar: every answer parsed


def test_bench_sphere_top_on_gemma_exits_0(tmp_path):
    db, out = tmp_path / "bench.db", tmp_path / "report"
    proc = cli("bench", "sphere-top-v1", "--models", GEMMA, "--db", str(db), "--out", str(out), "--no-plot",
               cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert GEMMA in proc.stdout and "Traceback" not in proc.stderr
    row = next(line for line in proc.stdout.splitlines() if line.startswith(f"| {GEMMA} |"))
    assert "| 24 |" in row and "format ok" in proc.stdout  # every item answered
    assert any(out.iterdir())
