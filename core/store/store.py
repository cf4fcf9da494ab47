"""RunStore: runs, sessions, steps and model calls in one SQLite file, committed per step."""

from __future__ import annotations

import contextlib
import hashlib
import json
import sqlite3
import threading
import uuid
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Iterable, Iterator, Literal, Mapping

from pydantic import BaseModel, ConfigDict

from llmscaffold.core.records import ModelCall, StepRecord
from llmscaffold.core.store.bench_rows import INSERT_BENCH, bench_values
from llmscaffold.core.store.db import connect, transaction
from llmscaffold.core.store.migrations import migrate
from llmscaffold.core.store.provenance import git_revision, package_versions
from llmscaffold.core.types import UserError

DEFAULT_DB = "llmscaffold.db"
RunStatus = Literal["running", "done", "failed", "interrupted"]
SessionStatus = Literal["running", "done", "failed"]
# Fields of a config that do not change what a run computes, so they do not change its identity.
_NOT_IDENTITY = ("workers",)


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


def config_hash(config: dict[str, Any]) -> str:
    """A stable hash of a config's identity (everything except execution details like workers)."""
    ident = {k: v for k, v in config.items() if k not in _NOT_IDENTITY}
    blob = json.dumps(ident, sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def _config_dict(config: Any) -> dict[str, Any]:
    if isinstance(config, BaseModel):
        return config.model_dump(mode="json")
    if isinstance(config, dict):
        return json.loads(json.dumps(config))
    raise TypeError(f"a run config is a pydantic model or a dict, got {type(config).__name__}")


class RunInfo(BaseModel):
    """One recorded run: its config and provenance, status and progress counts."""

    model_config = ConfigDict(extra="forbid")

    run_id: str
    """Unique id of the run."""
    name: str
    """The config's name (a preset such as exp1, or 'adhoc')."""
    config: dict[str, Any]
    """The ExperimentConfig as JSON."""
    config_hash: str
    """Hash of the config's identity (resume finds runs by it)."""
    seed: int
    """The run seed."""
    versions: dict[str, str | None]
    """Python and package versions that produced it."""
    git_rev: str | None
    """Git revision of the code, if run from a checkout."""
    created: str
    """UTC ISO time the run started."""
    finished: str | None
    """UTC ISO time it last finished (None while running or interrupted)."""
    status: str
    """running, done, failed or interrupted."""
    n_sessions: int = 0
    """Sessions started so far."""
    sessions_done: int = 0
    """Sessions completed."""
    n_steps: int = 0
    """Steps recorded."""

    def experiment_config(self) -> Any:
        """The stored config parsed back into an ExperimentConfig."""
        from llmscaffold.core.config import ExperimentConfig

        return ExperimentConfig.model_validate(self.config)


class SessionInfo(BaseModel):
    """One session of a run: its seed, status, error and recorded step count."""

    model_config = ConfigDict(extra="forbid")

    run_id: str
    """Run it belongs to."""
    session_index: int
    """0-based session number."""
    seed: int
    """Session seed (derived from the run seed and index)."""
    status: str
    """running, done or failed."""
    error: str | None
    """Why it failed, if it did."""
    n_steps: int
    """Steps recorded."""


class RunStore:
    """The SQLite run store; one connection per instance (open one per process)."""

    def __init__(self, path: str | Path = DEFAULT_DB) -> None:
        self.path = str(path)
        self._conn = connect(self.path)
        self._lock = threading.RLock()
        try:
            migrate(self._conn, self.path)
        except BaseException:
            self._conn.close()
            raise

    # -- lifecycle -------------------------------------------------------------------
    def close(self) -> None:
        """Close the connection."""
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
    def start_run(self, config: Any, run_id: str | None = None) -> str:
        """Record a new run (config, seed, versions, git revision); return its id."""
        cfg = _config_dict(config)
        run_id = run_id or f"{cfg.get('name', 'run')}-{datetime.now(timezone.utc):%Y%m%d-%H%M%S}-{uuid.uuid4().hex[:6]}"
        with self._lock, transaction(self._conn) as c:
            c.execute(
                "INSERT INTO runs (run_id, name, config, config_hash, seed, versions, git_rev, created, status)"
                " VALUES (?, ?, ?, ?, ?, ?, ?, ?, 'running')",
                (
                    run_id, str(cfg.get("name", "run")), json.dumps(cfg, sort_keys=True), config_hash(cfg),
                    int(cfg.get("seed", 0)), json.dumps(package_versions()), git_revision(), _now(),
                ),
            )
        return run_id

    def set_run_status(self, run_id: str, status: RunStatus) -> None:
        """Mark a run running, done, failed or interrupted."""
        finished = None if status == "running" else _now()
        with self._lock, transaction(self._conn) as c:
            c.execute("UPDATE runs SET status = ?, finished = ? WHERE run_id = ?", (status, finished, run_id))

    def runs(self, name: str | None = None) -> list[RunInfo]:
        """All runs (optionally of one config name), oldest first."""
        where, args = ("WHERE r.name = ?", (name,)) if name else ("", ())
        return [self._run_info(row) for row in self._query_runs(where, args)]

    def run(self, run_id: str) -> RunInfo:
        """One run; UserError naming the known runs if there is no such id."""
        rows = self._query_runs("WHERE r.run_id = ?", (run_id,))
        if not rows:
            known = [r[0] for r in self._conn.execute("SELECT run_id FROM runs ORDER BY created DESC LIMIT 5")]
            hint = f"recent runs: {', '.join(known)}" if known else "the store has no runs yet"
            raise UserError(f"no run {run_id!r} in {self.path}; {hint}")
        return self._run_info(rows[0])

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

    # -- sessions --------------------------------------------------------------------
    def start_session(self, run_id: str, session_index: int, seed: int) -> None:
        """Mark a session running (new, or resumed after a failure or interruption)."""
        with self._lock, transaction(self._conn) as c:
            c.execute(
                "INSERT INTO sessions (run_id, session_index, seed, status, started) VALUES (?, ?, ?, 'running', ?)"
                " ON CONFLICT (run_id, session_index) DO UPDATE SET status = 'running', error = NULL,"
                " finished = NULL",
                (run_id, session_index, seed, _now()),
            )

    def finish_session(
        self, run_id: str, session_index: int, status: SessionStatus = "done", error: str | None = None
    ) -> None:
        """Mark a session done or failed (with the error text)."""
        with self._lock, transaction(self._conn) as c:
            c.execute(
                "UPDATE sessions SET status = ?, error = ?, finished = ? WHERE run_id = ? AND session_index = ?",
                (status, error, _now(), run_id, session_index),
            )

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
    def add_step(self, record: StepRecord, calls: list[ModelCall] | None = None) -> None:
        """Write one step and its model calls (default: the decision's) in one committed transaction."""
        calls = record.decision.calls if calls is None else calls
        with self._lock, transaction(self._conn) as c:
            c.execute(
                "INSERT INTO steps (run_id, session_index, step, record, status, height_before, height_after,"
                " fell, state_before, state_after, created) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    record.run_id, record.session_index, record.step, record.model_dump_json(),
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

    def steps(self, run_id: str, session_index: int | None = None) -> Iterator[StepRecord]:
        """The run's steps in (session, step) order, streamed from a cursor (constant memory)."""
        sql, args = "SELECT record FROM steps WHERE run_id = ?", [run_id]
        if session_index is not None:
            sql, args = sql + " AND session_index = ?", args + [session_index]
        # A cursor of its own: callers may write to the store while they iterate.
        cur = self._conn.cursor()
        try:
            cur.execute(sql + " ORDER BY session_index, step", args)
            while rows := cur.fetchmany(64):
                for (blob,) in rows:
                    yield StepRecord.model_validate_json(blob)
        finally:
            # A caller that stops iterating after closing the store: the cursor is gone with it.
            with contextlib.suppress(sqlite3.ProgrammingError):
                cur.close()

    def last_step(self, run_id: str, session_index: int) -> StepRecord | None:
        """The last committed step of a session, or None."""
        row = self._conn.execute(
            "SELECT record FROM steps WHERE run_id = ? AND session_index = ? ORDER BY step DESC LIMIT 1",
            (run_id, session_index),
        ).fetchone()
        return StepRecord.model_validate_json(row[0]) if row else None

    def heights(self, run_id: str) -> Iterator[tuple[int, int, int, int]]:
        """(session_index, step, height_before, height_after) per step, without decoding records."""
        cur = self._conn.execute(
            "SELECT session_index, step, height_before, height_after FROM steps WHERE run_id = ?"
            " ORDER BY session_index, step",
            (run_id,),
        )
        yield from cur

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

    # -- benchmark results -----------------------------------------------------------
    def add_bench_result(
        self, bench_id: str, suite: str, item_id: str, model: str, variant: str, sample_index: int = 0,
        raw_response: str | None = None, choice_index: int | None = None, parse_error: str | None = None,
        score: dict[str, Any] | None = None,
    ) -> bool:
        """Record one benchmark answer; False (and nothing written) if that key is already recorded."""
        row = dict(bench_id=bench_id, suite=suite, item_id=item_id, model=model, variant=variant,
                   sample_index=sample_index, raw_response=raw_response, choice_index=choice_index,
                   parse_error=parse_error, score=score)
        return self.add_bench_results([row])[0]

    def add_bench_results(self, rows: Iterable[Mapping[str, Any]]) -> list[bool]:
        """Record many benchmark answers (add_bench_result's arguments as dicts) in one transaction.

        One bool per row, in order: False (and nothing written) where the key was already recorded,
        by an earlier call or an earlier row of the same call.
        """
        values = [bench_values(i, r) for i, r in enumerate(rows)]
        if not values:
            return []
        now = _now()
        with self._lock, transaction(self._conn) as c:
            return [c.execute(INSERT_BENCH, (*v, now)).rowcount == 1 for v in values]

    def bench_keys(self, bench_id: str) -> set[tuple[str, str, str, int]]:
        """(item_id, model, variant, sample_index) of every answer recorded for a bench (resume)."""
        return {tuple(r) for r in self._conn.execute(  # type: ignore[misc]
            "SELECT item_id, model, variant, sample_index FROM bench_results WHERE bench_id = ?", (bench_id,))}

    def bench_results(self, bench_id: str | None = None, suite: str | None = None) -> list[dict[str, Any]]:
        """Recorded benchmark answers (optionally of one bench id and/or suite), in insertion order."""
        clauses, args = [], []
        for column, value in (("bench_id", bench_id), ("suite", suite)):
            if value is not None:
                clauses.append(f"{column} = ?")
                args.append(value)
        where = f"WHERE {' AND '.join(clauses)}" if clauses else ""
        cur = self._conn.execute(
            "SELECT bench_id, suite, item_id, model, variant, sample_index, raw_response, choice_index,"
            f" parse_error, score, created FROM bench_results {where} ORDER BY id",
            args,
        )
        cols = [d[0] for d in cur.description]
        out = []
        for row in cur:
            item = dict(zip(cols, row))
            item["score"] = json.loads(item["score"])
            out.append(item)
        return out

    def execute(self, sql: str, args: tuple | list = ()) -> sqlite3.Cursor:
        """A read-only escape hatch for ad-hoc queries (evals, debugging)."""
        return self._conn.execute(sql, args)
