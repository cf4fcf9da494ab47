"""`llmscaffold export`: a run's steps as (state, action, effect, next state) JSONL or Parquet rows."""

from __future__ import annotations

import argparse
import json
import sys

from llmscaffold.core.cli.flags import Console, add_examples, add_shared


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the `export` command."""
    p = sub.add_parser(
        "export", help="export a run as (state, action, effect, next state) rows (.jsonl or .parquet)",
        description="Write one row per executed step, for effect-prediction learning, to the file --out "
                    "(.jsonl or .parquet). --json prints {run_id, rows, out, status}.",
    )
    add_shared(p, "db")
    p.add_argument("--run", dest="run_id", metavar="RUN_ID", help="run to export (default: the latest run)")
    add_shared(p, "out", "json", "quiet", out={"required": True, "metavar": "FILE"})
    add_examples(p, "llmscaffold export --run RUN_ID --out data.parquet",
                 "llmscaffold export --db runs.db --out data.jsonl --json")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Export the run."""
    from pathlib import Path

    from llmscaffold.core.base.types import UserError
    from llmscaffold.core.cli.common import run_or_latest
    from llmscaffold.core.store import RunStore
    from llmscaffold.core.store.export import export

    if not Path(args.db).exists():
        raise UserError(f"--db {args.db} does not exist; record a run first with `llmscaffold run`")
    with RunStore(args.db) as store:
        run_id = run_or_latest(store, args.run_id, args.db)
        done = export(store, run_id, args.out)
    note = _partial_note(run_id, done.status, done.writer, args.db)
    console = Console(args)
    if note:
        console.warn(f"llmscaffold export: note: {note}")
    if args.json:
        json.dump({"run_id": run_id, "rows": done.rows, "out": args.out, "status": done.status}, sys.stdout)
        sys.stdout.write("\n")
    else:
        console.result(f"wrote {done.rows} rows of run {run_id} ({done.status}) to {args.out}")
    return 0


def _partial_note(run_id: str, status: str, writer, db: str) -> str | None:
    """One line when the export holds less than a finished run (every row records the status)."""
    from llmscaffold.core.store.resume import resume_command

    if status == "running":
        who = f" by {writer.describe()}" if writer is not None else ""
        return (f"run {run_id} is still being written{who}: the export holds the steps recorded so far "
                "(run_status 'running' in every row); export again when the run is done")
    if status in ("interrupted", "failed"):
        return (f"run {run_id} is {status}: the export holds only its recorded steps (run_status "
                f"'{status}' in every row); finish it with {resume_command(run_id, db)}")
    return None
