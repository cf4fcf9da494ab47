"""Is what a command wrote still on disk? The store file may be deleted or replaced while it writes."""

from __future__ import annotations

import contextlib
import os
import sqlite3
from pathlib import Path

from llmscaffold.core.store.errors import StoreError


def file_id(path: str | Path) -> tuple[int, int] | None:
    """(device, inode) of the file at path, or None when there is none."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_dev, st.st_ino


def check_on_disk(path: str, opened: tuple[int, int] | None, table: str, where: str, args: tuple,
                  what: str) -> None:
    """StoreError (one line) unless path is the file opened and, read afresh, holds rows of table WHERE where.

    An open connection keeps writing to a deleted file without an error: only a fresh look at the
    path tells whether the records a command reports as stored are where it says they are.
    """
    now = file_id(path)
    if now is None or now != opened:
        how = "deleted" if now is None else "replaced by another file"
        raise StoreError(f"the store {path} was {how} while this command wrote to it: {what} went with the "
                         f"old file; run the command again (a new store starts from nothing)")
    try:
        conn = sqlite3.connect(f"{Path(path).resolve().as_uri()}?mode=ro", uri=True, timeout=30)
        try:
            found = conn.execute(f"SELECT 1 FROM {table} WHERE {where} LIMIT 1", args).fetchone()
        finally:
            conn.close()
    except sqlite3.Error as exc:
        raise StoreError(f"the store {path} cannot be read back after writing ({exc}): {what} may be lost; "
                         "check the file, then run the command again") from None
    if found is None:
        raise StoreError(f"the store {path} no longer holds {what} (was it emptied or replaced while this "
                         "command wrote?); run the command again")


def remove_if_unused(path: str | Path) -> bool:
    """Delete a store file (and its -wal, -shm) that holds no record at all; True if it did.

    A command refused after it opened a new store leaves nothing behind: a store holding only its
    schema is not a record of anything.
    """
    p = Path(path)
    if not os.path.isfile(p):
        return False
    try:
        conn = sqlite3.connect(f"{p.resolve().as_uri()}?mode=ro", uri=True, timeout=5)
        try:
            tables = [r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table' "
                                                  "AND name NOT LIKE 'sqlite_%' AND name != 'migrations'")]
            used = any(conn.execute(f'SELECT 1 FROM "{t}" LIMIT 1').fetchone() for t in tables)
        finally:
            conn.close()
    except (sqlite3.Error, OSError, RuntimeError):  # not a store this command can read: never ours to delete
        return False
    if used:
        return False
    for suffix in ("-wal", "-shm", ""):
        with contextlib.suppress(FileNotFoundError):
            os.unlink(f"{p}{suffix}")
    return True
