"""Our response cache: keyed by (model, messages, parameters, sample index), never a key."""

from __future__ import annotations

import functools
import hashlib
import json
import sqlite3
import threading
import time
from pathlib import Path
from typing import Any, Iterable, NamedTuple, Protocol, Sequence, runtime_checkable

from llmscaffold.backends.images import by_hash
from llmscaffold.backends.scrub import scrub
from llmscaffold.backends.types import BackendError, Completion, ScoreOptions, Scores
from llmscaffold.core.base.texts import SCHEMA as TEXTS_SCHEMA
from llmscaffold.core.base.texts import add_column, kept_once, put_texts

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


# Built once: json.dumps with options other than the defaults builds an encoder per call.
_KEY_JSON = json.JSONEncoder(sort_keys=True, separators=(",", ":"), ensure_ascii=False, default=str)
_REQUEST_JSON = json.JSONEncoder(sort_keys=True, ensure_ascii=False, default=str)


def _dumps(value: Any) -> str:
    return _KEY_JSON.encode(value)


def _key_from_parts(model: str, messages_json: str, public: dict[str, Any], sample_index: int) -> str:
    # Exactly the canonical JSON of {"messages", "model", "params", "sample_index"} (sorted keys,
    # compact), assembled from parts so that a messages list shared by K samples is dumped once.
    blob = (f'{{"messages":{messages_json},"model":{_dumps(model)},"params":{_dumps(public)},'
            f'"sample_index":{int(sample_index)}}}')
    return hashlib.sha256(blob.encode()).hexdigest()


def cache_key(model: str, messages: list[dict[str, Any]], params: dict[str, Any], sample_index: int) -> str:
    """sha256 hex of the canonical JSON of (model, messages, public params, sample index).

    An image part counts by the sha256 of its bytes (backends.images.by_hash), not its base64:
    a text-only request's key is unchanged, and another picture is another key.
    """
    return _key_from_parts(model, _dumps(by_hash(messages)), public_params(params), sample_index)


class CacheEntry(NamedTuple):
    """One request as the cache sees it: its key and what the key was made from (no secrets)."""

    key: str
    model: str
    messages: list[dict[str, Any]]
    """The messages, each image as its sha256 reference (no base64)."""
    params: dict[str, Any]
    """The public params (credentials and transport settings already dropped)."""
    sample_index: int


def _messages_sig(messages: list[dict[str, Any]]) -> tuple | None:
    # A hashable stand-in for a messages list (None when a value is unhashable): equal
    # signatures serialise to equal JSON, so the JSON can be shared between requests.
    try:
        sig = tuple(tuple(sorted(m.items())) for m in messages)
        hash(sig)
    except TypeError:
        return None
    return sig


def cache_entries(model: str, requests: Iterable[tuple[list[dict[str, Any]], dict[str, Any], int]]
                  ) -> list[CacheEntry]:
    """Entries (key included) for many (messages, params, sample_index) of one model."""
    memo: dict[tuple, str] = {}
    out = []
    for messages, params, sample_index in requests:
        sig = _messages_sig(messages)
        if sig is None:  # content parts (an image): keyed and kept by the image's hash
            messages = by_hash(messages)
        text = memo.get(sig) if sig is not None else None
        if text is None:
            text = _dumps(messages)
            if sig is not None:
                memo[sig] = text
        public = public_params(params)
        out.append(CacheEntry(_key_from_parts(model, text, public, sample_index), model, messages, public,
                              int(sample_index)))
    return out


SCORE_METHOD = "score"
"""The method a score answer's key names: a generate answer's key has no method, so the two never collide."""


def score_params(identity: dict[str, Any], options: ScoreOptions) -> dict[str, Any]:
    """The key params of a score request: the backend identity, the method, n and the answer prefix.

    No temperature or sample index: a distribution does not depend on them (sampling from it is the
    caller's), so one cached distribution serves every temperature.
    """
    return {**identity, "method": SCORE_METHOD, "n": options.n, "prefix": options.prefix}


def scores_as_completion(s: Scores) -> Completion:
    """A score answer as the cache keeps it: the probabilities as the text's JSON."""
    return Completion(text=_dumps({"probs": s.probs}), model=s.model, prompt_tokens=s.prompt_tokens,
                      completion_tokens=s.completion_tokens, cost_usd=s.cost_usd, latency_s=s.latency_s,
                      error=s.error)


def completion_as_scores(c: Completion) -> Scores:
    """A cached score answer back as Scores (marked as the completion is: cached, no latency)."""
    probs = json.loads(c.text)["probs"]
    return Scores(probs=[float(p) for p in probs],
                  **c.model_dump(include=set(Scores.model_fields) - {"probs"}))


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


def _scrubbed(c: Completion) -> Completion:
    # The client scrubs what it hands over; a cache filled by other code is scrubbed as well.
    text = scrub(c.text)
    return c if text is c.text else c.model_copy(update={"text": text})


def as_hit(c: Completion) -> Completion:
    """c as a cache hit: it costs nothing and takes no model time."""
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
        return as_hit(hit) if hit is not None else None

    def put(self, model: str, messages: list[dict[str, Any]], params: dict[str, Any],
            sample_index: int, completion: Completion) -> None:
        """Keep a successful completion (failed ones are not cached)."""
        if completion.error is not None:
            return
        key = cache_key(model, messages, params, sample_index)
        with self._lock:
            self._data[key] = _scrubbed(completion)

    def get_many(self, entries: Sequence[CacheEntry]) -> list[Completion | None]:
        """The stored completion (marked cached) or None for each entry, in order."""
        with self._lock:
            found = [self._data.get(e.key) for e in entries]
        return [as_hit(c) if c is not None else None for c in found]

    def put_many(self, items: Iterable[tuple[CacheEntry, Completion]]) -> None:
        """Keep the successful completions of many entries."""
        keep = {e.key: _scrubbed(c) for e, c in items if c.error is None}
        with self._lock:
            self._data.update(keep)


