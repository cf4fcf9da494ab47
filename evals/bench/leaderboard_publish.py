"""The published leaderboard: every stored row of the generated suites' default benches, one board.

`python -m llmscaffold.evals.bench.leaderboard_publish --db leaderboard.db --out docs/` (what
scripts/leaderboard.sh runs after its benches) gathers the rows that several `bench` runs stored
(reference policies on every item, models on a sample) and writes leaderboard.md/.html/.json/.png/.svg.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any


def default_rows(store: Any, suites: list[str] | None = None) -> list[dict[str, Any]]:
    """Rows of each suite's bench at the default settings (temperature 0, 512 tokens, no notes)."""
    from llmscaffold.evals.bench.runner import BenchConfig, bench_id
    from llmscaffold.evals.suites.catalog import load_suite
    from llmscaffold.evals.suites.generated import generated_ids

    rows: list[dict[str, Any]] = []
    for name in suites or list(generated_ids()):
        suite = load_suite(name)
        bid = bench_id(suite, BenchConfig(suite=name, models=["-"]))
        rows += [{**r, "suite": suite.name} for r in store.bench_results(bid)]
    return rows


def main(argv: list[str] | None = None) -> int:
    """Write the leaderboard of a store's generated-suite benches; 2 with one line on bad input."""
    p = argparse.ArgumentParser(prog="python -m llmscaffold.evals.bench.leaderboard_publish", description=__doc__)
    p.add_argument("--db", required=True, help="the run store the benches wrote")
    p.add_argument("--out", default="docs", help="folder for leaderboard.* (default: docs)")
    p.add_argument("--title", default="llmscaffold leaderboard: generated affordance suites")
    p.add_argument("--include-disagreements", action="store_true")
    args = p.parse_args(argv)
    from llmscaffold.core.base.types import UserError
    from llmscaffold.core.store import RunStore
    from llmscaffold.evals.bench.leaderboard import write

    try:
        if not Path(args.db).is_file():
            raise UserError(f"--db {args.db} does not exist: run the benches first (scripts/leaderboard.sh)")
        with RunStore(args.db) as store:
            rows = default_rows(store)
        if not rows:
            raise UserError(f"{args.db} holds no bench rows of the generated suites")
        paths = write(rows, args.out, include_disagreements=args.include_disagreements, title=args.title)
    except UserError as exc:
        print(f"leaderboard_publish: error: {exc}", file=sys.stderr)
        return 2
    print(f"{len(rows)} rows; " + ", ".join(str(p) for p in paths.values()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
