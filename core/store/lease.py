"""Run leases: one writing process per run, recorded in the store so every other process sees it.

A lease names its holder (pid, host, the process's start time) and a heartbeat that every
committed step refreshes. Another process resuming the run refuses while the holder lives;
a holder that died on this host (pid gone, or reused by a younger process) is taken over
at once; a holder on another host is presumed dead after STALE_AFTER_S without a heartbeat.
"""

from __future__ import annotations

import os
import socket
import sqlite3
import uuid
from dataclasses import dataclass
from datetime import datetime, timezone

from llmscaffold.core.store.errors import LeaseLost, RunBusy

# A step of a slow model can take minutes; a quarter of an hour of silence means the host is gone.
STALE_AFTER_S = 900.0


@dataclass(frozen=True)
class Holder:
    """The process holding a run's lease."""

    token: str
    pid: int
    host: str
    proc_start: str | None
    acquired: str
    heartbeat: str

    def describe(self) -> str:
        """'pid N on HOST'."""
        return f"pid {self.pid} on {self.host}"


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


def this_host() -> str:
    """The host name leases record."""
    return socket.gethostname() or "localhost"


def _proc_stat(pid: int) -> list[str] | None:
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            text = fh.read()
    except OSError:
        return None
    # The command name (field 2) may hold spaces and parentheses: split after its last ')'.
    return text[text.rfind(")") + 2:].split()


def process_start(pid: int) -> str | None:
    """The process's start time in clock ticks since boot (Linux), to tell a reused pid apart."""
    fields = _proc_stat(pid)
    return fields[19] if fields and len(fields) > 19 else None


def _pid_alive(pid: int, proc_start: str | None) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: a process of another user holds that pid, so it lives
        pass
    fields = _proc_stat(pid)
    if fields is None:
        return True  # no /proc (macOS): the pid exists, which is all we can tell
    if fields[0] in ("Z", "X"):  # killed but not yet reaped by its parent
        return False
    return proc_start is None or len(fields) <= 19 or fields[19] == proc_start


def is_self(holder: Holder) -> bool:
    """Whether the holder is this very process (an earlier run_experiment that did not release)."""
    return (holder.host == this_host() and holder.pid == os.getpid()
            and holder.proc_start == process_start(os.getpid()))


def alive(holder: Holder) -> bool:
    """Whether the holder may still be writing (a live process here, or a fresh heartbeat elsewhere)."""
    if holder.host == this_host():
        return _pid_alive(holder.pid, holder.proc_start)
    try:
        beat = datetime.fromisoformat(holder.heartbeat)
    except ValueError:
        return True
    return (datetime.now(timezone.utc) - beat).total_seconds() < STALE_AFTER_S


def holder(conn: sqlite3.Connection, run_id: str) -> Holder | None:
    """The run's recorded lease, alive or not."""
    row = conn.execute(
        "SELECT token, pid, host, proc_start, acquired, heartbeat FROM run_leases WHERE run_id = ?", (run_id,)
    ).fetchone()
    return Holder(*row) if row else None


def blocks(holder: Holder) -> bool:
    """Whether the holder keeps this process from writing the run: another live process."""
    return not is_self(holder) and alive(holder)


def busy_message(run_id: str, h: Holder) -> str:
    """The one line a second writer gets."""
    return f"run {run_id} is being written by {h.describe()}; wait or pass --takeover"


def acquire(conn: sqlite3.Connection, run_id: str, takeover: bool = False) -> str:
    """Take the run's lease (inside the caller's write transaction); return its token."""
    current = holder(conn, run_id)
    if current is not None and not takeover and blocks(current):
        raise RunBusy(busy_message(run_id, current))
    token, now, pid = uuid.uuid4().hex, _now(), os.getpid()
    conn.execute(
        "INSERT INTO run_leases (run_id, token, pid, host, proc_start, acquired, heartbeat)"
        " VALUES (?, ?, ?, ?, ?, ?, ?) ON CONFLICT (run_id) DO UPDATE SET token = excluded.token,"
        " pid = excluded.pid, host = excluded.host, proc_start = excluded.proc_start,"
        " acquired = excluded.acquired, heartbeat = excluded.heartbeat",
        (run_id, token, pid, this_host(), process_start(pid), now, now),
    )
    return token


def release(conn: sqlite3.Connection, run_id: str, token: str) -> None:
    """Drop the lease if this token still holds it."""
    conn.execute("DELETE FROM run_leases WHERE run_id = ? AND token = ?", (run_id, token))


def check(conn: sqlite3.Connection, run_id: str, token: str | None, beat: bool = False) -> None:
    """Inside a write transaction: raise unless this writer may write the run (refresh the heartbeat)."""
    current = holder(conn, run_id)
    if current is None:
        if token is not None:
            raise LeaseLost(f"run {run_id} was taken over by another process, which has finished it; "
                            "this process stops here (its committed steps are kept)")
        return
    if token is not None and current.token == token:
        if beat:
            conn.execute("UPDATE run_leases SET heartbeat = ? WHERE run_id = ?", (_now(), run_id))
        return
    if token is not None:
        raise LeaseLost(f"run {run_id} was taken over by {current.describe()}; this process stops here "
                        "(its committed steps are kept)")
    if blocks(current):
        raise RunBusy(busy_message(run_id, current))
