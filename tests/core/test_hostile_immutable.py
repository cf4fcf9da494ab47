"""A store made immutable mid-run (chattr +i): one line and exit 2, never SIGBUS; chattr -i and --resume continue."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time

import pytest

from record_helpers import committed_steps

CLI = [sys.executable, "-m", "llmscaffold.core.cli.main", "run", "--objects", "4 cubes", "--policy", "random",
       "--mode", "kinematic", "--sessions", "6", "--steps", "3", "--seed", "4", "--no-progress"]


def _chattr(flag: str, *paths) -> bool:
    if shutil.which("chattr") is None:
        return False
    return subprocess.run(["chattr", flag, *map(str, paths)], capture_output=True).returncode == 0



@pytest.mark.slow
def test_a_store_made_immutable_mid_run_is_one_line_not_sigbus(tmp_path):
    probe = tmp_path / "probe"
    probe.write_text("x")
    if not _chattr("+i", probe):
        pytest.skip("chattr +i does not work here (needs root and a filesystem with the flag)")
    _chattr("-i", probe)
    db = tmp_path / "s.db"
    files = [db, tmp_path / "s.db-wal", tmp_path / "s.db-shm"]
    run = subprocess.Popen([*CLI, "--db", str(db)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while committed_steps(db) < 3:
            assert run.poll() is None and time.monotonic() < deadline, run.stderr.read()
            time.sleep(0.05)
        assert _chattr("+i", *files)
        _, err = run.communicate(timeout=120)
    finally:
        _chattr("-i", *files)
        if run.poll() is None:
            run.kill()
    assert run.returncode == 2, f"exit {run.returncode} (135 is SIGBUS): {err}"
    (line,) = err.strip().splitlines()
    assert "immutable" in line and "chattr -i" in line and "--resume" in line
    resumed = subprocess.run([*CLI, "--db", str(db), "--resume", "--takeover"], capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert committed_steps(db) == 18
