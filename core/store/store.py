"""RunStore: runs, sessions, steps and model calls in one SQLite file, committed per step."""

from __future__ import annotations

import contextlib
import hashlib
import json
import sqlite3
import threading
import time
import uuid
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Iterator, Literal

from pydantic import BaseModel

from llmscaffold.core.base.records import ModelCall, StepRecord
from llmscaffold.core.base.types import UserError
from llmscaffold.core.store import answers, lease
from llmscaffold.core.store.bench_rows import BenchResults
from llmscaffold.core.store.db import abandon, connect, transaction, unwritable_file
from llmscaffold.core.store.errors import GuardedCursor, guarded, to_store_error
from llmscaffold.core.store.infos import RunInfo, SessionInfo
from llmscaffold.core.store.learn_rows import LearnResults
from llmscaffold.core.store.migrations import migrate
from llmscaffold.core.store.outputs import register_store, unregister_store
from llmscaffold.core.store.presence import check_on_disk, file_id
from llmscaffold.core.store.provenance import git_revision, package_versions

DEFAULT_DB = "llmscaffold.db"
RunStatus = Literal["running", "done", "failed", "interrupted"]
SessionStatus = Literal["running", "done", "failed"]
# Fields of a config that do not change what a run computes, so they do not change its identity.
_NOT_IDENTITY = ("workers",)
_BEAT_EVERY_S = 5.0
# Policy client options that only say where and how long to reach the model: a run may move to
# another server, or wait longer for it.
_CLIENT_NOT_IDENTITY = ("api_base", "timeout")


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


