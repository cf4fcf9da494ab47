"""Run leases: one writer per run; a rival refuses in one line, a dead owner is taken over."""

from __future__ import annotations

import contextlib
import json
import re
import socket
import sqlite3
import subprocess
import sys
import time

import pytest

from llmscaffold.core.base.records import Decision, StepRecord
from llmscaffold.core.base.types import OutcomeStatus, Pose, SceneState, make_objects
from llmscaffold.core.cli.main import main
from llmscaffold.core.config import ExperimentConfig
from llmscaffold.core.runtime.experiment import run_experiment
from llmscaffold.core.store import RunStore
from llmscaffold.core.store.errors import LeaseLost, RunBusy

CFG = ExperimentConfig(objects="3 cubes + 1 sphere", policy="random", mode="symbolic", sessions=4, steps=5, seed=2)
BUSY = re.compile(r"run (\S+) is being written by pid (\d+) on (\S+); wait or pass --takeover")


def _cli(*argv: str) -> list[str]:
    return [sys.executable, "-m", "llmscaffold.core.cli.main", *argv]


def _one_line(err: str) -> str:
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


@pytest.fixture
def live_pid():
    """The pid of another live process (on this host)."""
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    yield proc.pid
    proc.kill()
    proc.wait()


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _hold(db: str, run_id: str, pid: int, host: str | None = None, beat: str = "2099-01-01T00:00:00+00:00") -> None:
    """Record a lease as another process would have."""
    conn = sqlite3.connect(db)
    with conn:
        conn.execute("INSERT OR REPLACE INTO run_leases VALUES (?, 'their-token', ?, ?, NULL, ?, ?)",
                     (run_id, pid, host or socket.gethostname(), beat, beat))
    conn.close()


def _interrupted(db: str, cfg: ExperimentConfig = CFG) -> str:
    with RunStore(db) as store:
        run_id = store.start_run(cfg)
        store.set_run_status(run_id, "interrupted")
    return run_id


def _step(run_id: str, session: int, step: int) -> StepRecord:
    state = SceneState(objects=make_objects(["cube", "cube"]),
                       poses=(Pose(position=(0.6, 0.0, 0.425)), Pose(position=(0.8, 0.0, 0.425))))
    return StepRecord(run_id=run_id, session_index=session, step=step, state_before=state, relations_before=[],
                      height_before=1, decision=Decision(action=None), status=OutcomeStatus.invalid,
                      state_after=state, relations_after=[], height_after=1, mode="symbolic")


def test_a_live_owner_blocks_a_dead_one_is_taken_over_and_takeover_forces(live_pid):
    run_id = _interrupted("l.db")
    _hold("l.db", run_id, live_pid)
    with RunStore("l.db") as store:
        with pytest.raises(RunBusy, match=BUSY.pattern):
            run_experiment(None, store, run_id=run_id, progress=False)
        assert store.sessions(run_id) == [] and store.run(run_id).status == "interrupted"  # nothing written
        with pytest.raises(RunBusy):
            store.start_session(run_id, 0, seed=1)  # not even by hand
        run_experiment(None, store, run_id=run_id, progress=False, takeover=True)
        assert store.run(run_id).status == "done"
    _hold("l.db", run_id, _dead_pid())  # a crashed owner: its resume takes over without asking
    with RunStore("l.db") as store:
        store.set_run_status(run_id, "interrupted")
        assert run_experiment(None, store, run_id=run_id, progress=False) == run_id
        assert store.execute("SELECT COUNT(*) FROM run_leases").fetchone() == (0,)  # released at the end


def test_another_hosts_lease_expires_without_heartbeat():
    run_id = _interrupted("h.db")
    _hold("h.db", run_id, 1, host="elsewhere.example", beat="2020-01-01T00:00:00+00:00")
    with RunStore("h.db") as store:
        run_experiment(None, store, run_id=run_id, progress=False)  # stale: taken over
    _hold("h.db", run_id, 1, host="elsewhere.example")
    with RunStore("h.db") as store, pytest.raises(RunBusy, match="pid 1 on elsewhere.example"):
        store.set_run_status(run_id, "running")


def test_a_writer_whose_lease_was_taken_over_stops_writing():
    run_id = _interrupted("t.db")
    first, second = RunStore("t.db"), RunStore("t.db")
    first.acquire_lease(run_id)
    first.start_session(run_id, 0, seed=1)
    first.add_step(_step(run_id, 0, 0))
    second.acquire_lease(run_id, takeover=True)  # (another process; here one process plays both)
    with pytest.raises(LeaseLost, match="taken over"):
        first.add_step(_step(run_id, 0, 1))
    with pytest.raises(LeaseLost):
        first.finish_session(run_id, 0, "failed", "boom")
    assert [s.status for s in second.sessions(run_id)] == ["running"] and second.sessions(run_id)[0].n_steps == 1
    first.close()
    second.close()


def _sessions(db: str, run_id: str) -> list[tuple]:
    conn = sqlite3.connect(db)
    try:
        return conn.execute("SELECT s.session_index, s.status, s.error, COUNT(t.step) FROM sessions s"
                            " LEFT JOIN steps t USING (run_id, session_index) WHERE s.run_id = ?"
                            " GROUP BY s.session_index ORDER BY s.session_index", (run_id,)).fetchall()
    finally:
        conn.close()


