"""Our response cache: keyed by (model, messages, parameters, sample index), never a key."""

from __future__ import annotations

import functools
import hashlib
import json
import sqlite3
import threading
import time
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from llmscaffold.backends.types import BackendError, Completion

# Option names that are transport or credentials, not part of what is asked: they never
# enter a cache key or a stored row (the SQLite file is shared and exported).
_TRANSPORT = {"timeout", "num_retries", "max_retries", "stream", "n_threads", "verbose"}
_SECRET_WORDS = {
    "key", "keys", "token", "secret", "password", "credential", "credentials",
    "authorization", "header", "headers",
}


@functools.lru_cache(maxsize=1024)
def is_secret(name: str) -> bool:
    """True for option names that may hold credentials (api_key, extra_headers, aws_*_key...)."""
    # Word-wise, so max_tokens (a parameter) is kept while azure_ad_token is dropped.
    words = name.lower().replace("-", "_").split("_")
    return any(word in _SECRET_WORDS for word in words)


def public_params(params: dict[str, Any]) -> dict[str, Any]:
    """params without credentials and transport settings: what may be hashed and stored."""
    return {k: v for k, v in params.items() if not is_secret(k) and k not in _TRANSPORT}


def cache_key(model: str, messages: list[dict[str, Any]], params: dict[str, Any], sample_index: int) -> str:
    """sha256 hex of the canonical JSON of (model, messages, public params, sample index)."""
    payload = {
        "model": model,
        "messages": messages,
        "params": public_params(params),
        "sample_index": int(sample_index),
    }
    blob = json.dumps(payload, sort_keys=True, separators=(",", ":"), ensure_ascii=False, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


@runtime_checkable
class ResponseCache(Protocol):
    """Where completions are kept: get and put by the request that produced them."""

    def get(self, model: str, messages: list[dict[str, Any]], params: dict[str, Any],
            sample_index: int) -> Completion | None:
        """The stored completion for this request, or None."""
        ...

    def put(self, model: str, messages: list[dict[str, Any]], params: dict[str, Any],
            sample_index: int, completion: Completion) -> None:
        """Store a successful completion for this request."""
        ...


def _as_hit(c: Completion) -> Completion:
    # A hit costs nothing and takes no model time: record it as such.
    return c.model_copy(update={"cached": True, "latency_s": 0.0, "cost_usd": 0.0, "attempts": 0})


class MemoryCache:
    """A thread-safe in-process cache (a dict), for tests and one-off runs."""

    def __init__(self) -> None:
        self._data: dict[str, Completion] = {}
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self._data)

    def get(self, model: str, messages: list[dict[str, Any]], params: dict[str, Any],
            sample_index: int) -> Completion | None:
        """The stored completion, marked cached, or None."""
        key = cache_key(model, messages, params, sample_index)
        with self._lock:
            hit = self._data.get(key)
        return _as_hit(hit) if hit is not None else None

    def put(self, model: str, messages: list[dict[str, Any]], params: dict[str, Any],
            sample_index: int, completion: Completion) -> None:
        """Keep a successful completion (failed ones are not cached)."""
        if completion.error is not None:
            return
        key = cache_key(model, messages, params, sample_index)
        with self._lock:
            self._data[key] = completion


_SCHEMA = """
CREATE TABLE IF NOT EXISTS llm_responses (
    key TEXT PRIMARY KEY,
    model TEXT NOT NULL,
    sample_index INTEGER NOT NULL,
    request TEXT NOT NULL,
    text TEXT NOT NULL,
    prompt_tokens INTEGER NOT NULL,
    completion_tokens INTEGER NOT NULL,
    cost_usd REAL NOT NULL,
    latency_s REAL NOT NULL,
    finish_reason TEXT,
    created REAL NOT NULL
)
"""


class SQLiteCache:
    """The cache as table llm_responses in a SQLite file (the run store's): WAL, thread-safe."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        """The SQLite file (created if missing; its folder must exist)."""
        if not self.path.parent.exists():
            raise BackendError(f"cache folder {self.path.parent} does not exist: create it or pick another path")
        self._local = threading.local()
        self._lock = threading.Lock()
        self._conns: list[sqlite3.Connection] = []
        conn = self._conn()
        with conn:
            conn.execute(_SCHEMA)

    def _conn(self) -> sqlite3.Connection:
        # One connection per thread: sqlite3 connections must not be shared across threads
        # unguarded, and WAL lets the readers run while one thread writes.
        conn = getattr(self._local, "conn", None)
        if conn is None:
            try:
                conn = sqlite3.connect(self.path, timeout=30.0, check_same_thread=False)
                conn.execute("PRAGMA journal_mode=WAL")
                conn.execute("PRAGMA busy_timeout=30000")
                conn.execute("PRAGMA synchronous=NORMAL")
            except sqlite3.DatabaseError as exc:
                raise BackendError(f"cannot open response cache {self.path}: {exc}; is it a SQLite file?") from None
            self._local.conn = conn
            with self._lock:
                self._conns.append(conn)
        return conn

    def get(self, model: str, messages: list[dict[str, Any]], params: dict[str, Any],
            sample_index: int) -> Completion | None:
        """The stored completion, marked cached, or None."""
        key = cache_key(model, messages, params, sample_index)
        row = self._conn().execute(
            "SELECT text, prompt_tokens, completion_tokens, finish_reason FROM llm_responses WHERE key = ?",
            (key,),
        ).fetchone()
        if row is None:
            return None
        return Completion(
            text=row[0], model=model, prompt_tokens=row[1], completion_tokens=row[2],
            cost_usd=0.0, latency_s=0.0, cached=True, sample_index=sample_index,
            finish_reason=row[3], attempts=0,
        )

    def put(self, model: str, messages: list[dict[str, Any]], params: dict[str, Any],
            sample_index: int, completion: Completion) -> None:
        """Store a successful completion (the request is kept without credentials)."""
        if completion.error is not None:
            return
        key = cache_key(model, messages, params, sample_index)
        request = json.dumps(
            {"model": model, "messages": messages, "params": public_params(params)},
            sort_keys=True, ensure_ascii=False, default=str,
        )
        conn = self._conn()
        with conn:
            conn.execute(
                "INSERT OR REPLACE INTO llm_responses VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (key, model, sample_index, request, completion.text, completion.prompt_tokens,
                 completion.completion_tokens, completion.cost_usd, completion.latency_s,
                 completion.finish_reason, time.time()),
            )

    def __len__(self) -> int:
        return int(self._conn().execute("SELECT COUNT(*) FROM llm_responses").fetchone()[0])

    def close(self) -> None:
        """Close every thread's connection."""
        with self._lock:
            conns, self._conns = self._conns, []
        for conn in conns:
            conn.close()
        self._local = threading.local()