_SCHEMA = """
CREATE TABLE IF NOT EXISTS llm_responses (
    key TEXT PRIMARY KEY,
    model TEXT NOT NULL,
    sample_index INTEGER NOT NULL,
    request TEXT NOT NULL,
    text TEXT NOT NULL,
    text_sha TEXT,
    prompt_tokens INTEGER NOT NULL,
    completion_tokens INTEGER NOT NULL,
    cost_usd REAL NOT NULL,
    latency_s REAL NOT NULL,
    finish_reason TEXT,
    created REAL NOT NULL
)
"""
# A long answer is kept once, in answer_texts (core.base.texts), named by text_sha, and text is '' then; a
# short one, or one written before the run store's migration 004 moved it, is in text (text_sha NULL).
_COLUMNS = ("key, model, sample_index, request, text, text_sha, prompt_tokens, completion_tokens, cost_usd,"
            " latency_s, finish_reason, created")
_SELECT = ("SELECT r.key, r.text, r.text_sha, t.text, r.prompt_tokens, r.completion_tokens, r.finish_reason"
           " FROM llm_responses r LEFT JOIN answer_texts t ON t.sha256 = r.text_sha")
_GET = _SELECT + " WHERE r.key = ?"


def _hit(row: tuple | None, model: str, sample_index: int) -> Completion | None:
    # A _SELECT row as the cached completion; None for no row, or a row whose text is gone (an edited
    # file): asked again rather than answered ''.
    if row is None or (row[2] is not None and row[3] is None):
        return None
    return Completion(
        text=scrub(row[3] if row[2] is not None else row[1]), model=model, prompt_tokens=row[4],
        completion_tokens=row[5], cost_usd=0.0, latency_s=0.0, cached=True, sample_index=sample_index,
        finish_reason=row[6], attempts=0,
    )


# Keys per "IN (...)" query: well under SQLite's smallest host-parameter limit (999).
_IN_CHUNK = 500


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
            conn.execute(TEXTS_SCHEMA)
            add_column(conn, "llm_responses", "text_sha")  # a table made before answers were kept once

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
        row = self._conn().execute(_GET, (cache_key(model, messages, params, sample_index),)).fetchone()
        return _hit(row, model, sample_index)

    def put(self, model: str, messages: list[dict[str, Any]], params: dict[str, Any],
            sample_index: int, completion: Completion) -> None:
        """Store a successful completion (the request is kept without credentials)."""
        if completion.error is not None:
            return
        entry = CacheEntry(cache_key(model, messages, params, sample_index), model, by_hash(messages),
                           public_params(params), int(sample_index))
        self.put_many([(entry, completion)])

    def get_many(self, entries: Sequence[CacheEntry]) -> list[Completion | None]:
        """The stored completion (marked cached) or None for each entry, in order; few queries."""
        conn = self._conn()
        rows: dict[str, tuple] = {}
        keys = list(dict.fromkeys(e.key for e in entries))
        for start in range(0, len(keys), _IN_CHUNK):
            part = keys[start : start + _IN_CHUNK]
            rows.update((r[0], r) for r in conn.execute(f"{_SELECT} WHERE r.key IN ({','.join('?' * len(part))})",
                                                        part))
        return [_hit(rows.get(e.key), e.model, e.sample_index) for e in entries]

    def put_many(self, items: Iterable[tuple[CacheEntry, Completion]]) -> None:
        """Store the successful completions of many entries in one transaction."""
        memo: dict[tuple, str] = {}
        now = time.time()
        rows = []
        for e, c in items:
            if c.error is not None:
                continue
            # Credentials never reach the file: not in the answer, not in the request kept with it.
            rows.append((e.key, e.model, e.sample_index, scrub(self._request_json(e, memo)), scrub(c.text),
                         c.prompt_tokens, c.completion_tokens, c.cost_usd, c.latency_s, c.finish_reason, now))
        if not rows:
            return
        conn = self._conn()
        with conn:  # the long texts and the rows naming them in one transaction
            shas = iter(put_texts(conn, [r[4] for r in rows if kept_once(r[4])]))
            conn.executemany(f"INSERT OR REPLACE INTO llm_responses ({_COLUMNS}) VALUES ({', '.join('?' * 12)})",
                             [(*r[:4], "", next(shas), *r[5:]) if kept_once(r[4]) else (*r[:5], None, *r[5:])
                              for r in rows])

    @staticmethod
    def _request_json(e: CacheEntry, memo: dict[tuple, str]) -> str:
        # The stored request: json.dumps({"messages", "model", "params"}, sort_keys=True) with the
        # default separators, assembled from parts so that K samples dump their messages once.
        sig = _messages_sig(e.messages)
        text = memo.get(sig) if sig is not None else None
        if text is None:
            text = _REQUEST_JSON.encode(e.messages)
            if sig is not None:
                memo[sig] = text
        model, params = _REQUEST_JSON.encode(e.model), _REQUEST_JSON.encode(e.params)
        return f'{{"messages": {text}, "model": {model}, "params": {params}}}'

    def __len__(self) -> int:
        return int(self._conn().execute("SELECT COUNT(*) FROM llm_responses").fetchone()[0])

    def close(self) -> None:
        """Close every thread's connection."""
        with self._lock:
            conns, self._conns = self._conns, []
        for conn in conns:
            conn.close()
        self._local = threading.local()
