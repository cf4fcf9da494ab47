"""`llmscaffold view`: an offline HTML viewer of recorded runs (runs, sessions, steps)."""

from __future__ import annotations

import argparse
import sys


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the `view` command."""
    p = sub.add_parser(
        "view", help="write an offline HTML viewer of recorded runs (snapshots, prompts, answers, candidates)",
        description="Write DIR/index.html (no CDN) with snapshots beside it in DIR/img; arrow keys or j/k step.",
    )
    p.add_argument("--db", default="llmscaffold.db", help="run store file (default: llmscaffold.db here)")
    p.add_argument("--run", dest="run_ids", action="append", metavar="RUN_ID",
                   help="run to show (repeatable; default: every run)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--no-snapshots", action="store_true", help="text only (no physics rendering)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the viewer."""
    from pathlib import Path

    from llmscaffold.core.store import RunStore
    from llmscaffold.core.store.outputs import check_output_dir
    from llmscaffold.core.types import UserError
    from llmscaffold.evals.viewer import build_viewer

    if not Path(args.db).exists():
        raise UserError(f"--db {args.db} does not exist; record a run first with `llmscaffold run`")
    check_output_dir(args.out, ["index.html"], [args.db], stores=[args.db])
    with RunStore(args.db) as store:
        known = [r.run_id for r in store.runs()]
        run_ids = args.run_ids or known
        for r in run_ids:
            if r not in known:
                raise UserError(f"run {r} is not in {args.db}; its runs: {', '.join(known) or 'none'}")
        bar = None
        if sys.stderr.isatty():
            from tqdm import tqdm

            bar = tqdm(desc="view", unit="step", leave=False)
        try:
            page = build_viewer(store, run_ids, Path(args.out), not args.no_snapshots,
                                progress=(lambda k: bar.update(k - bar.n)) if bar else None)
        finally:
            if bar:
                bar.close()
    print(f"wrote {page} ({len(run_ids)} runs)")
    return 0