def config_hash(config: dict[str, Any]) -> str:
    """A stable hash of a config's identity (everything except execution details like workers)."""
    ident = {k: v for k, v in config.items() if k not in _NOT_IDENTITY}
    options = ident.get("policy_options")
    if isinstance(options, dict) and isinstance(options.get("client_options"), dict):
        client = {k: v for k, v in options["client_options"].items() if k not in _CLIENT_NOT_IDENTITY}
        ident["policy_options"] = {**options, "client_options": client}
        if not client:
            del ident["policy_options"]["client_options"]
    blob = json.dumps(ident, sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def _config_dict(config: Any) -> dict[str, Any]:
    if isinstance(config, BaseModel):
        return config.model_dump(mode="json")
    if isinstance(config, dict):
        return json.loads(json.dumps(config))
    raise TypeError(f"a run config is a pydantic model or a dict, got {type(config).__name__}")


class RunStore(BenchResults, LearnResults):
    """The SQLite run store; one connection per instance (open one per process)."""

    def __init__(self, path: str | Path = DEFAULT_DB) -> None:
        self.path = str(path)
        self._conn = connect(self.path)
        self._file = file_id(self.path)  # what a deleted or replaced store file is told apart by
        self._lock = threading.RLock()
        self._leases: dict[str, str] = {}  # run_id -> token of the leases this store took (and releases)
        self._tokens: dict[str, str] = {}  # the tokens it writes under (workers never write: the driver does)
        self._beats: dict[str, float] = {}  # run_id -> monotonic time of its last heartbeat
        try:
            migrate(self._conn, self.path)
        except BaseException:
            self._conn.close()
            raise
        register_store(self.path)
        self._open = True

    # -- lifecycle -------------------------------------------------------------------
    def close(self) -> None:
        """Close the connection (releasing the leases it holds)."""
        if not getattr(self, "_open", False):
            return
        for run_id in list(self._leases):
            self.release_lease(run_id)
        self._open = False
        unregister_store(self.path)
        if unwritable_file(self.path) is not None:
            abandon(self._conn)
            return
        self._conn.close()

    def __enter__(self) -> "RunStore":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def response_cache(self) -> Any:
        """The backends' SQLite response cache in this same file."""
        from llmscaffold.backends import SQLiteCache

        return SQLiteCache(self.path)

    # -- runs ------------------------------------------------------------------------
    @guarded
    def start_run(self, config: Any, run_id: str | None = None, take_lease: bool = False) -> str:
        """Record a new run (config, seed, versions, git revision); return its id.

        take_lease: become its writer in the same transaction (no other process can resume it first).
        """
        cfg = _config_dict(config)
        # an id starting with '-' would read as a flag on the command line (`--run -x`)
        prefix = str(cfg.get("name") or "run").lstrip("-") or "run"
        run_id = run_id or f"{prefix}-{datetime.now(timezone.utc):%Y%m%d-%H%M%S}-{uuid.uuid4().hex[:6]}"
        with self._lock, transaction(self._conn) as c:
            c.execute(
                "INSERT INTO runs (run_id, name, config, config_hash, seed, versions, git_rev, created, status)"
                " VALUES (?, ?, ?, ?, ?, ?, ?, ?, 'running')",
                (
                    run_id, str(cfg.get("name", "run")), json.dumps(cfg, sort_keys=True), config_hash(cfg),
                    int(cfg.get("seed", 0)), json.dumps(package_versions()), git_revision(), _now(),
                ),
            )
            token = lease.acquire(c, run_id) if take_lease else None
        if token is not None:
            self._leases[run_id] = self._tokens[run_id] = token
        return run_id

    @guarded
    def set_run_status(self, run_id: str, status: RunStatus) -> None:
        """Mark a run running, done, failed or interrupted."""
        finished = None if status == "running" else _now()
        with self._lock, transaction(self._conn) as c:
            self._may_write(c, run_id)
            c.execute("UPDATE runs SET status = ?, finished = ? WHERE run_id = ?", (status, finished, run_id))

    @guarded
    def runs(self, name: str | None = None) -> list[RunInfo]:
        """All runs (optionally of one config name), oldest first."""
        where, args = ("WHERE r.name = ?", (name,)) if name else ("", ())
        return [self._run_info(row) for row in self._query_runs(where, args)]

    @guarded
    def run(self, run_id: str) -> RunInfo:
        """One run; UserError naming the known runs if there is no such id."""
        rows = self._query_runs("WHERE r.run_id = ?", (run_id,))
        if not rows:
            known = [r[0] for r in self._conn.execute("SELECT run_id FROM runs ORDER BY created DESC LIMIT 5")]
            hint = f"recent runs: {', '.join(known)}" if known else "the store has no runs yet"
            raise UserError(f"no run {run_id!r} in {self.path}; {hint}")
        return self._run_info(rows[0])

    @guarded
    def latest_run(self, config: Any) -> RunInfo | None:
        """The most recent run with the same config identity, if any."""
        h = config_hash(_config_dict(config))
        rows = self._query_runs("WHERE r.config_hash = ?", (h,))
        return self._run_info(rows[-1]) if rows else None

    def _query_runs(self, where: str, args: tuple) -> list[tuple]:
        sql = (
            "SELECT r.run_id, r.name, r.config, r.config_hash, r.seed, r.versions, r.git_rev, r.created,"
            " r.finished, r.status,"
            " (SELECT COUNT(*) FROM sessions s WHERE s.run_id = r.run_id),"
            " (SELECT COUNT(*) FROM sessions s WHERE s.run_id = r.run_id AND s.status = 'done'),"
            " (SELECT COUNT(*) FROM steps t WHERE t.run_id = r.run_id)"
            f" FROM runs r {where} ORDER BY r.created, r.rowid"
        )
        return self._conn.execute(sql, args).fetchall()

    @staticmethod
    def _run_info(row: tuple) -> RunInfo:
        return RunInfo(
            run_id=row[0], name=row[1], config=json.loads(row[2]), config_hash=row[3], seed=row[4],
            versions=json.loads(row[5]), git_rev=row[6], created=row[7], finished=row[8], status=row[9],
            n_sessions=row[10], sessions_done=row[11], n_steps=row[12],
        )

    # -- leases: one writing process per run (core/store/lease.py) ---------------------
    @guarded
    def acquire_lease(self, run_id: str, takeover: bool = False) -> str:
        """Become the run's one writer (RunBusy if a live process is); return the lease token."""
        with self._lock, transaction(self._conn) as c:
            token = lease.acquire(c, run_id, takeover=takeover)
        self._leases[run_id] = self._tokens[run_id] = token
        return token

    def release_lease(self, run_id: str) -> None:
        """Give up a lease this store took; a store that cannot be written keeps it (it goes stale)."""
        token = self._leases.pop(run_id, None)
        self._tokens.pop(run_id, None)
        if token is None:
            return
        with contextlib.suppress(sqlite3.Error), self._lock, transaction(self._conn) as c:
            lease.release(c, run_id, token)

    @guarded
    def run_writer(self, run_id: str) -> lease.Holder | None:
        """The other live process writing the run, if any."""
        h = lease.holder(self._conn, run_id)
        return h if h is not None and h.token != self._tokens.get(run_id) and lease.blocks(h) else None

    @guarded
    def live_status(self, run_id: str) -> tuple[str, lease.Holder | None]:
        """The run's status as it stands, and its live writer: 'running' whose writer died is 'interrupted'."""
        row = self._conn.execute("SELECT status FROM runs WHERE run_id = ?", (run_id,)).fetchone()
        if row is None:
            self.run(run_id)  # the UserError naming the known runs
        h = lease.holder(self._conn, run_id)
        writer = h if h is not None and lease.alive(h) else None
        if row[0] == "running" and h is not None and writer is None:
            return "interrupted", None
        return row[0], writer

    def _may_write(self, c: sqlite3.Connection, run_id: str, beat: bool = False) -> None:
        # the heartbeat matters at the scale of lease.STALE_AFTER_S: a write every few seconds is plenty
        due = beat and time.monotonic() - self._beats.get(run_id, 0.0) > _BEAT_EVERY_S
        lease.check(c, run_id, self._tokens.get(run_id), beat=due)
        if due:
            self._beats[run_id] = time.monotonic()

    @guarded
    def quick_check(self) -> None:
        """StoreError if SQLite finds the file damaged (reads every page; writes nothing)."""
        problems = [r[0] for r in self._conn.execute("PRAGMA quick_check")]
        if problems != ["ok"]:
            raise to_store_error(sqlite3.DatabaseError(f"integrity check: {problems[0]}"), self.path)

    def check_run_on_disk(self, run_id: str) -> None:
        """StoreError (one line) unless the file at self.path is the one opened and holds the run's records."""
        has_steps = self._conn.execute("SELECT 1 FROM steps WHERE run_id = ? LIMIT 1", (run_id,)).fetchone()
        table = "steps" if has_steps else "runs"
        check_on_disk(self.path, self._file, table, "run_id = ?", (run_id,), f"the records of run {run_id}")

    def check_bench_on_disk(self, bench_id: str) -> None:
        """StoreError (one line) unless the file at self.path is the one opened and holds the bench's rows."""
        check_on_disk(self.path, self._file, "bench_results", "bench_id = ?", (bench_id,),
                      f"the answers of bench {bench_id}")

    @contextlib.contextmanager
    @guarded
    def snapshot(self) -> Iterator["RunStore"]:
        """Reads inside the block see one consistent state of the store (a read transaction)."""
        with self._lock:
            self._conn.execute("BEGIN")
            try:
                yield self
            finally:  # a read transaction commits nothing: ending it cannot lose anything
                with contextlib.suppress(sqlite3.Error):
                    self._conn.execute("ROLLBACK")

    # -- sessions --------------------------------------------------------------------
    @guarded
    def start_session(self, run_id: str, session_index: int, seed: int) -> None:
        """Mark a session running (new, or resumed after a failure or interruption)."""
        with self._lock, transaction(self._conn) as c:
            self._may_write(c, run_id)
            c.execute(
                "INSERT INTO sessions (run_id, session_index, seed, status, started) VALUES (?, ?, ?, 'running', ?)"
                " ON CONFLICT (run_id, session_index) DO UPDATE SET status = 'running', error = NULL,"
                " finished = NULL",
                (run_id, session_index, seed, _now()),
            )

    @guarded
    def finish_session(
        self, run_id: str, session_index: int, status: SessionStatus = "done", error: str | None = None
    ) -> None:
        """Mark a session done or failed (with the error text)."""
        with self._lock, transaction(self._conn) as c:
            self._may_write(c, run_id)
            c.execute(
                "UPDATE sessions SET status = ?, error = ?, finished = ? WHERE run_id = ? AND session_index = ?",
                (status, error, _now(), run_id, session_index),
            )

    @guarded
    def sessions(self, run_id: str) -> list[SessionInfo]:
        """The run's sessions with their recorded step counts, by index."""
        rows = self._conn.execute(
            "SELECT s.session_index, s.seed, s.status, s.error,"
            " (SELECT COUNT(*) FROM steps t WHERE t.run_id = s.run_id AND t.session_index = s.session_index)"
            " FROM sessions s WHERE s.run_id = ? ORDER BY s.session_index",
            (run_id,),
        ).fetchall()
        return [
            SessionInfo(run_id=run_id, session_index=r[0], seed=r[1], status=r[2], error=r[3], n_steps=r[4])
            for r in rows
        ]

    # -- steps -----------------------------------------------------------------------
    @guarded
    def add_step(self, record: StepRecord, calls: list[ModelCall] | None = None) -> None:
        """Write one step and its model calls (default: the decision's) in one committed transaction."""
        calls = record.decision.calls if calls is None else calls
        with self._lock, transaction(self._conn) as c:
            self._may_write(c, record.run_id, beat=True)
            blob, texts = answers.store_answers(c, record)  # each answer once: the cache holds the same text
            c.execute(
                "INSERT INTO steps (run_id, session_index, step, record, texts, status, height_before, height_after,"
                " fell, state_before, state_after, created) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    record.run_id, record.session_index, record.step, blob, texts,
                    record.status.value, record.height_before, record.height_after, int(record.fell),
                    record.state_before.state_id, record.state_after.state_id, _now(),
                ),
            )
            c.executemany(
                "INSERT INTO model_calls (run_id, session_index, step, call_index, model, prompt_tokens,"
                " completion_tokens, cost_usd, latency_s, cached, sample_index, error)"
                " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                [
                    (
                        record.run_id, record.session_index, record.step, i, m.model, m.prompt_tokens,
                        m.completion_tokens, m.cost_usd, m.latency_s, int(m.cached), m.sample_index, m.error,
                    )
                    for i, m in enumerate(calls)
                ],
            )

    @guarded
    def steps(self, run_id: str, session_index: int | None = None) -> Iterator[StepRecord]:
        """The run's steps in (session, step) order, streamed from a cursor (constant memory)."""
        sql, args = "SELECT record, session_index, step, texts FROM steps WHERE run_id = ?", [run_id]
        if session_index is not None:
            sql, args = sql + " AND session_index = ?", args + [session_index]
        # A cursor of its own: callers may write to the store while they iterate.
        cur = self._conn.cursor()
        try:
            cur.execute(sql + " ORDER BY session_index, step", args)
            while rows := cur.fetchmany(64):
                yield from self._step_records(rows, run_id)
        finally:
            # A caller that stops iterating after closing the store: the cursor is gone with it.
            with contextlib.suppress(sqlite3.ProgrammingError):
                cur.close()

    @guarded
    def last_step(self, run_id: str, session_index: int) -> StepRecord | None:
        """The last committed step of a session, or None."""
        row = self._conn.execute(
            "SELECT record, session_index, step, texts FROM steps WHERE run_id = ? AND session_index = ?"
            " ORDER BY step DESC LIMIT 1",
            (run_id, session_index),
        ).fetchone()
        return next(iter(self._step_records([row], run_id))) if row else None

    def _step_records(self, rows: list[tuple], run_id: str) -> Iterator[StepRecord]:
        return answers.read_records(self._conn, self.path, rows, run_id)

    @guarded
    def heights(self, run_id: str) -> Iterator[tuple[int, int, int, int]]:
        """(session_index, step, height_before, height_after) per step, without decoding records."""
        cur = self._conn.execute(
            "SELECT session_index, step, height_before, height_after FROM steps WHERE run_id = ?"
            " ORDER BY session_index, step",
            (run_id,),
        )
        yield from cur

    @guarded
    def model_calls(self, run_id: str) -> Iterator[tuple[int, int, ModelCall]]:
        """(session_index, step, ModelCall) for every recorded call of the run."""
        cur = self._conn.execute(
            "SELECT session_index, step, model, prompt_tokens, completion_tokens, cost_usd, latency_s, cached,"
            " sample_index, error FROM model_calls WHERE run_id = ? ORDER BY session_index, step, call_index",
            (run_id,),
        )
        for r in cur:
            yield r[0], r[1], ModelCall(
                model=r[2], prompt_tokens=r[3], completion_tokens=r[4], cost_usd=r[5], latency_s=r[6],
                cached=bool(r[7]), sample_index=r[8], error=r[9],
            )

    @guarded
    def execute(self, sql: str, args: tuple | list = ()) -> GuardedCursor:
        """A read-only escape hatch for ad-hoc queries (evals, debugging); store faults raise StoreError."""
        return GuardedCursor(self._conn.execute(sql, args), self.path)
