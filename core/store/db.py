"""Opening the SQLite file: WAL journal, busy timeout, foreign keys, explicit transactions."""

from __future__ import annotations

import sqlite3
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Iterator

from llmscaffold.core.store.errors import LOCK_WAIT_S, StoreError, describe
from llmscaffold.core.store.migrations import check_is_store
from llmscaffold.core.types import UserError

BUSY_TIMEOUT_MS = LOCK_WAIT_S * 1000


def connect(path: str | Path) -> sqlite3.Connection:
    """A connection in autocommit mode (we issue BEGIN/COMMIT ourselves), WAL, foreign keys on."""
    p = Path(path)
    if p.is_dir():
        raise UserError(f"--db {p} is a directory; give a file path such as {p / 'llmscaffold.db'}")
    if not p.parent.exists():
        raise UserError(f"--db {p}: folder {p.parent} does not exist; create it or choose another path")
    try:
        if p.exists() and p.stat().st_size > 0:
            with open(p, "rb") as fh:
                if fh.read(16) != b"SQLite format 3\x00":
                    raise UserError(f"--db {p} is not an SQLite database; choose another path")
    except OSError as exc:
        raise UserError(f"cannot read --db {p}: {exc.strerror or exc}") from None
    conn = None
    try:
        conn = sqlite3.connect(
            str(p), timeout=BUSY_TIMEOUT_MS / 1000, isolation_level=None, check_same_thread=False
        )
        conn.execute(f"PRAGMA busy_timeout = {BUSY_TIMEOUT_MS}")
        # Before WAL mode, which rewrites the file header: another program's file stays untouched.
        check_is_store(conn, str(p))
        conn.execute("PRAGMA journal_mode = WAL")
        conn.execute("PRAGMA foreign_keys = ON")
        # NORMAL is durable across application crashes in WAL mode (only an OS crash can
        # lose the last commits), and much faster than FULL for one commit per step.
        conn.execute("PRAGMA synchronous = NORMAL")
    except UserError:
        if conn is not None:
            conn.close()
        raise
    except sqlite3.DatabaseError as exc:
        if conn is not None:
            conn.close()
        raise StoreError(describe(exc, f"--db {p}")) from None
    return conn


@contextmanager
def transaction(conn: sqlite3.Connection, immediate: bool = True) -> Iterator[sqlite3.Connection]:
    """BEGIN (IMMEDIATE, so writers queue on the busy timeout rather than deadlock) ... COMMIT."""
    conn.execute("BEGIN IMMEDIATE" if immediate else "BEGIN")
    try:
        yield conn
        conn.execute("COMMIT")  # a full disk can fail the COMMIT itself: roll back then too
    except BaseException:
        # SQLite may have rolled back already (a full disk, I/O error): the first error is the one to tell
        with suppress(sqlite3.Error):
            conn.execute("ROLLBACK")
        raise
