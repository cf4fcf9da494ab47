"""Helpers shared by the executor tests: records without timings, steps counted from outside, a reply that kills a worker."""

from __future__ import annotations

import os
import signal
import sqlite3
import threading
import time
from typing import Any, Callable

TIMINGS = {"run_id", "policy_s", "exec_s", "latency_s", "wall_s"}
"""Fields that differ between equal runs: ids and timings."""


def strip_timings(value: Any) -> Any:
    """A record's JSON form without ids and timings, for comparing runs."""
    if isinstance(value, dict):
        return {k: strip_timings(v) for k, v in value.items() if k not in TIMINGS}
    if isinstance(value, list):
        return [strip_timings(v) for v in value]
    return value


class KillingReplies:
    """Loopback replies that log their arrival times and, at request kill_at, SIGKILL a running worker."""

    def __init__(self, answer: Callable[[Any], str], kill_at: int = 0, workers: Any = None) -> None:
        self.answer, self.kill_at, self.workers = answer, kill_at, workers
        self.arrivals: list[float] = []
        self.killed: list[int] = []
        self._lock = threading.Lock()

    def reply(self, messages) -> str:
        with self._lock:  # the server's own clock: what a provider would count
            self.arrivals.append(time.monotonic())
            n = len(self.arrivals)
        if n == self.kill_at:
            # every task started is mid-way, and by now the driver has the process id of every
            # running task's worker (workers.running): kill one
            time.sleep(0.5)
            self.killed = [min(self.workers.running.values())]
            os.kill(self.killed[0], signal.SIGKILL)
        return self.answer(messages)


def committed_steps(db: Any) -> int:
    """Steps committed in a store, read by a read-only connection of its own (0 while it cannot be read)."""
    try:
        conn = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
        try:
            return conn.execute("SELECT count(*) FROM steps").fetchone()[0]
        finally:
            conn.close()
    except sqlite3.Error:
        return 0
