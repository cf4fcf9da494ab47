"""Learn results of the run store: what each run's data taught an effect learner, keyed by run, test set and N."""

from __future__ import annotations

import json
import sqlite3
import threading
from datetime import datetime, timezone
from typing import Any, Iterable, Mapping

from llmscaffold.core.base.types import UserError
from llmscaffold.core.store.db import json_rows, transaction
from llmscaffold.core.store.errors import guarded

LEARN_FIELDS = ("run_id", "test_hash", "n", "seed", "learner", "test_rows", "test_source", "scores")
"""The fields of one learn result (all required)."""
_INSERT = (
    "INSERT INTO learn_results (run_id, test_hash, n, seed, learner, test_rows, test_source, scores, created)"
    " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?) ON CONFLICT (run_id, test_hash, n, seed, learner) DO UPDATE SET"
    " test_rows = excluded.test_rows, test_source = excluded.test_source, scores = excluded.scores,"
    " created = excluded.created"
)


def _values(i: int, row: Mapping[str, Any]) -> tuple:
    if not isinstance(row, Mapping) or set(row) != set(LEARN_FIELDS):
        got = sorted(row) if isinstance(row, Mapping) else type(row).__name__
        raise UserError(f"learn result {i}: give exactly the fields {', '.join(LEARN_FIELDS)}, got {got}")
    return (str(row["run_id"]), str(row["test_hash"]), int(row["n"]), int(row["seed"]), str(row["learner"]),
            int(row["test_rows"]), str(row["test_source"]), json.dumps(row["scores"], sort_keys=True))


class LearnResults:
    """RunStore's learn-result methods (they need its connection and lock)."""

    _conn: sqlite3.Connection
    _lock: threading.RLock

    @guarded
    def add_learn_results(self, rows: Iterable[Mapping[str, Any]]) -> int:
        """Record learn results (LEARN_FIELDS as dicts) in one transaction; a repeated key is replaced."""
        values = [_values(i, r) for i, r in enumerate(rows)]
        now = datetime.now(timezone.utc).isoformat(timespec="milliseconds")
        with self._lock, transaction(self._conn) as c:
            for v in values:
                c.execute(_INSERT, (*v, now))
        return len(values)

    @guarded
    def learn_results(self, run_ids: Iterable[str] | None = None, test_hash: str | None = None) -> list[dict[str, Any]]:
        """Recorded learn results (of some runs and/or one test set), by run, N and seed."""
        clauses, args = [], []
        if run_ids is not None:
            ids = list(run_ids)
            clauses.append(f"run_id IN ({', '.join('?' * len(ids))})" if ids else "0")
            args.extend(ids)
        if test_hash is not None:
            clauses.append("test_hash = ?")
            args.append(test_hash)
        where = f"WHERE {' AND '.join(clauses)}" if clauses else ""
        cur = self._conn.execute(
            f"SELECT {', '.join(LEARN_FIELDS)}, created FROM learn_results {where} ORDER BY run_id, n, seed, id", args)
        return json_rows(cur, "scores")
