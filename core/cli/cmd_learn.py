"""`llmscaffold learn`: train effect models on each run's exploration data and compare what they learned."""

from __future__ import annotations

import argparse

from llmscaffold.core.cli.flags import Console, add_examples, add_shared, progress_on


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the `learn` command."""
    p = sub.add_parser(
        "learn", help="learn effect models from each run's data; learning curves on one shared test set",
        description="Train a gradient-boosted effect model (scikit-learn, extra 'learn') on the first N transitions "
                    "of each run, N equal across runs, over several seeds; test all on one held-out set stratified "
                    "over tower heights and affordance categories, beside the symbolic model's score (the ceiling). "
                    "Writes learn.md, learn.html, results.json, testset.jsonl and figures/ into the folder --out "
                    "(default: learn), and stores the scores in --db (keyed by run, test-set hash, N and seed). "
                    "--json prints the report's figures (results.json) and its tables.",
    )
    add_shared(p, "db")
    p.add_argument("--runs", default=None,
                   help="comma-separated run ids of one world (default: every run of the latest run's world)")
    p.add_argument("--sizes", default=None, help="training sizes N, e.g. 50,100,200 (default: 50,100,200,400 up to "
                                                 "the smallest run)")
    p.add_argument("--seeds", type=int, default=5, help="training seeds per point (default: 5)")
    p.add_argument("--test", default=None, metavar="FILE",
                   help="test on exported rows (.jsonl or .parquet, e.g. an earlier testset.jsonl) instead of a "
                        "generated set")
    p.add_argument("--test-seed", type=int, default=0, help="seed of the generated test set (default: 0)")
    p.add_argument("--test-mode", choices=("symbolic", "kinematic"), default=None,
                   help="labels of the generated test set (default: symbolic if every run is, else kinematic)")
    p.add_argument("--per-cell", type=int, default=30,
                   help="test items per (tower height, affordance category) cell (default: 30)")
    add_shared(p, "out", "json", "no_progress", "quiet", out={"default": "learn"})
    add_examples(p, "llmscaffold learn --db llmscaffold.db --seeds 3 --out learn/",
                 "llmscaffold learn --runs RUN1,RUN2 --sizes 50,100,200 --out learn-two/",
                 "llmscaffold learn --test learn/testset.jsonl --json --quiet > learn.json")
    p.set_defaults(func=run)


def _ints(text: str, flag: str) -> list[int]:
    from llmscaffold.core.base.types import UserError

    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UserError(f"{flag} {text!r}: give whole numbers separated by commas, e.g. 50,100,200") from None
    if not values or min(values) < 1:
        raise UserError(f"{flag} {text!r}: give positive whole numbers separated by commas, e.g. 50,100,200")
    return values


def run(args: argparse.Namespace) -> int:
    """Run the protocol, write the report and print its table."""
    from pathlib import Path

    from llmscaffold.core.base.types import UserError
    from llmscaffold.core.store import RunStore
    from llmscaffold.core.store.outputs import check_output_dir

    run_ids = [r.strip() for r in args.runs.split(",") if r.strip()] if args.runs is not None else None
    if args.runs is not None and not run_ids:
        raise UserError("--runs is empty; give run ids separated by commas (see `llmscaffold run --json`)")
    sizes = _ints(args.sizes, "--sizes") if args.sizes is not None else None
    if args.seeds < 1:
        raise UserError(f"--seeds must be at least 1, got {args.seeds}")
    if args.per_cell < 1:
        raise UserError(f"--per-cell must be at least 1, got {args.per_cell}")
    if not Path(args.db).is_file():
        raise UserError(f"--db {args.db} does not exist; record runs first with `llmscaffold run`")
    from llmscaffold.evals.learning.report import FIGURES, OUTPUTS

    out = check_output_dir(args.out, [*OUTPUTS, *FIGURES], inputs=[args.test] if args.test else (), stores=[args.db])
    from llmscaffold.evals.learning.protocol import SUMMARY_HEAD, Options, run_protocol, summary_rows
    from llmscaffold.evals.learning.report import FIGURE, document, results_json, write
    from llmscaffold.evals.report.doc import tables

    opts = Options(run_ids=run_ids, sizes=sizes, seeds=args.seeds, test=args.test, test_seed=args.test_seed,
                   test_mode=args.test_mode, per_cell=args.per_cell)
    from llmscaffold.core.runtime.progress import bar, counter

    with RunStore(args.db) as store, bar(None, "learn", unit="fit", enabled=progress_on(args)) as b:
        def tick(done: int, total: int) -> None:
            b.total = total
            b.update_to(done)

        result = run_protocol(store, opts, tick if counter(b) else None)
        from llmscaffold.evals.learning.protocol import stored_rows
        from llmscaffold.evals.learning.testset import test_hash

        stored = store.add_learn_results(stored_rows(result))
    written = write(result, out)
    c = result.ceiling
    console = Console(args)
    console.result(f"test set: {len(result.test.transitions)} rows ({result.test.source}); symbolic ceiling: whole "
                   f"effect {c['all']:.3f}, status {c['status']:.3f}\n" + _table(SUMMARY_HEAD, summary_rows(result)))
    for note in result.notes:
        console.note(f"note: {note}")
    console.result(f"stored: {stored} learn results in {args.db} (test set {test_hash(result.test)})\n"
                   f"report: {written.html}\nmarkdown: {written.markdown}")
    console.emit({"store": args.db, "learn_results": stored, "test_hash": test_hash(result.test),
                  "report": written.html, "markdown": written.markdown, "results": written.results, "figure": written.figure, "notes": result.notes,
                  **results_json(result), "tables": tables(document(result, FIGURE))})
    return 0


def _table(head: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip()
                     for r in [head, ["-" * w for w in widths], *rows])
