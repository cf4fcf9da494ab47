"""Hostile faults of the local pool: a driver killed with -9 leaves no worker behind, and resumes the same."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from llmscaffold.core.config import ExperimentConfig
from llmscaffold.core.runtime.experiment import run_experiment
from llmscaffold.core.store import RunStore
from record_helpers import committed_steps, strip_timings

ARGS = ["--objects", "4 cubes", "--policy", "random", "--mode", "kinematic", "--sessions", "6", "--steps", "3",
        "--seed", "5"]


def _children(pid: int) -> list[int]:
    """Process ids whose parent is pid (from /proc)."""
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rpartition(")")[2].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(entry.name))
    return out


def _alive(pid: int) -> bool:
    """Whether pid is a live process (a zombie waiting to be reaped is not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")



def _records(db: Path, run_id: str | None = None) -> list:
    with RunStore(db) as store:
        run_id = run_id or store.runs()[-1].run_id
        return [strip_timings(r.model_dump(mode="json")) for r in store.steps(run_id)]


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc")
def test_kill_9_of_the_driver_ends_its_workers_and_resume_completes_the_same(tmp_path):
    db = tmp_path / "k.db"
    cli = [sys.executable, "-m", "llmscaffold.core.cli.main", "run", *ARGS, "--db", str(db), "--no-progress"]
    driver = subprocess.Popen([*cli, "--workers", "2"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while committed_steps(db) < 2:  # mid-run: workers busy, sessions unfinished
            assert driver.poll() is None, driver.stderr.read().decode()
            assert time.monotonic() < deadline, "the run recorded no steps"
            time.sleep(0.05)
        workers = _children(driver.pid)
        assert len(workers) >= 2
        driver.send_signal(signal.SIGKILL)
        driver.wait()
        gone_by = time.monotonic() + 5
        while any(map(_alive, workers)) and time.monotonic() < gone_by:
            time.sleep(0.1)
        left = [w for w in workers if _alive(w)]
    finally:
        for w in _children(driver.pid):
            os.kill(w, signal.SIGKILL)
        if driver.poll() is None:
            driver.kill()
    for w in left:  # none of our own left behind, whatever the outcome
        os.kill(w, signal.SIGKILL)
    assert not left, f"worker(s) {left} still running 5 s after the driver was killed"
    assert committed_steps(db) < 18, "the run finished before the kill: nothing was tested"

    resumed = subprocess.run([*cli, "--workers", "2", "--resume", "--takeover"], capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    whole = tmp_path / "whole.db"
    cfg = ExperimentConfig(objects="4 cubes", policy="random", mode="kinematic", sessions=6, steps=3, seed=5)
    with RunStore(whole) as store:
        run_experiment(cfg, store, progress=False)
    assert _records(db) == _records(whole)


def test_every_worker_count_is_capped_at_the_work_and_the_machine(tmp_path, capsys):
    from llmscaffold.core.cli.main import main
    from llmscaffold.core.runtime.workers import usable_cpus
    from llmscaffold.evals.report.replay_frames import workers_for

    # view and replay ask workers_for; a run's pool asks the same helper
    assert workers_for(5, 1000) <= min(5, usable_cpus())
    assert workers_for(10_000, 100_000) == usable_cpus()
    assert main(["run", "--objects", "3 cubes", "--policy", "oracle", "--mode", "symbolic", "--sessions", "1",
                 "--steps", "2", "--db", "r.db", "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["replay", "--db", "r.db", "--out", str(tmp_path / "r.gif"), "--size", "160x120",
                 "--workers", "1000"]) == 0
    line = capsys.readouterr().out
    n = int(line.split(" process(es)")[0].rpartition(", ")[2])
    assert 1 <= n <= usable_cpus(), line


def test_the_resume_hint_of_a_failed_pool_run_keeps_its_workers(capsys):
    from llmscaffold.core.cli.main import main

    assert main(["run", "--objects", "3 cubes", "--mode", "symbolic", "--sessions", "2", "--steps", "1",
                 "--model", "failing", "--workers", "2", "--db", "f.db", "--no-progress"]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    hint = line.split("`")[1]
    assert hint.startswith("llmscaffold run --resume --run ") and hint.endswith("--db f.db --workers 2")
