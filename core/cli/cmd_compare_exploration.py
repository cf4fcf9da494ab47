"""`llmscaffold compare-exploration`: random, the LLM, the curious policies and the oracle at one budget."""

from __future__ import annotations

import argparse

from llmscaffold.core.cli.flags import Console, add_examples, add_shared, progress_on


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the `compare-exploration` command."""
    p = sub.add_parser(
        "compare-exploration", help="LLM scaffolding against curious robots: every policy at one budget, "
                                    "towers, coverage, what the data teaches, cost",
        description="Run random, llm, novelty, uncertainty, progress and oracle at equal budgets (sessions x steps) "
                    "on the paper's settings and a mixed-shape one, several seeds each, recording every step in --db "
                    "(a re-run continues where it stopped). Then per policy: the tallest tower and when, coverage "
                    "(outcome classes and relation graphs per 100 steps), the effect learner's held-out accuracy "
                    "at equal N (stored in --db), and the LLM's calls, tokens and time. Writes exploration.md, "
                    "exploration.html, exploration.json and figures/ under --out.",
    )
    # the names are evals.exploration.plan's SETTINGS, DEFAULT_SETTINGS and POLICIES (not imported: --help stays light)
    p.add_argument("--settings", default=None,
                   help="comma-separated, of exp1, exp2, exp3, exp5, mixed (default: exp2,exp5,mixed)")
    p.add_argument("--policies", default=None,
                   help="comma-separated (default: random,llm,novelty,uncertainty,progress,oracle)")
    p.add_argument("--seeds", type=int, default=3, help="run seeds per policy and setting (default: 3)")
    p.add_argument("--sessions", type=int, default=20, help="sessions per run (default: 20)")
    p.add_argument("--steps", type=int, default=10, help="steps per session (default: 10)")
    p.add_argument("--mode", choices=("arm", "kinematic", "symbolic"), default="symbolic",
                   help="execution fidelity (default: symbolic)")
    p.add_argument("--model", default="local/smollm2", help="model of the llm policy (default: local/smollm2, "
                                                            "the embedded one)")
    p.add_argument("--sizes", default="50,100,200", help="training sizes N of the learning curves (default: "
                                                         "50,100,200; at most sessions x steps)")
    p.add_argument("--learn-seeds", type=int, default=3, help="training seeds per point (default: 3)")
    p.add_argument("--per-cell", type=int, default=30,
                   help="held-out test items per (tower height, affordance category) cell (default: 30)")
    add_shared(p, "db", "out", "json", "no_progress", "quiet", out={"default": "exploration"})
    add_examples(p, "llmscaffold compare-exploration --out exploration/",
                 "llmscaffold compare-exploration --settings exp2 --seeds 1 --model gpt-3.5-turbo --out one/",
                 "llmscaffold compare-exploration --policies random,uncertainty --sizes 200 --json --quiet > gain.json")
    p.set_defaults(func=run)


def _names(text: str, flag: str) -> tuple[str, ...]:
    from llmscaffold.core.base.types import UserError

    names = tuple(dict.fromkeys(v.strip() for v in text.split(",") if v.strip()))
    if not names:
        raise UserError(f"{flag} is empty; give names separated by commas")
    return names


def run(args: argparse.Namespace) -> int:
    """Run the comparison, store its learn results, write the report and print its tables."""
    from pathlib import Path

    from llmscaffold.core.base.types import UserError
    from llmscaffold.core.cli.cmd_learn import _ints, _table
    from llmscaffold.core.store.outputs import check_output_dir
    from llmscaffold.evals.exploration import DEFAULT_SETTINGS, POLICIES, compare, plan
    from llmscaffold.evals.exploration.report import (
        HEAD, OUTPUTS, accuracy_rows, cost_rows, results_json, tower_rows, write,
    )

    for flag in ("learn_seeds", "per_cell"):
        if getattr(args, flag) < 1:
            raise UserError(f"--{flag.replace('_', '-')} must be at least 1, got {getattr(args, flag)}")
    if not args.model.strip():
        raise UserError("--model is empty; give a model name such as local/smollm2, or drop it")
    sizes = tuple(_ints(args.sizes, "--sizes"))
    settings = DEFAULT_SETTINGS if args.settings is None else _names(args.settings, "--settings")
    policies = POLICIES if args.policies is None else _names(args.policies, "--policies")
    planned = plan(settings, policies, args.seeds,
                   args.sessions, args.steps, args.mode, args.model)
    if max(sizes) > args.sessions * args.steps:
        raise UserError(f"--sizes {max(sizes)} is more than a run's {args.sessions * args.steps} steps "
                        "(sessions x steps); give smaller sizes or more sessions")
    out = check_output_dir(args.out, [*OUTPUTS], stores=[args.db])
    console = Console(args)
    with console.human():  # under --json the progress lines go to stderr
        results = compare(planned, args.db, sizes, args.learn_seeds, args.per_cell, progress=progress_on(args),
                          say=lambda msg: console.note(f"compare-exploration: {msg}"))
    header = dict(sessions=args.sessions, steps=args.steps, seeds=args.seeds, mode=args.mode, model=args.model,
                  learn_seeds=args.learn_seeds)
    written = write(results, header, Path(out))
    for r in results:
        costs = cost_rows(r)
        console.result("\n".join([
            f"\n{r.setting}: {r.objects}; {', '.join(r.positions)} (tallest possible {r.tallest_possible})",
            _table(HEAD, tower_rows(r)),
            f"whole effect right, held-out ({len(r.learn.test.transitions)} items; symbolic model "
            f"{r.learn.ceiling['all']:.3f}):",
            _table(["policy", *(f"N={n}" for n in r.learn.sizes)], accuracy_rows(r)),
            *([_table(["policy", "calls", "tokens", "model s", "choosing s"], costs)] if costs else []),
        ]))
    console.result(f"\nreport: {written['html']}\nmarkdown: {written['markdown']}")
    console.emit({"store": args.db, "report": written["html"], "markdown": written["markdown"],
                  **results_json(results, header)})
    return 0
