"""Hostile Ray: an address that is not a Ray head is one line in seconds; a real two-node cluster (`ray start`)
loses a worker (one line) and its head, and the printed hint resumes the run on it to the same records."""

from __future__ import annotations

import os
import shlex
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from llmscaffold.backends import LoopbackServer
from record_helpers import committed_steps

pytest.importorskip("ray")


def _run_at(address: str, tmp_path) -> tuple[int, str, float]:
    cli = [sys.executable, "-m", "llmscaffold.core.cli.main", "run", "--policy", "random", "--mode", "symbolic",
           "--sessions", "2", "--steps", "1", "--no-progress", "--db", str(tmp_path / "r.db"),
           "--executor", "ray", "--address", address]
    t0 = time.monotonic()
    try:
        done = subprocess.run(cli, capture_output=True, text=True, timeout=60,
                              env=dict(os.environ, RAY_USAGE_STATS_ENABLED="0"))
    except subprocess.TimeoutExpired:
        pytest.fail(f"--address {address} (not Ray) was still waiting after 60 s")
    return done.returncode, done.stderr, time.monotonic() - t0


def test_an_http_server_at_the_address_is_one_line(tmp_path):
    with LoopbackServer() as server:
        rc, err, took = _run_at(f"127.0.0.1:{server.port}", tmp_path)
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    assert "is not a Ray head node" in err and "Traceback" not in err
    assert took < 30


def test_a_silent_listener_at_the_address_is_one_line(tmp_path):
    with socket.create_server(("127.0.0.1", 0)) as silent:  # accepts (the kernel does), never answers
        rc, err, took = _run_at(f"127.0.0.1:{silent.getsockname()[1]}", tmp_path)
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    assert "is not a Ray head node" in err and "Traceback" not in err
    assert took < 30



def _until(proc, db, n: int) -> None:
    deadline = time.monotonic() + 180
    while committed_steps(db) < n:
        assert proc.poll() is None, proc.communicate()[1]
        assert time.monotonic() < deadline, f"fewer than {n} steps after 180 s"
        time.sleep(0.05)


def _session_workers() -> list[int]:
    """Ray worker processes running a session task now (their process title says so)."""
    out = []
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and b"_session_task" in (entry / "cmdline").read_bytes():
                out.append(int(entry.name))
        except OSError:
            continue
    return out


@pytest.mark.slow
def test_a_two_node_cluster_loses_a_worker_and_its_head_and_the_printed_hint_resumes_it_the_same(tmp_path):
    from conftest import RayNode, free_port

    from llmscaffold.core.config import make_config
    from llmscaffold.core.runtime.experiment import run_experiment
    from llmscaffold.core.store import RunStore
    from record_helpers import strip_timings

    port = free_port()
    head, second = RayNode(port), None
    db, nodes = tmp_path / "k.db", []
    try:
        second = RayNode(port, head=False)  # a second node, its own temp dir: sessions run on both
        nodes = [head, second]
        cli = [sys.executable, "-m", "llmscaffold.core.cli.main"]
        run = subprocess.Popen([*cli, "run", "--policy", "random", "--sessions", "8", "--steps", "3", "--mode",
                                "kinematic", "--seed", "5", "--db", str(db), "--no-progress", "--executor", "ray",
                                "--address", head.address, "--workers", "2"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env=dict(os.environ, RAY_USAGE_STATS_ENABLED="0"))
        _until(run, db, 2)
        deadline = time.monotonic() + 60
        while not (busy := _session_workers()):
            assert time.monotonic() < deadline, "no Ray worker runs a session"
            time.sleep(0.05)
        os.kill(busy[0], signal.SIGKILL)  # a worker dies mid-session: replaced, with one line
        _until(run, db, committed_steps(db) + 3)
        head.stop()  # the head goes: the run stops, resumable
        _, err = run.communicate(timeout=120)
        assert run.returncode == 2
        lines = err.strip().splitlines()
        assert any(ln.startswith("ray: the worker running session") for ln in lines), err
        (lost,) = [ln for ln in lines if "lost the Ray cluster" in ln]
        hint = lost.split("`")[1]
        assert f"--executor ray --address {head.address} --workers 2" in hint
        assert 3 <= committed_steps(db) < 24
        second.stop()
        nodes = [head := RayNode(port)]  # the cluster is back at its address
        argv = shlex.split(hint)
        assert argv[0] == "llmscaffold"
        resumed = subprocess.run([*cli, *argv[1:], "--no-progress", "--takeover"], capture_output=True, text=True,
                                 timeout=300, env=dict(os.environ, RAY_USAGE_STATS_ENABLED="0"))
        assert resumed.returncode == 0, resumed.stderr
    finally:
        for node in nodes or [head]:
            node.stop()
    config = make_config(None, policy="random", sessions=8, steps=3, mode="kinematic", seed=5)
    with RunStore(tmp_path / "plain.db") as store:
        plain = run_experiment(config, store, progress=False)
        want = [strip_timings(r.model_dump(mode="json")) for r in store.steps(plain)]
    with RunStore(db) as store:
        (rec,) = store.runs()
        assert rec.status == "done"
        assert [strip_timings(r.model_dump(mode="json")) for r in store.steps(rec.run_id)] == want
