"""`llmscaffold reproduce`: every paper preset with the policies it is compared with, then the report."""

from __future__ import annotations

import argparse

from llmscaffold.core.cli.flags import Console, add_examples, add_shared, progress_on


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the `reproduce` command."""
    p = sub.add_parser(
        "reproduce", help="run every paper preset (the LLM and the random baseline) and write the report",
        description="Run each preset of `llmscaffold experiments` with the LLM policy, and with the random "
                    "baseline where the paper compares with it, recording every step in --db (re-running "
                    "continues where it stopped), then write the report with the paper's reported outcomes "
                    "beside this run's into the folder --out (required unless --dry-run). --json prints the report's "
                    "tables, figures and notes (with --dry-run: the plan).",
    )
    p.add_argument("--model", help="model of the llm policy (default: gpt-3.5-turbo, the paper's, when "
                                   "OPENAI_API_KEY is set; else local/smollm2, the embedded model; "
                                   "local/gemma3-270m is the second embedded one)")
    p.add_argument("--sessions", type=int, help="sessions per run (default: the presets' 40)")
    p.add_argument("--steps", type=int, help="steps per session (default: the presets' 10)")
    p.add_argument("--mode", choices=("arm", "kinematic", "symbolic"),
                   help="execution fidelity (default: the presets' arm, as the paper)")
    p.add_argument("--api-base", metavar="URL",
                   help="OpenAI-compatible server for --model openai/<name> (llama.cpp server, vLLM, LM Studio)")
    from llmscaffold.core.cli.cmd_run import add_timeout_flag

    add_timeout_flag(p)
    add_shared(p, "db", "out")
    p.add_argument("--dry-run", action="store_true",
                   help="print the plan (runs, model calls, cost where LiteLLM knows the price) and run nothing")
    p.add_argument("--no-snapshots", action="store_true", help="no scene snapshots in the report")
    add_shared(p, "json", "no_progress", "quiet")
    add_examples(p, "llmscaffold reproduce --out repro/ --mode symbolic",
                 "llmscaffold reproduce --dry-run --model gpt-3.5-turbo",
                 "llmscaffold reproduce --out repro/ --sessions 5 --mode symbolic --json --quiet > repro.json")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the plan, or run it and write the report."""
    from llmscaffold.core.base.types import UserError
    from llmscaffold.core.cli.cmd_run import client_flags
    from llmscaffold.evals.experiments.reproduce import plan, plan_lines, reproduce

    for flag in ("sessions", "steps"):
        value = getattr(args, flag)
        if value is not None and value < 1:
            raise UserError(f"--{flag} must be at least 1, got {value}")
    if args.model is not None and not args.model.strip():
        raise UserError("--model is empty; give a model name such as gpt-3.5-turbo or local/smollm2, or drop it")
    if not args.dry_run and not args.out:
        raise UserError("give --out DIR for the report (or --dry-run to print the plan)")
    runs = plan(args.model, args.sessions, args.mode, args.steps, client_flags(args))
    console = Console(args)
    if args.dry_run:
        console.result("\n".join(plan_lines(runs)))
        console.emit({"plan": [r.model_dump(mode="json") for r in runs], "lines": plan_lines(runs)})
        return 0
    _check_outputs(args)
    result = reproduce(runs, args.db, args.out, progress=progress_on(args),
                       say=lambda msg: console.note(f"reproduce: {msg}"), snapshots=not args.no_snapshots)
    console.result(f"report: {result.html}\nmarkdown: {result.markdown}\nstore: {args.db} ({len(result.runs)} runs)")
    from llmscaffold.core.cli.cmd_report import report_json

    console.emit(report_json(result, args.db))
    return 0


def _check_outputs(args: argparse.Namespace) -> None:
    """Before anything runs: the report may not be written onto the store."""
    from llmscaffold.core.store.outputs import check_output_dir

    check_output_dir(args.out, ("report.md", "report.html"), stores=[args.db])
