"""`llmscaffold report`: figures and a Markdown + self-contained HTML report from a run store."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the `report` command."""
    p = sub.add_parser(
        "report", help="write figures and a report (Markdown + HTML) of recorded runs",
        description="Read runs from the store and write the paper's figures (PNG and SVG), report.md and a "
                    "self-contained report.html with tables, significance tests and scene snapshots.",
    )
    p.add_argument("--db", default="llmscaffold.db", help="run store (default: llmscaffold.db)")
    p.add_argument("--out", default="report", help="output folder (default: report)")
    p.add_argument("--runs", default=None, help="comma-separated run ids (default: every run with steps)")
    p.add_argument("--no-snapshots", action="store_true", help="do not render scene snapshots")
    p.add_argument("--no-exact", action="store_true",
                   help="do not compare random runs with the exact symbolic reach probability")
    p.add_argument("--exact-steps", type=int, default=10,
                   help="compare reach of the tallest tower by this step (at most the run's last) with the exact "
                        "value (default: 10)")
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed (default: 0)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Build the report and print where it is."""
    from llmscaffold.core.types import UserError
    from llmscaffold.evals.report import ReportOptions, build_report

    run_ids = [r.strip() for r in args.runs.split(",") if r.strip()] if args.runs else None
    if args.runs is not None and not run_ids:
        raise UserError("--runs is empty; give run ids separated by commas (see `llmscaffold run --json`)")
    if args.exact_steps < 1:
        raise UserError(f"--exact-steps must be at least 1, got {args.exact_steps}")
    opts = ReportOptions(run_ids=run_ids, snapshots=not args.no_snapshots, exact=not args.no_exact,
                         exact_steps=args.exact_steps, seed=args.seed)
    result = build_report(args.db, args.out, opts)
    print(f"report: {result.html}")
    print(f"markdown: {result.markdown}")
    print(f"figures: {len(result.figures)} in {result.markdown.parent / 'figures'}")
    for note in result.notes:
        print(f"note: {note}")
    return 0
