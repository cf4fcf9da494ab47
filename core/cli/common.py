"""Small pieces several commands share (argparse only at import: --help stays fast)."""

from __future__ import annotations

from typing import Any


def run_or_latest(store: Any, run_id: str | None, db: str) -> str:
    """run_id if given, else the store's newest run; UserError when the store has none."""
    from llmscaffold.core.base.types import UserError

    if run_id is not None:
        return run_id
    runs = store.runs()
    if not runs:
        raise UserError(f"{db} has no runs; record one with `llmscaffold run`")
    return runs[-1].run_id