def _lease_appears(db: str, timeout: float = 120.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        try:
            conn = sqlite3.connect(db)
            try:
                if conn.execute("SELECT COUNT(*) FROM run_leases").fetchone()[0]:
                    return
            finally:
                conn.close()
        except sqlite3.OperationalError:  # not created yet
            pass
        time.sleep(0.01)
    raise AssertionError("no process took the run's lease")


@contextlib.contextmanager
def _writers_paused(db: str):
    """Hold the store's write lock: the lease holder waits at its next commit, readers go on."""
    conn = sqlite3.connect(db, isolation_level=None, timeout=30)
    conn.execute("BEGIN IMMEDIATE")
    try:
        yield
    finally:
        conn.execute("ROLLBACK")
        conn.close()


def _wait_any(procs: list[subprocess.Popen], timeout: float) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout and all(p.poll() is None for p in procs):
        time.sleep(0.02)


def test_two_processes_resuming_one_run_at_once():
    cfg = CFG.model_copy(update={"sessions": 100, "steps": 10, "seed": 9})
    run_id = _interrupted("live.db", cfg)
    argv = _cli("run", "--run", run_id, "--db", "live.db", "--no-progress")
    procs = [subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    _lease_appears("live.db")
    # The holder pauses at its next commit, so it cannot finish before the other has tried
    # (a refusal needs no write; one that reached its lease write refuses once this ends).
    with _writers_paused("live.db"):
        _wait_any(procs, timeout=20)
    results = [(p.wait(timeout=300), *p.communicate()) for p in procs]
    assert sorted(rc for rc, _, _ in results) == [0, 2], results
    (_, _, won_err), = [r for r in results if r[0] == 0]
    (_, _, lost_err), = [r for r in results if r[0] == 2]
    m = BUSY.search(_one_line(lost_err))
    assert m and m.group(1) == run_id and int(m.group(2)) in {p.pid for p in procs}
    assert "Traceback" not in won_err
    assert _sessions("live.db", run_id) == [(i, "done", None, 10) for i in range(100)]
    with RunStore("live.db") as store:
        assert store.run(run_id).status == "done"
        assert store.execute("SELECT COUNT(*) FROM run_leases").fetchone() == (0,)
        got = [(s.session_index, s.step, s.state_after.state_id) for s in store.steps(run_id) if s.session_index < 3]
    with RunStore("ref.db") as ref:  # the same as an uninterrupted run (session seeds do not depend on the count)
        ref_id = run_experiment(cfg.model_copy(update={"sessions": 3}), ref, progress=False)
        assert got == [(s.session_index, s.step, s.state_after.state_id) for s in ref.steps(ref_id)]


def test_resume_while_the_first_process_still_runs_is_refused():
    flags = ["run", "--policy", "random", "--mode", "symbolic", "--sessions", "100", "--seed", "9",
             "--db", "r.db", "--no-progress", "--json"]
    first = subprocess.Popen(_cli(*flags), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _lease_appears("r.db")
    with _writers_paused("r.db"):  # `$R & sleep 1.5; $R --resume`, without depending on the timing
        second = subprocess.run(_cli(*flags, "--resume"), capture_output=True, text=True, timeout=25)
    out, err = first.communicate(timeout=300)
    assert first.returncode == 0, err
    assert second.returncode == 2 and BUSY.search(_one_line(second.stderr))
    summary = json.loads(out)
    assert _sessions("r.db", summary["run_id"]) == [(i, "done", None, 10) for i in range(100)]


def test_export_of_a_run_still_being_written_says_so(capsys, live_pid):
    with RunStore("x.db") as store:
        run_id = run_experiment(CFG, store, progress=False)
        store.set_run_status(run_id, "running")
    _hold("x.db", run_id, live_pid)
    assert main(["export", "--db", "x.db", "--run", run_id, "--out", "x.jsonl"]) == 0
    line = _one_line(capsys.readouterr().err)
    assert f"run {run_id} is still being written by pid {live_pid}" in line
    assert {json.loads(r)["run_status"] for r in open("x.jsonl")} == {"running"}
    _hold("x.db", run_id, _dead_pid())  # its writer died: the run is interrupted, not running
    assert main(["export", "--db", "x.db", "--run", run_id, "--out", "x.jsonl", "--json"]) == 0
    out, err = capsys.readouterr()
    assert "interrupted" in _one_line(err) and "--db x.db" in err and json.loads(out)["status"] == "interrupted"
    assert {json.loads(r)["run_status"] for r in open("x.jsonl")} == {"interrupted"}
    with RunStore("x.db") as store:
        store.set_run_status(run_id, "done")
    assert main(["export", "--db", "x.db", "--run", run_id, "--out", "x.jsonl"]) == 0
    assert capsys.readouterr().err == ""
    assert {json.loads(r)["run_status"] for r in open("x.jsonl")} == {"done"}


def test_a_pooled_run_is_written_by_its_driver_under_its_lease():
    with RunStore("p.db") as store:
        run_id = run_experiment(CFG, store, workers=2, progress=False)
        assert store.run(run_id).status == "done" and store.run(run_id).n_steps == 20
