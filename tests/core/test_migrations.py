"""Schema migrations: applied from empty, recorded by name, idempotent, newer stores refused untouched."""

import sqlite3

import pytest

from llmscaffold.core.base.types import UserError
from llmscaffold.core.store import MIGRATIONS, RunStore
from llmscaffold.core.store.db import connect
from llmscaffold.core.store.migrations import applied_migrations, migrate


def _tables(path):
    with sqlite3.connect(path) as c:
        return {r[0] for r in c.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}


def test_empty_database_gets_every_migration_in_order():
    RunStore("a.db").close()
    conn = sqlite3.connect("a.db")
    assert applied_migrations(conn) == [name for name, _ in MIGRATIONS]
    assert conn.execute("PRAGMA user_version").fetchone()[0] == len(MIGRATIONS)
    assert {"runs", "sessions", "steps", "model_calls", "bench_results", "migrations"} <= _tables("a.db")
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_migration_names_are_unique_and_reopening_applies_nothing():
    names = [n for n, _ in MIGRATIONS]
    assert len(names) == len(set(names))
    RunStore("a.db").close()
    conn = connect("a.db")
    assert migrate(conn, "a.db") == []


def test_partial_database_gets_only_the_missing_migrations():
    conn = connect("a.db")
    conn.execute("CREATE TABLE migrations (id INTEGER PRIMARY KEY AUTOINCREMENT, name TEXT NOT NULL UNIQUE,"
                 " applied TEXT NOT NULL)")
    name, sql = MIGRATIONS[0]
    for stmt in sql.split(";"):
        if stmt.strip():
            conn.execute(stmt)
    conn.execute("INSERT INTO migrations (name, applied) VALUES (?, 'then')", (name,))
    conn.execute("PRAGMA user_version = 1")
    assert "bench_results" not in _tables("a.db")
    assert migrate(conn, "a.db") == [n for n, _ in MIGRATIONS[1:]]
    assert "bench_results" in _tables("a.db")


@pytest.mark.parametrize("how", ["unknown_name", "higher_version"])
def test_store_written_by_newer_schema_is_refused_and_untouched(how):
    store = RunStore("a.db")
    run_id = store.start_run({"name": "x", "seed": 1})
    store.close()
    with sqlite3.connect("a.db") as c:
        if how == "unknown_name":
            c.execute("INSERT INTO migrations (name, applied) VALUES ('999_from_the_future', 'later')")
        else:
            c.execute(f"PRAGMA user_version = {len(MIGRATIONS) + 1}")
    before = open("a.db", "rb").read()
    with pytest.raises(UserError, match="written by a newer llmscaffold.*upgrade"):
        RunStore("a.db")
    assert open("a.db", "rb").read() == before
    with sqlite3.connect("a.db") as c:
        assert c.execute("SELECT run_id FROM runs").fetchall() == [(run_id,)]


def test_not_a_database_is_a_user_error(tmp_path):
    (tmp_path / "junk.db").write_text("hello, not sqlite")
    with pytest.raises(UserError, match="not an SQLite database"):
        RunStore("junk.db")
    with pytest.raises(UserError, match="does not exist"):
        RunStore("no/such/folder/x.db")
    with pytest.raises(UserError, match="is a directory"):
        RunStore(str(tmp_path))


def test_foreign_sqlite_file_is_refused_untouched(tmp_path):
    import hashlib
    import sqlite3

    from llmscaffold.core.base.types import UserError
    from llmscaffold.core.store import RunStore

    path = tmp_path / "other.db"
    conn = sqlite3.connect(path)
    conn.execute("CREATE TABLE runs (x INTEGER)")
    conn.commit()
    conn.close()
    before = hashlib.sha256(path.read_bytes()).hexdigest()
    with pytest.raises(UserError, match="not an llmscaffold run store"):
        RunStore(str(path))
    assert hashlib.sha256(path.read_bytes()).hexdigest() == before


def test_file_with_only_the_response_cache_becomes_a_store(tmp_path):
    from llmscaffold.backends import SQLiteCache
    from llmscaffold.core.store import RunStore

    path = str(tmp_path / "cache-first.db")
    SQLiteCache(path).close() if hasattr(SQLiteCache, "close") else SQLiteCache(path)
    with RunStore(path) as store:
        assert store.runs() == []
