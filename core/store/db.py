"""Opening the SQLite file: WAL journal, busy timeout, foreign keys, explicit transactions."""

from __future__ import annotations

import json
import sqlite3
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any, Iterator

from llmscaffold.core.base.types import UserError
from llmscaffold.core.store.errors import LOCK_WAIT_S, StoreError, describe
from llmscaffold.core.store.migrations import check_is_store

BUSY_TIMEOUT_MS = LOCK_WAIT_S * 1000


class StoreConnection(sqlite3.Connection):
    """A connection that knows its store file (to look at the files before each write)."""

    path = ""
    """The store file."""


def unwritable_file(path: str) -> str | None:
    """The first of the store's files (-shm, -wal, the store) that exists and cannot be written, or None."""
    import os

    for suffix in ("-shm", "-wal", ""):
        name = path + suffix
        if os.path.exists(name) and not os.access(name, os.W_OK):
            return name
    return None


def abandon(conn: sqlite3.Connection) -> None:
    """Never close conn, not even at exit: its close would checkpoint into a -shm gone immutable (SIGBUS).

    What was committed is in the store and its WAL already; the OS releases the file at exit.
    """
    import ctypes

    ctypes.pythonapi.Py_IncRef(ctypes.py_object(conn))


def check_files_writable(path: str) -> None:
    """StoreError if a file of the store can no longer be written (chattr +i, a read-only file).

    SQLite maps the -shm file into memory; once its inode is immutable, the kernel answers the next
    write to a mapped page with SIGBUS, which ends the process before Python can say anything.
    access() asks without opening the file: closing a descriptor of it would drop SQLite's locks.
    """
    name = unwritable_file(path)
    if name is not None:
        raise StoreError(f"--db {path}: {name} can no longer be written (made immutable with chattr +i, or "
                             f"read-only), so nothing more can be recorded; the recorded steps are kept: undo it "
                             f"(`chattr -i {name}` or chmod u+w) and continue with --resume")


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
            str(p), timeout=BUSY_TIMEOUT_MS / 1000, isolation_level=None, check_same_thread=False,
            factory=StoreConnection,
        )
        conn.path = str(p)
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
    if getattr(conn, "path", ""):
        check_files_writable(conn.path)  # before SQLite touches the mapped -shm: a SIGBUS cannot be caught
    conn.execute("BEGIN IMMEDIATE" if immediate else "BEGIN")
    try:
        yield conn
        conn.execute("COMMIT")  # a full disk can fail the COMMIT itself: roll back then too
    except BaseException:
        # SQLite may have rolled back already (a full disk, I/O error): the first error is the one to tell
        with suppress(sqlite3.Error):
            conn.execute("ROLLBACK")
        raise


def json_rows(cur: sqlite3.Cursor, field: str) -> list[dict[str, Any]]:
    """A query's rows as dicts by column name, with the JSON column `field` decoded."""
    cols = [d[0] for d in cur.description]
    out = []
    for row in cur:
        item = dict(zip(cols, row))
        item[field] = json.loads(item[field])
        out.append(item)
    return out
