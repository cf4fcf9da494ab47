"""Export a run's steps as (state, action, effect, next state) rows: JSONL or Parquet, streamed."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

from llmscaffold.core.base.records import StepRecord
from llmscaffold.core.base.types import UserError
from llmscaffold.core.store.lease import Holder
from llmscaffold.core.store.outputs import atomic_output, store_files
from llmscaffold.core.store.store import RunStore

FORMATS = (".jsonl", ".parquet")
_BATCH = 256


def _relation(r: Any) -> dict[str, Any]:
    return {"kind": r.kind, "subject": r.subject, "object": r.object}


@dataclass(frozen=True)
class Exported:
    """What an export wrote: rows, the run's status then, and its live writer (if still being written)."""

    rows: int
    status: str
    writer: Holder | None


def step_row(rec: StepRecord, run_status: str | None = None) -> dict[str, Any] | None:
    """One learning example from a step (None when the policy chose no action)."""
    action = rec.decision.action
    if action is None:
        return None
    before = {(r.kind, r.subject, r.object) for r in rec.relations_before}
    after = {(r.kind, r.subject, r.object) for r in rec.relations_after}
    delta = [
        [round(a - b, 6) for a, b in zip(pa.position, pb.position)]
        for pb, pa in zip(rec.state_before.poses, rec.state_after.poses)
    ]

    def rels(keys: set[tuple[str, int, int]]) -> list[dict[str, Any]]:
        return [{"kind": k, "subject": s, "object": o} for k, s, o in sorted(keys)]

    return {
        "run_id": rec.run_id,
        "run_status": run_status,
        "session_index": rec.session_index,
        "step": rec.step,
        "mode": rec.mode,
        "state": {**rec.state_before.to_minimal(), "state_id": rec.state_before.state_id,
                  "relations": [_relation(r) for r in rec.relations_before]},
        "action": {"source": action.source, "target": action.target, "position": action.position,
                   "text": action.sentence(rec.state_before.objects)},
        "effect": {
            "status": rec.status.value, "moved": list(rec.moved), "fell": rec.fell,
            "height_before": rec.height_before, "height_after": rec.height_after, "delta": delta,
            "relations_added": rels(after - before), "relations_removed": rels(before - after),
        },
        "next_state": {**rec.state_after.to_minimal(), "state_id": rec.state_after.state_id,
                       "relations": [_relation(r) for r in rec.relations_after]},
    }


def rows(store: RunStore, run_id: str, run_status: str | None = None) -> Iterator[dict[str, Any]]:
    """The run's examples in (session, step) order, streamed (run_status: recorded in each row)."""
    for rec in store.steps(run_id):
        row = step_row(rec, run_status)
        if row is not None:
            yield row


def _schema() -> Any:
    import pyarrow as pa

    rel = pa.list_(pa.struct([("kind", pa.string()), ("subject", pa.int32()), ("object", pa.int32())]))
    obj = pa.struct([("shape", pa.string()), ("color", pa.string()), ("size", pa.float64()), ("mass", pa.float64())])
    state = pa.struct([
        ("objects", pa.list_(obj)), ("poses", pa.list_(pa.list_(pa.float64()))),
        ("state_id", pa.string()), ("relations", rel),
    ])
    return pa.schema([
        ("run_id", pa.string()), ("run_status", pa.string()), ("session_index", pa.int32()), ("step", pa.int32()), ("mode", pa.string()),
        ("state", state),
        ("action", pa.struct([("source", pa.int32()), ("target", pa.int32()), ("position", pa.string()),
                              ("text", pa.string())])),
        ("effect", pa.struct([
            ("status", pa.string()), ("moved", pa.list_(pa.int32())), ("fell", pa.bool_()),
            ("height_before", pa.int32()), ("height_after", pa.int32()),
            ("delta", pa.list_(pa.list_(pa.float64()))), ("relations_added", rel), ("relations_removed", rel),
        ])),
        ("next_state", state),
    ])


def export_run(store: RunStore, run_id: str, out: str | Path) -> int:
    """Write the run's examples to out (.jsonl or .parquet); return the number of rows."""
    return export(store, run_id, out).rows


def export(store: RunStore, run_id: str, out: str | Path) -> Exported:
    """Write the run's examples to out, whole or not at all, never onto the store; say what was written."""
    out = Path(out)
    if out.suffix not in FORMATS:
        raise UserError(f"--out {out}: the file name must end in .jsonl or .parquet")
    if not out.parent.exists():
        raise UserError(f"--out {out}: folder {out.parent} does not exist")
    store.run(run_id)  # UserError for an unknown run, before creating the file
    write = _write_jsonl if out.suffix == ".jsonl" else _write_parquet
    with atomic_output(out, store_files(store.path)) as tmp, store.snapshot():
        # one read transaction: the status recorded is the status of the steps written
        status, writer = store.live_status(run_id)
        n = write(store, run_id, tmp, status)
    return Exported(rows=n, status=status, writer=writer)


def _write_jsonl(store: RunStore, run_id: str, path: Path, status: str) -> int:
    n = 0
    with open(path, "w", encoding="utf-8") as fh:
        for row in rows(store, run_id, status):
            fh.write(json.dumps(row, separators=(",", ":")) + "\n")
            n += 1
    return n


def _write_parquet(store: RunStore, run_id: str, path: Path, status: str) -> int:
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = _schema()
    n, batch = 0, []
    with pq.ParquetWriter(str(path), schema) as writer:
        for row in rows(store, run_id, status):
            batch.append(row)
            if len(batch) >= _BATCH:
                writer.write_table(pa.Table.from_pylist(batch, schema=schema))
                n, batch = n + len(batch), []
        if batch or n == 0:
            writer.write_table(pa.Table.from_pylist(batch, schema=schema))
            n += len(batch)
    return n
