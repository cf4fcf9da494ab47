"""`llmscaffold report`: figures and a Markdown + self-contained HTML report from a run store."""

from __future__ import annotations

import argparse

from llmscaffold.core.cli.flags import Console, add_examples, add_shared, progress_on


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the `report` command."""
    p = sub.add_parser(
        "report", help="write figures and a report (Markdown + HTML) of recorded runs",
        description="Read runs from the store and write the paper's figures (PNG and SVG), report.md and a "
                    "self-contained report.html with tables, significance tests, scene snapshots and, for each run, a "
                    "replay (GIF) of the session with the tallest tower, into the folder --out (default: report). "
                    "--seed draws the bootstrap resamples. --json prints the report's tables, figures and notes.",
    )
    add_shared(p, "db", "out", out={"default": "report"})
    p.add_argument("--runs", default=None, help="comma-separated run ids (default: every run with steps)")
    p.add_argument("--no-snapshots", action="store_true",
                   help="no physics rendering at all: neither scene snapshots nor replays")
    p.add_argument("--no-replay", action="store_true",
                   help="no replay GIF of each run's tallest-tower session (a few seconds per run saved)")
    p.add_argument("--no-exact", action="store_true",
                   help="do not compare random runs with the exact symbolic reach probability")
    p.add_argument("--exact-steps", type=int, default=None,
                   help="compare reach of the tallest tower by this step (at most the run's last) with the exact "
                        "value (default: 10)")
    add_shared(p, "seed", "json", "no_progress", "quiet")
    add_examples(p, "llmscaffold report --db llmscaffold.db --out report/",
                 "llmscaffold report --runs RUN1,RUN2 --no-snapshots --out report-two/",
                 "llmscaffold report --json --quiet > report.json")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Build the report and print where it is."""
    from llmscaffold.core.base.types import UserError
    from llmscaffold.evals.report.build import ReportOptions, build_report

    run_ids = [r.strip() for r in args.runs.split(",") if r.strip()] if args.runs else None
    if args.runs is not None and not run_ids:
        raise UserError("--runs is empty; give run ids separated by commas (see `llmscaffold run --json`)")
    if args.exact_steps is not None and args.exact_steps < 1:
        raise UserError(f"--exact-steps must be at least 1, got {args.exact_steps}")
    _check_store_and_outputs(args, run_ids)
    opts = ReportOptions(run_ids=run_ids, snapshots=not args.no_snapshots, replays=not args.no_replay,
                         exact=not args.no_exact,
                         exact_steps=10 if args.exact_steps is None else args.exact_steps, seed=args.seed)
    from llmscaffold.core.runtime.progress import bar, counter

    with bar(None, "report", unit="part", enabled=progress_on(args)) as b:
        def tick(stage: str, done: int, total: int) -> None:
            b.set_description_str(f"report: {stage}")
            b.total = total
            b.update_to(done)

        result = build_report(args.db, args.out, opts, tick if counter(b) else None)
    console = Console(args)
    console.result(f"report: {result.html}\nmarkdown: {result.markdown}")
    console.note(f"figures: {len(result.figures)} in {result.markdown.parent / 'figures'}")
    if result.replays:
        console.note(f"replays: {len(result.replays)} in {result.markdown.parent / 'replays'}")
    for note in result.notes:
        console.note(f"note: {note}")
    console.emit(report_json(result, args.db))
    return 0


def report_json(result, db: str) -> dict:  # result: evals.report.build.ReportResult
    """The --json document of a report: where it is, its runs, figures, notes and tables (report and reproduce)."""
    return {"store": db, **result.model_dump(mode="json")}


def _check_store_and_outputs(args: argparse.Namespace, run_ids: list[str] | None) -> None:
    """Before anything is written: no output onto the store, no --exact-steps beyond the runs' last step."""
    from pathlib import Path

    from llmscaffold.core.base.types import UserError
    from llmscaffold.core.store import RunStore
    from llmscaffold.core.store.outputs import check_output_dir, store_files

    if not Path(args.db).is_file():
        return  # build_report says so (opening it here would create an empty store)
    protected = store_files(args.db)
    folder = check_output_dir(args.out, ("report.md", "report.html"), stores=[args.db])
    if any(p.parent == folder / "figures" for p in protected):
        raise UserError(f"--out {args.out}: the run store lies in its figures folder, which the report "
                        "rewrites; give another --out")
    if args.exact_steps is None or args.no_exact:
        return
    with RunStore(args.db) as store:
        runs = [store.run(r) for r in run_ids] if run_ids else [r for r in store.runs() if r.n_steps]
    last = max((int(r.config.get("steps", 0)) for r in runs), default=None)
    if last is not None and args.exact_steps > last:
        raise UserError(f"--exact-steps {args.exact_steps} is beyond the last step of the runs reported "
                        f"({last}); give at most {last}")
