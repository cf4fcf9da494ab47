"""Named, append-only schema migrations for the run store, and the code that applies them."""

from __future__ import annotations

import sqlite3
from datetime import datetime, timezone
from typing import Callable

from llmscaffold.core.base.types import UserError
from llmscaffold.core.store import answers
from llmscaffold.core.store.errors import StoreError, describe

# Append only: never edit or reorder an entry once released; add a new one instead.
# Each entry is (name, SQL script or a function of the connection that moves data as SQL cannot).
# PRAGMA user_version mirrors how many are applied.
MIGRATIONS: list[tuple[str, str | Callable[[sqlite3.Connection], None]]] = [
    (
        "001_runs_sessions_steps",
        """
        CREATE TABLE runs (
            run_id      TEXT PRIMARY KEY,
            name        TEXT NOT NULL,
            config      TEXT NOT NULL,
            config_hash TEXT NOT NULL,
            seed        INTEGER NOT NULL,
            versions    TEXT NOT NULL,
            git_rev     TEXT,
            created     TEXT NOT NULL,
            finished    TEXT,
            status      TEXT NOT NULL
        );
        CREATE INDEX runs_config_hash ON runs (config_hash, created);

        CREATE TABLE sessions (
            run_id        TEXT NOT NULL REFERENCES runs (run_id) ON DELETE CASCADE,
            session_index INTEGER NOT NULL,
            seed          INTEGER NOT NULL,
            status        TEXT NOT NULL,
            error         TEXT,
            started       TEXT NOT NULL,
            finished      TEXT,
            PRIMARY KEY (run_id, session_index)
        );

        CREATE TABLE steps (
            run_id        TEXT NOT NULL,
            session_index INTEGER NOT NULL,
            step          INTEGER NOT NULL,
            record        TEXT NOT NULL,
            status        TEXT NOT NULL,
            height_before INTEGER NOT NULL,
            height_after  INTEGER NOT NULL,
            fell          INTEGER NOT NULL,
            state_before  TEXT NOT NULL,
            state_after   TEXT NOT NULL,
            created       TEXT NOT NULL,
            PRIMARY KEY (run_id, session_index, step),
            FOREIGN KEY (run_id, session_index)
                REFERENCES sessions (run_id, session_index) ON DELETE CASCADE
        );
        CREATE INDEX steps_height_after ON steps (run_id, height_after);

        CREATE TABLE model_calls (
            id                INTEGER PRIMARY KEY AUTOINCREMENT,
            run_id            TEXT NOT NULL,
            session_index     INTEGER NOT NULL,
            step              INTEGER NOT NULL,
            call_index        INTEGER NOT NULL,
            model             TEXT NOT NULL,
            prompt_tokens     INTEGER NOT NULL,
            completion_tokens INTEGER NOT NULL,
            cost_usd          REAL NOT NULL,
            latency_s         REAL NOT NULL,
            cached            INTEGER NOT NULL,
            sample_index      INTEGER NOT NULL,
            error             TEXT,
            FOREIGN KEY (run_id, session_index, step)
                REFERENCES steps (run_id, session_index, step) ON DELETE CASCADE
        );
        CREATE INDEX model_calls_step ON model_calls (run_id, session_index, step);
        """,
    ),
    (
        "002_bench_results",
        """
        CREATE TABLE bench_results (
            id            INTEGER PRIMARY KEY AUTOINCREMENT,
            bench_id      TEXT NOT NULL,
            suite         TEXT NOT NULL,
            item_id       TEXT NOT NULL,
            model         TEXT NOT NULL,
            variant       TEXT NOT NULL,
            sample_index  INTEGER NOT NULL,
            raw_response  TEXT,
            choice_index  INTEGER,
            parse_error   TEXT,
            score         TEXT NOT NULL,
            created       TEXT NOT NULL,
            UNIQUE (bench_id, item_id, model, variant, sample_index)
        );
        CREATE INDEX bench_results_suite ON bench_results (suite, model);
        """,
    ),
    (
        # One writing process per run (core/store/lease.py): a second resume sees the holder and refuses.
        "003_run_leases",
        """
        CREATE TABLE run_leases (
            run_id     TEXT PRIMARY KEY REFERENCES runs (run_id) ON DELETE CASCADE,
            token      TEXT NOT NULL,
            pid        INTEGER NOT NULL,
            host       TEXT NOT NULL,
            proc_start TEXT,
            acquired   TEXT NOT NULL,
            heartbeat  TEXT NOT NULL
        );
        """,
    ),
    # Each long answer's text once, in answer_texts (core.base.texts): steps.texts, bench_results.raw_sha and
    # llm_responses.text_sha name it by its sha256, and the long answers stored before are moved there.
    ("004_answer_texts", answers.upgrade),
    (
        # The server address each bench answer was asked at, masked (?key=***), as the call record keeps it.
        "005_bench_api_base",
        "ALTER TABLE bench_results ADD COLUMN api_base TEXT",
    ),
    (
        # What a run's data taught an effect learner (`llmscaffold learn`, compare-exploration): one row
        # per (run, test set, N, training seed, learner), the scores as JSON.
        "006_learn_results",
        """
        CREATE TABLE learn_results (
            id         INTEGER PRIMARY KEY AUTOINCREMENT,
            run_id     TEXT NOT NULL REFERENCES runs (run_id) ON DELETE CASCADE,
            test_hash  TEXT NOT NULL,
            n          INTEGER NOT NULL,
            seed       INTEGER NOT NULL,
            learner    TEXT NOT NULL,
            test_rows  INTEGER NOT NULL,
            test_source TEXT NOT NULL,
            scores     TEXT NOT NULL,
            created    TEXT NOT NULL,
            UNIQUE (run_id, test_hash, n, seed, learner)
        );
        CREATE INDEX learn_results_test ON learn_results (test_hash, n);
        """,
    ),
]


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


