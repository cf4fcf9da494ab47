"""A step record's answers stored once: taken out of the record's JSON into answer_texts, put back on read.

A step's record keeps every answer of the step (the decision's, each parse failure's and each request
for new actions); the response cache keeps the same answers. Stored, the record holds '' where a long
answer was (core.base.texts.kept_once) and steps.texts names each by its sha256 ({"raw": sha, "failures.0":
sha, ...}); reading puts the answers back, so the record read is the record written, byte for byte.
"""

from __future__ import annotations

import json
import sqlite3
from typing import Any, Iterator

from pydantic import ValidationError

from llmscaffold.core.base.records import StepRecord
from llmscaffold.core.base.texts import SCHEMA as TEXTS_SCHEMA
from llmscaffold.core.base.texts import KEEP_ONCE_FROM, add_column, get_texts, kept_once, put_texts
from llmscaffold.core.store.errors import StoreError

_LISTS = ("failures", "new_sets")
_BATCH = 256


def answers_of(record: StepRecord) -> dict[str, str]:
    """The record's answers by where they are: 'raw' (the decision's), 'failures.I', 'new_sets.I'."""
    d = record.decision
    out = {} if d.raw_response is None else {"raw": d.raw_response}
    for name in _LISTS:
        out.update((f"{name}.{i}", item.raw_response) for i, item in enumerate(getattr(d, name)))
    return out


def with_answers(record: StepRecord, answers: dict[str, str]) -> StepRecord:
    """The record with the answers at their places (answers_of's keys); the record itself if none."""
    if not answers:
        return record
    d = record.decision
    update: dict[str, Any] = {}
    if "raw" in answers:
        update["raw_response"] = answers["raw"]
    for name in _LISTS:
        items = getattr(d, name)
        if any(f"{name}.{i}" in answers for i in range(len(items))):
            update[name] = [item.model_copy(update={"raw_response": answers[f"{name}.{i}"]})
                            if f"{name}.{i}" in answers else item for i, item in enumerate(items)]
    return record.model_copy(update={"decision": d.model_copy(update=update)})


def store_answers(conn: sqlite3.Connection, record: StepRecord) -> tuple[str, str | None]:
    """(the record's JSON without its long answers, steps.texts) with those answers written to answer_texts."""
    answers = {where: text for where, text in answers_of(record).items() if kept_once(text)}
    if not answers:
        return record.model_dump_json(), None
    shas = put_texts(conn, answers.values())
    blank = with_answers(record, dict.fromkeys(answers, ""))
    return blank.model_dump_json(), json.dumps(dict(zip(answers, shas)), separators=(",", ":"))


def refs_of(texts: Any) -> dict[str, str]:
    """steps.texts read back ({} for a record that holds its answers itself); ValueError if it is not ours."""
    if texts is None:
        return {}
    refs = json.loads(texts)
    if not isinstance(refs, dict) or not all(isinstance(v, str) for v in refs.values()):
        raise ValueError("steps.texts is not a map of answer hashes")
    return refs


def read_records(conn: sqlite3.Connection, path: str, rows: list[tuple], run_id: str) -> Iterator[StepRecord]:
    """The records of (record, session, step, texts) rows with their answers back (one query for the texts).

    Each is decoded only when asked for: a batch of decoded records would hold many times their JSON.
    StoreError (one line) for a record or answer that does not read back.
    """
    refs = []
    for _, session, step, texts in rows:
        try:
            refs.append(refs_of(texts))
        except ValueError as exc:
            raise _unreadable(path, run_id, session, step, str(exc)) from None
    found = get_texts(conn, (sha for r in refs for sha in r.values()))
    for (blob, session, step, _), ref in zip(rows, refs):
        try:
            record = StepRecord.model_validate_json(blob)
        except ValidationError as exc:
            from llmscaffold.core.base.types import short_error

            raise _unreadable(path, run_id, session, step, short_error(exc)) from None
        missing = [sha for sha in ref.values() if sha not in found]
        if missing:
            raise _unreadable(path, run_id, session, step, f"its answer {missing[0][:12]} is gone")
        yield with_answers(record, {where: found[sha] for where, sha in ref.items()})


def _unreadable(path: str, run_id: str, session_index: int, step: int, why: str) -> StoreError:
    where = f"step {step} of session {session_index} of run {run_id}"
    return StoreError(f"{path}: the record of {where} does not read back ({why}); "
                      "the store was edited or damaged: restore it from a backup or use another --db")


def upgrade(conn: sqlite3.Connection) -> None:
    """The store's part of migration 004: the columns that name texts, and every stored answer moved there.

    Runs in the migration's transaction. The response cache (backends.cache) adds its column itself
    when it opens a table made before; its old rows' texts are moved here too.
    """
    conn.execute(TEXTS_SCHEMA)
    add_column(conn, "steps", "texts")
    add_column(conn, "bench_results", "raw_sha")
    last = 0
    while rows := conn.execute("SELECT rowid, record FROM steps WHERE rowid > ? AND texts IS NULL ORDER BY rowid"
                               " LIMIT ?", (last, _BATCH)).fetchall():
        for rowid, blob in rows:
            last = rowid
            try:
                record = StepRecord.model_validate_json(blob)
            except ValueError:  # a damaged record stays as it is: reading it says so
                continue
            stripped, texts = store_answers(conn, record)
            if texts is not None:
                conn.execute("UPDATE steps SET record = ?, texts = ? WHERE rowid = ?", (stripped, texts, rowid))
    _move(conn, "bench_results", "id", "raw_response", "raw_sha", None)
    has_cache = conn.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'llm_responses'").fetchone()
    if has_cache:
        add_column(conn, "llm_responses", "text_sha")
        _move(conn, "llm_responses", "rowid", "text", "text_sha", "")


def _move(conn: sqlite3.Connection, table: str, key: str, text: str, sha: str, blank: str | None) -> None:
    # A few hundred rows at a time: a store of huge answers is moved without holding them all.
    last = 0
    while rows := conn.execute(f"SELECT {key}, {text} FROM {table} WHERE {key} > ? AND {sha} IS NULL"
                               f" AND LENGTH({text}) >= ? ORDER BY {key} LIMIT ?",
                               (last, KEEP_ONCE_FROM, _BATCH)).fetchall():
        last = rows[-1][0]
        shas = put_texts(conn, [r[1] for r in rows])
        conn.executemany(f"UPDATE {table} SET {text} = ?, {sha} = ? WHERE {key} = ?",
                         [(blank, h, r[0]) for r, h in zip(rows, shas)])
