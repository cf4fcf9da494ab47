"""Answer texts kept once: the content-addressed table that the response cache and the run store share.

A model's answer is stored once, in answer_texts under the sha256 of its text; the response cache's
row (llm_responses.text_sha), a step record (steps.texts) and a bench row (bench_results.raw_sha)
name it by that hash. Two rows holding one answer (the cache's and the step's) hold it once. An
answer shorter than KEEP_ONCE_FROM stays in its rows: its hash, its row and its index entry would
take more room (and time) than its second copy. The helpers write and read inside the caller's
transaction; they import nothing above the standard library, so both the backends (the cache) and
core's store use them.
"""

from __future__ import annotations

import hashlib
import sqlite3
from typing import Iterable

SCHEMA = "CREATE TABLE IF NOT EXISTS answer_texts (sha256 TEXT PRIMARY KEY, text TEXT NOT NULL)"
"""The table: one row per distinct answer text."""

KEEP_ONCE_FROM = 1024
"""Answers of this many characters or more are kept once, in answer_texts; shorter ones in their rows."""

# Hashes per "IN (...)" query: well under SQLite's smallest host-parameter limit (999).
_IN_CHUNK = 500


def text_sha(text: str) -> str:
    """The sha256 hex of a text's UTF-8 bytes: the key its one copy is stored under."""
    return hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()


def kept_once(text: object) -> bool:
    """Whether a text is stored in answer_texts (long enough that one copy saves room) rather than in its row."""
    return isinstance(text, str) and len(text) >= KEEP_ONCE_FROM


def put_texts(conn: sqlite3.Connection, texts: Iterable[str]) -> list[str]:
    """Store each text once (a text already stored is not written again); its sha256 per text, in order."""
    texts = list(texts)
    shas = [text_sha(t) for t in texts]
    fresh = dict(zip(shas, texts))
    if fresh:
        conn.executemany("INSERT OR IGNORE INTO answer_texts (sha256, text) VALUES (?, ?)", fresh.items())
    return shas


def get_texts(conn: sqlite3.Connection, shas: Iterable[str]) -> dict[str, str]:
    """The stored text of each hash found (a hash with no text is left out)."""
    keys = list(dict.fromkeys(shas))
    out: dict[str, str] = {}
    for start in range(0, len(keys), _IN_CHUNK):
        part = keys[start : start + _IN_CHUNK]
        out.update(conn.execute(
            f"SELECT sha256, text FROM answer_texts WHERE sha256 IN ({','.join('?' * len(part))})", part))
    return out


def add_column(conn: sqlite3.Connection, table: str, column: str) -> bool:
    """Add a TEXT column to table if the table exists without it; True if added."""
    cols = [r[1] for r in conn.execute(f"PRAGMA table_info({table})")]
    if not cols or column in cols:
        return False
    try:
        conn.execute(f"ALTER TABLE {table} ADD COLUMN {column} TEXT")
    except sqlite3.OperationalError as exc:  # another connection added it first
        if "duplicate column" not in str(exc):
            raise
        return False
    return True