def applied_migrations(conn: sqlite3.Connection) -> list[str]:
    """Names of the migrations recorded in this database, in the order applied."""
    exists = conn.execute(
        "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'migrations'"
    ).fetchone()
    if not exists:
        return []
    return [r[0] for r in conn.execute("SELECT name FROM migrations ORDER BY id")]


def check_not_newer(conn: sqlite3.Connection, path: str) -> None:
    """Raise UserError if the database was written by a newer schema than this code knows."""
    known = [name for name, _ in MIGRATIONS]
    applied = applied_migrations(conn)
    version = conn.execute("PRAGMA user_version").fetchone()[0]
    unknown = [name for name in applied if name not in known]
    if unknown or version > len(MIGRATIONS) or applied != known[: len(applied)]:
        what = f"unknown migrations {unknown}" if unknown else f"schema version {version}"
        raise UserError(
            f"{path} was written by a newer llmscaffold ({what}); upgrade llmscaffold "
            "(pip install -U llmscaffold) or use another --db"
        )


# Tables another part of llmscaffold may create before the store's own migrations ran.
_OURS_WITHOUT_MIGRATIONS = {"llm_responses", "answer_texts", "sqlite_sequence"}


def check_is_store(conn: sqlite3.Connection, path: str) -> None:
    """Raise UserError if the file is some other program's SQLite database (nothing is written)."""
    tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    foreign = sorted(tables - _OURS_WITHOUT_MIGRATIONS)
    if "migrations" not in tables and foreign:
        raise UserError(
            f"{path} is an SQLite database but not an llmscaffold run store "
            f"(it has tables {', '.join(foreign[:5])}); pass another --db"
        )


def migrate(conn: sqlite3.Connection, path: str) -> list[str]:
    """Apply the pending migrations (each in its own transaction); return the names applied."""
    try:
        check_not_newer(conn, path)
        return _apply(conn)
    except sqlite3.DatabaseError as exc:
        raise StoreError(f"cannot apply the run-store schema: {describe(exc, path)}") from None


def _apply(conn: sqlite3.Connection) -> list[str]:
    conn.execute(
        "CREATE TABLE IF NOT EXISTS migrations ("
        "id INTEGER PRIMARY KEY AUTOINCREMENT, name TEXT NOT NULL UNIQUE, applied TEXT NOT NULL)"
    )
    done = set(applied_migrations(conn))
    ran: list[str] = []
    for number, (name, sql) in enumerate(MIGRATIONS, start=1):
        if name in done:
            continue
        # executescript would commit on its own; wrap each migration so it applies whole or not at all.
        conn.execute("BEGIN IMMEDIATE")
        try:
            if name in set(applied_migrations(conn)):  # another process got there first
                conn.execute("ROLLBACK")
                continue
            if callable(sql):
                sql(conn)
            else:
                for statement in _statements(sql):
                    conn.execute(statement)
            conn.execute("INSERT INTO migrations (name, applied) VALUES (?, ?)", (name, _now()))
            conn.execute(f"PRAGMA user_version = {number}")
            conn.execute("COMMIT")
        except BaseException:
            conn.execute("ROLLBACK")
            raise
        ran.append(name)
    return ran


def _statements(sql: str) -> list[str]:
    # Our migration scripts hold no semicolons inside literals, so a plain split is exact.
    return [s.strip() for s in sql.split(";") if s.strip()]
