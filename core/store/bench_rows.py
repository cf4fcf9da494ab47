"""Benchmark result rows for the run store: the insert statement and a row's column values."""

from __future__ import annotations

import json
from typing import Any, Mapping

from llmscaffold.core.types import UserError

INSERT_BENCH = (
    "INSERT INTO bench_results (bench_id, suite, item_id, model, variant, sample_index, raw_response,"
    " choice_index, parse_error, score, created) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)"
    " ON CONFLICT (bench_id, item_id, model, variant, sample_index) DO NOTHING"
)
# Built once: json.dumps(..., sort_keys=True) builds an encoder per call.
_SCORE_JSON = json.JSONEncoder(sort_keys=True)
_BENCH_REQUIRED = ("bench_id", "suite", "item_id", "model", "variant")
_BENCH_OPTIONAL = {"sample_index": 0, "raw_response": None, "choice_index": None, "parse_error": None,
                   "score": None}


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
    )
