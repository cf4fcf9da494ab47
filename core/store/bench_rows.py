"""Benchmark result rows of the run store: the RunStore methods that write and read them."""

from __future__ import annotations

import json
import sqlite3
import threading
from datetime import datetime, timezone
from typing import Any, Iterable, Mapping

from llmscaffold.core.base.texts import kept_once, put_texts
from llmscaffold.core.base.types import UserError
from llmscaffold.core.store.db import json_rows, transaction
from llmscaffold.core.store.errors import guarded

INSERT_BENCH = (
    "INSERT INTO bench_results (bench_id, suite, item_id, model, variant, sample_index, raw_response, raw_sha,"
    " choice_index, parse_error, score, api_base, created) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)"
    " ON CONFLICT (bench_id, item_id, model, variant, sample_index) DO NOTHING"
)
# Built once: json.dumps(..., sort_keys=True) builds an encoder per call.
_SCORE_JSON = json.JSONEncoder(sort_keys=True)
_BENCH_REQUIRED = ("bench_id", "suite", "item_id", "model", "variant")
_BENCH_OPTIONAL = {"sample_index": 0, "raw_response": None, "choice_index": None, "parse_error": None,
                   "score": None, "api_base": None}


def bench_values(i: int, row: Mapping[str, Any]) -> tuple:
    """The bench_results column values of one row (less created); UserError naming a bad field."""
    if not isinstance(row, Mapping):
        raise UserError(f"bench result row {i}: expected a dict of add_bench_result's arguments, "
                        f"got {type(row).__name__}")
    unknown = sorted(set(row) - set(_BENCH_REQUIRED) - set(_BENCH_OPTIONAL))
    missing = [k for k in _BENCH_REQUIRED if k not in row]
    if unknown or missing:
        what = "; ".join(part for part in (
            f"unknown field(s) {', '.join(map(str, unknown))}" if unknown else "",
            f"missing {', '.join(missing)}" if missing else "",
        ) if part)
        raise UserError(f"bench result row {i}: {what}; the fields are "
                        f"{', '.join((*_BENCH_REQUIRED, *_BENCH_OPTIONAL))}")
    get = {**_BENCH_OPTIONAL, **row}
    return (
        get["bench_id"], get["suite"], get["item_id"], get["model"], get["variant"], get["sample_index"],
        get["raw_response"], get["choice_index"], get["parse_error"], _SCORE_JSON.encode(get["score"] or {}),
        _masked(get["api_base"]),
    )


def _masked(api_base: Any) -> str | None:
    # The caller gives the address masked already (LLMClient.address); a real one is masked here too.
    if not api_base:
        return None
    from llmscaffold.backends.scrub import redact_url

    return redact_url(str(api_base), remember=False)


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


class BenchResults:
    """RunStore's benchmark-result methods (they need its path, connection and lock)."""

    path: str
    _conn: sqlite3.Connection
    _lock: threading.RLock

    def add_bench_result(
        self, bench_id: str, suite: str, item_id: str, model: str, variant: str, sample_index: int = 0,
        raw_response: str | None = None, choice_index: int | None = None, parse_error: str | None = None,
        score: dict[str, Any] | None = None, api_base: str | None = None,
    ) -> bool:
        """Record one benchmark answer; False (and nothing written) if that key is already recorded."""
        row = dict(bench_id=bench_id, suite=suite, item_id=item_id, model=model, variant=variant,
                   sample_index=sample_index, raw_response=raw_response, choice_index=choice_index,
                   parse_error=parse_error, score=score, api_base=api_base)
        return self.add_bench_results([row])[0]

    @guarded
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
            # a long answer once, in answer_texts (core.base.texts): the response cache names the same text
            shas = iter(put_texts(c, [v[6] for v in values if kept_once(v[6])]))
            values = [(*v[:6], v[6], None, *v[7:]) if not kept_once(v[6]) else (*v[:6], None, next(shas), *v[7:])
                      for v in values]
            return [c.execute(INSERT_BENCH, (*v, now)).rowcount == 1 for v in values]

    @guarded
    def bench_keys(self, bench_id: str) -> set[tuple[str, str, str, int]]:
        """(item_id, model, variant, sample_index) of every answer recorded for a bench (resume)."""
        return {tuple(r) for r in self._conn.execute(  # type: ignore[misc]
            "SELECT item_id, model, variant, sample_index FROM bench_results WHERE bench_id = ?", (bench_id,))}

    @guarded
    def bench_results(self, bench_id: str | None = None, suite: str | None = None) -> list[dict[str, Any]]:
        """Recorded benchmark answers (optionally of one bench id and/or suite), in insertion order."""
        clauses, args = [], []
        for column, value in (("bench_id", bench_id), ("suite", suite)):
            if value is not None:
                clauses.append(f"{column} = ?")
                args.append(value)
        where = f"WHERE {' AND '.join(clauses)}" if clauses else ""
        # raw_response: its text in answer_texts, or (a row stored before) in the row itself
        cur = self._conn.execute(
            "SELECT bench_id, suite, item_id, model, variant, sample_index,"
            " CASE WHEN raw_sha IS NULL THEN raw_response ELSE (SELECT text FROM answer_texts WHERE sha256 = raw_sha)"
            " END AS raw_response, choice_index,"
            f" parse_error, score, api_base, created FROM bench_results {where} ORDER BY id",
            args,
        )
        return json_rows(cur, "score")
