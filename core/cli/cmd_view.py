"""`llmscaffold view`: an offline HTML viewer of recorded runs (runs, sessions, steps) and bench results."""

from __future__ import annotations

import argparse

from llmscaffold.core.cli.flags import Console, add_examples, add_shared, progress_on


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the `view` command."""
    p = sub.add_parser(
        "view", help="write an offline HTML viewer of recorded runs and bench results (snapshots, prompts, answers)",
        description="Write DIR/index.html (no CDN) into the folder --out, with snapshots beside it in DIR/img; "
                    "arrow keys or j/k step. "
                    "The store's bench results are shown too: items by model, each choice with its physics label.",
    )
    add_shared(p, "db")
    p.add_argument("--run", dest="run_ids", action="append", metavar="RUN_ID",
                   help="run to show (repeatable; default: every run)")
    add_shared(p, "out", out={"required": True})
    p.add_argument("--no-snapshots", action="store_true", help="text only (no physics rendering)")
    p.add_argument("--max-snapshots", type=int, default=None, metavar="N",
                   help="render the snapshots of each run's first N steps only (default: every step; a 40-session "
                        "run takes about a minute on 2 cores)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes rendering the snapshots (default: 2 when there are many)")
    add_shared(p, "no_progress", "quiet")
    add_examples(p, "llmscaffold view --db llmscaffold.db --out view/",
                 "llmscaffold view --run RUN_ID --max-snapshots 20 --out view-one/",
                 "llmscaffold view --no-snapshots --out view/")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the viewer."""
    from pathlib import Path

    from llmscaffold.core.base.types import UserError
    from llmscaffold.core.runtime.progress import bar, counter
    from llmscaffold.core.store import RunStore
    from llmscaffold.core.store.outputs import check_output_dir
    from llmscaffold.evals.viewer.build import build_viewer

    if not Path(args.db).exists():
        raise UserError(f"--db {args.db} does not exist; record a run first with `llmscaffold run`")
    if args.max_snapshots is not None and args.max_snapshots < 0:
        raise UserError(f"--max-snapshots must be 0 or more, got {args.max_snapshots}")
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers must be at least 1, got {args.workers}")
    check_output_dir(args.out, ["index.html"], [args.db], stores=[args.db])
    with RunStore(args.db) as store:
        known = [r.run_id for r in store.runs()]
        run_ids = args.run_ids or known
        for r in run_ids:
            if r not in known:
                raise UserError(f"run {r} is not in {args.db}; its runs: {', '.join(known) or 'none'}")
        with bar(None, "view", unit="item", enabled=progress_on(args)) as b:
            def tick(done: int, total: int) -> None:
                b.total = total
                b.update_to(done)

            page = build_viewer(store, run_ids, Path(args.out), not args.no_snapshots,
                                progress=tick if counter(b) else None, max_snapshots=args.max_snapshots,
                                workers=args.workers)
        n_bench = len({r["bench_id"] for r in store.bench_results()})
    Console(args).result(f"wrote {page} ({len(run_ids)} runs, {n_bench} benches)")
    return 0
