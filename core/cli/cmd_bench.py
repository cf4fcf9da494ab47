"""`llmscaffold bench`: frozen-state benchmarks of models x prompt variants (and freezing states)."""

from __future__ import annotations

import argparse
import contextlib
import sys
from typing import Iterator

from llmscaffold.core.cli.flags import Console, add_examples, add_shared, progress_on


def _csv(text: str) -> list[str]:
    return [p.strip() for p in text.split(",") if p.strip()]


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the `bench` command."""
    p = sub.add_parser(
        "bench",
        help="compare models and prompt variants on frozen states",
        description=(
            "Ask every model, per prompt variant, to choose among the candidates of each frozen "
            "state, and score each choice by its consequence (tower height gained, stability, "
            "affordance violations, no-ops, format compliance). Answers are cached and stored, "
            "so a re-run resumes and costs nothing. Writes report.md, summary.json/.csv, results.csv and plot.png "
            "into the folder --out (default: bench-results/<suite>; several suites: one folder each under it, "
            "with the leaderboard). --seed draws the --items sample. --json prints every suite's summary (the "
            "figures of report.md) and the leaderboard. With --freeze, write a suite from recorded runs; with "
            "--export-suite, write a suite as a Hugging Face dataset (parquet and its card) into --out."
        ),
    )
    p.add_argument("suite", nargs="?",
                   help="curated suite id (see --list), a path to a JSONL suite, several of them "
                        "comma-separated, or 'all' for every curated suite")
    p.add_argument("--models", type=_csv,
                   help="comma-separated model names, e.g. gpt-4o-mini,local/smollm2,local/gemma3-270m")
    p.add_argument("--variants", type=_csv, default=["interesting"], help="prompt variants (default: interesting)")
    p.add_argument("--samples", type=int, default=1, metavar="K", help="samples per item (use with --temperature > 0)")
    p.add_argument("--temperature", type=float, default=0.0, metavar="T")
    p.add_argument("--max-tokens", type=int, default=512)
    p.add_argument("--notes", type=_csv, default=[], help="notes appended to the system prompt (colors, sphere, ...)")
    p.add_argument("--verify", choices=("none", "physics"), default="none",
                   help="physics: re-execute each chosen action in PyBullet (kinematic mode)")
    p.add_argument("--permutations", type=int, default=None, metavar="P",
                   help="order-bias probe: P permuted presentations per item (default: the suite's own)")
    p.add_argument("--api-base", metavar="URL",
                   help="OpenAI-compatible server for openai/<name> models, e.g. http://127.0.0.1:8080/v1")
    from llmscaffold.core.cli.cmd_run import add_observation_flags, add_timeout_flag

    add_timeout_flag(p)
    add_observation_flags(p, several=True)
    p.add_argument("--choice", type=_csv, default=["generate"], metavar="generate,score",
                   help="generate: sample and parse answers (default, the paper); score: read each model's "
                        "probabilities of the candidate numbers (rows 'MODEL [score]'); both: side by side. "
                        "--models also takes saycan/<model> (score x symbolic feasibility) and feasible")
    p.add_argument("--saycan-floor", type=float, default=0.01, metavar="P",
                   help="P_feasible of a candidate the effect model finds infeasible, for saycan/<model> (default 0.01)")
    p.add_argument("--concurrency", type=int, default=4, help="parallel requests per model")
    p.add_argument("--rpm", type=int, metavar="N", help="requests per minute per model, across the concurrent requests")
    p.add_argument("--tpm", type=int, metavar="N", help="tokens per minute per model, across the concurrent requests")
    p.add_argument("--executor", choices=("local", "ray"), default="local",
                   help="where the questions are asked: this process, or Ray workers (pip install 'llmscaffold[ray]')")
    p.add_argument("--address", metavar="ADDR",
                   help="with --executor ray: an existing cluster (HOST:PORT or auto); default: start a local one")
    p.add_argument("--workers", type=int, default=1,
                   help="with --executor ray: worker actors, each asking --concurrency requests at once")
    p.add_argument("--items", type=int, metavar="N",
                   help="ask a stratified sample of N items per suite (over its difficulty cells, among the items "
                        "whose physics and symbolic labels agree: those headline scores count), the same for "
                        "the same --seed on every machine; a later full run reuses its answers. With --freeze: "
                        "at most N states (as --limit)")
    add_shared(p, "seed", "db", "out", "json", "no_progress", "quiet")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG plot")
    p.add_argument("--list", action="store_true",
                   help="list the suites (curated and generated: size, category, hash) and exit")
    p.add_argument("--export-suite", metavar="SUITE",
                   help="write SUITE (curated or generated id, or a JSONL path) as a dataset in --out DIR and exit: "
                        "parquet rows (states, candidates, labels, symbolic predictions, the prompt under --variants) "
                        "and a dataset card")
    p.add_argument("--format", choices=("hf",), default="hf",
                   help="--export-suite's format: hf (parquet and README.md for the Hugging Face Hub)")
    p.add_argument("--probe", type=_csv, metavar="knowing,plan",
                   help="also ask the direct questions (knowing vs doing) and/or the free-plan probe; "
                        "without a suite, 'doing' comes from the generated suites' recorded answers")
    p.add_argument("--include-disagreements", action="store_true",
                   help="count generated items where physics and the symbolic model disagree (left out by default)")
    g = p.add_argument_group("freezing states from recorded runs")
    g.add_argument("--freeze", metavar="OUT.jsonl", help="write a suite of recorded states instead of benchmarking")
    g.add_argument("--run", dest="run_id", help="select from this run")
    g.add_argument("--experiment", help="select from every run of this experiment (e.g. exp6b)")
    g.add_argument("--step", type=lambda t: [int(x) for x in _csv(t)], help="step number(s), e.g. 3 or 3,4")
    g.add_argument("--condition", help="e.g. 'policy=llm,height>=2,sphere'")
    g.add_argument("--limit", type=int, help="at most this many states")
    add_examples(p, "llmscaffold bench sphere-top-v1 --models local/smollm2,gpt-4o-mini --variants interesting,tower",
                 "llmscaffold bench generated --models random,first,oracle,local/gemma3-270m --items 40",
                 "llmscaffold bench gen-cone-apex-v1 --models local/smollm2 --items 20 --seed 1 --json > bench.json")
    p.set_defaults(func=run)


def _list(console: Console) -> int:
    from llmscaffold.evals.suites.catalog import listing

    rows = listing()
    console.emit({"suites": rows})
    if console.json:
        return 0
    width = max(len(r["id"]) for r in rows)
    print(f"{'suite':<{width}}  {'kind':<9}  {'category':<26}  {'items':>5}  hash              disagreements")
    for r in rows:
        print(f"{r['id']:<{width}}  {r['kind']:<9}  {r['category']:<26}  {r['items']:>5}  {r['hash']:<16}  "
              f"{r['disagreements']}")
    print(f"{sum(r['items'] for r in rows)} items; 'all' names the curated suites, 'generated' the generated ones")
    return 0


def _freeze(args: argparse.Namespace, db: str) -> int:
    from pathlib import Path

    from llmscaffold.core.base.types import UserError
    from llmscaffold.core.store import RunStore
    from llmscaffold.core.store.outputs import check_output
    from llmscaffold.evals.experiments.frozen import freeze

    if not Path(db).exists():  # RunStore would create an empty store, then find no runs in it
        raise UserError(f"--db {db} does not exist; freeze states from a store that "
                        "`llmscaffold run` recorded (give its path with --db)")
    check_output(args.freeze, what="--freeze", stores=[db])  # before reading anything
    with RunStore(db) as store:
        path, n = freeze(store, args.freeze, run_id=args.run_id, experiment=args.experiment,
                         step=args.step, condition=args.condition, limit=args.limit)
    console = Console(args)
    console.result(f"wrote {n} states to {path}")
    console.emit({"freeze": path, "states": n})
    return 0


def run(args: argparse.Namespace) -> int:
    """Run the bench (or list / freeze), write the report, print the table."""
    from llmscaffold.core.base.types import UserError

    console = Console(args)
    if args.list:
        return _list(console)
    from llmscaffold.core.store import DEFAULT_DB

    db = args.db or DEFAULT_DB
    if args.export_suite:
        from llmscaffold.core.cli.bench_export import export

        return export(args, db)
    if args.items is not None and args.items < 1:
        raise UserError(f"--items must be at least 1, got {args.items}")
    if args.seed < 0:
        raise UserError(f"--seed must be 0 or more, got {args.seed}")
    if args.freeze:
        if args.items is not None and args.limit is not None and args.items != args.limit:
            raise UserError("--items and --limit both give the number of frozen states: give one")
        args.limit = args.limit if args.limit is not None else args.items
        return _freeze(args, db)
    if not args.suite and not args.probe:
        raise UserError("give a suite (a curated id such as sphere-top-v1, or a JSONL path); see --list")
    from llmscaffold.core.cli.bench_probes import PROBES

    bad = [p for p in args.probe or [] if p not in PROBES]
    if bad:
        raise UserError(f"unknown --probe {bad[0]!r}; use {' or '.join(PROBES)} (comma-separated for both)")
    if not args.models:
        raise UserError("give the models to compare with --models M1,M2")
    if args.concurrency < 1:
        raise UserError(f"--concurrency must be at least 1, got {args.concurrency}")
    if args.samples > 1 and args.temperature == 0:
        console.warn("note: --samples > 1 at temperature 0 asks the same question K times")
    from pydantic import ValidationError

    from llmscaffold.core.base.types import short_error
    from llmscaffold.core.cli.cmd_run import observation_options
    from llmscaffold.core.store import RunStore
    from llmscaffold.evals.bench.runner import BenchConfig, make_clients
    from llmscaffold.evals.suites.catalog import load_suite
    from llmscaffold.evals.suites.format import CURATED_IDS

    from llmscaffold.evals.suites.generated import generated_ids

    groups = {"all": CURATED_IDS, "curated": CURATED_IDS, "generated": tuple(generated_ids())}
    refs = [r for part in _csv(args.suite or "") for r in groups.get(part, [part])]
    seen = observation_options(args, several=True)
    try:
        configs = [BenchConfig(
            suite=ref, models=args.models, variants=args.variants, samples=args.samples,
            temperature=args.temperature, max_tokens=args.max_tokens, notes=args.notes,
            verify=args.verify, permutations=args.permutations, items=args.items, sample_seed=args.seed,
            # small batches: progress lines and durable results every few answers from slow models
            chunk=max(16, 4 * args.concurrency), choices=args.choice, saycan_floor=args.saycan_floor, **seen,
        ) for ref in dict.fromkeys(refs)]
    except ValidationError as exc:
        raise UserError(f"bad bench option: {short_error(exc)}") from None
    suites = [load_suite(c.suite) for c in configs]  # every file is checked before any model is built
    names = [s.name for s in suites]
    if len(set(names)) != len(names):
        raise UserError(f"two suites share a name ({', '.join(names)}); rename one file")
    # one suite: --out is its folder; several: one folder each under --out
    outs = [args.out if args.out and len(configs) == 1 else f"{args.out or 'bench-results'}/{s.name}"
            for s in suites]
    _check_outputs(args, db, outs, [c.suite for c in configs])  # before any model is asked
    failed = False
    winners: list[tuple[str, str]] = []
    all_rows: list[dict] = []
    docs: list[dict] = []
    from llmscaffold.backends.ratelimit import local_limiter
    from llmscaffold.core.cli.cmd_run import rate_limit

    limit = rate_limit(args)
    executor = _executor(args, limit)
    with RunStore(db) as store, _one_retry_line_per_model(), executor or contextlib.nullcontext():
        clients = make_clients(configs[0].models if configs else args.models, cache=store.response_cache(),
                               max_concurrency=args.concurrency, api_base=args.api_base, timeout=args.timeout)
        for client in filter(None, clients.values()):  # one window per model, shared by its requests
            client.rate_limiter = local_limiter(limit) if limit and executor is None else None
            if any(o != "text" for c in configs for o in c.observations) and hasattr(client, "check_images"):
                client.check_images()  # a text-only model: refused before any report or answer is written
        for config, suite, out in zip(configs, suites, outs):
            failed |= _one_suite(config, store, clients, out, db, not args.no_plot, winners, executor,
                                 include=args.include_disagreements, rows_out=all_rows, console=console,
                                 bars_on=progress_on(args), docs=docs)
        if args.probe:
            from llmscaffold.core.cli.bench_probes import run_probes

            with console.human():
                run_probes(args.probe, store, clients, all_rows, args.out or "bench-results")
    board = None
    if len(configs) > 1:
        _write_index(args.out or "bench-results", winners, console)
        board = _write_leaderboard(args.out or "bench-results", all_rows, args.include_disagreements,
                                   not args.no_plot, console)
    console.emit({"store": db, "suites": docs, "leaderboard": board})
    return 2 if failed else 0  # as `run` does when a model fails: fix it, re-run, nothing is asked twice


_REPORT_FILES = ("report.md", "summary.json", "summary.csv", "results.csv", "plot.png")


def _check_outputs(args: argparse.Namespace, db: str, outs: list[str], suites: list[str]) -> None:
    """UserError if a report folder is a file or would overwrite the store or a suite file."""
    from pathlib import Path

    from llmscaffold.core.store.outputs import check_output_dir

    inputs = [s for s in suites if Path(s).is_file()]
    for out in outs:
        check_output_dir(out, _REPORT_FILES, inputs, what="--out", stores=[db])
    if len(outs) > 1:
        from llmscaffold.evals.bench.leaderboard import FILES

        check_output_dir(args.out or "bench-results", ["best.md", *FILES], inputs, what="--out", stores=[db])


class _OnceFilter:
    """A logging filter passing one retry warning per model: concurrent requests repeat it."""

    def __init__(self) -> None:
        self.seen: set[str] = set()

    def filter(self, record) -> bool:  # noqa: A003 (logging's protocol)
        if "retry" not in str(record.msg):
            return True
        model = str(record.args[0]) if isinstance(record.args, tuple) and record.args else ""
        if model in self.seen:
            return False
        self.seen.add(model)
        return True


@contextlib.contextmanager
def _one_retry_line_per_model() -> Iterator[None]:
    """While benchmarking, the backends log one retry line per model, not one per request."""
    import logging

    log, flt = logging.getLogger("llmscaffold.backends"), _OnceFilter()
    log.addFilter(flt)
    try:
        yield
    finally:
        log.removeFilter(flt)


def _executor(args: argparse.Namespace, limit):  # -> evals.bench.ray_bench.RayBench | None
    """The Ray bench executor of --executor ray (None: this process); flags checked first."""
    from llmscaffold.core.base.types import UserError

    if args.workers < 1:
        raise UserError(f"--workers must be at least 1, got {args.workers}")
    if args.executor == "local":
        if args.address is not None:
            raise UserError("--address names a Ray cluster: add --executor ray")
        if args.workers != 1:
            raise UserError("--workers is for --executor ray; the local bench asks --concurrency requests at once")
        return None
    from llmscaffold.core.runtime.ray_executor import import_ray

    import_ray()  # no Ray: one line naming the extra, before anything is asked
    from llmscaffold.evals.bench.ray_bench import RayBench

    return RayBench(address=args.address, workers=args.workers, rate_limit=limit,
                    max_concurrency=args.concurrency, api_base=args.api_base, timeout=args.timeout)


def _one_suite(config, store, clients, out: str, db: str, plot: bool, winners: list, executor=None,
               include: bool = False, rows_out: list | None = None, console: Console | None = None,
               bars_on: bool = True, docs: list | None = None) -> bool:
    """Run one suite, write its report, print it; True if some model failed."""
    from llmscaffold.core.base.types import UserError
    from llmscaffold.evals.bench.report import write_report
    from llmscaffold.evals.bench.runner import run_bench

    from llmscaffold.core.runtime.progress import bar

    bars: dict = {}

    def progress(model: str, done: int, total: int) -> None:
        """A bar per model on a terminal; nothing in logs or captured output."""
        b = bars.get(model) or bars.setdefault(model, bar(total, f"bench {model}", unit="answer", enabled=bars_on))
        b.update_to(done)
        if done >= total:
            b.close()

    try:
        result = run_bench(config, store, clients=clients, progress=progress, executor=executor)
    except RuntimeError as exc:  # the Ray cluster went away: one line; what is stored stays
        from llmscaffold.evals.bench.ray_bench import ClusterLost

        if isinstance(exc, ClusterLost):
            raise UserError(str(exc)) from None
        raise
    if result.rows:  # "store X" is printed only when X still holds them
        store.check_bench_on_disk(result.bench_id)
    paths = write_report(result.suite, result.bench_id, result.rows, out, plot=plot, include_disagreements=include,
                         sample=result.sample, expected=result.expected)
    if rows_out is not None:
        rows_out += [{**r, "suite": result.suite} for r in result.rows]
    text = paths["report"].read_text(encoding="utf-8")
    console = console or Console(argparse.Namespace())
    console.result(text)
    winners.append((result.suite, next((ln for ln in text.splitlines() if ln.startswith("Best model on")), "")))
    if result.sample:
        console.note(f"\nitems: {result.sample}")
    console.note(f"\n{result.new} new answers, {len(result.rows) - result.new} already recorded; "
                 f"report in {out}/ (bench {result.bench_id}, store {db})\n")
    if result.physics_executed:
        console.note(f"physics: {result.physics_executed} distinct actions re-executed (kinematic)")
    if docs is not None:
        import json

        docs.append({**json.loads(paths["summary_json"].read_text(encoding="utf-8")), "out": out,
                     "report": paths["report"], "new_answers": result.new,
                     "recorded_answers": len(result.rows) - result.new,
                     "physics_executed": result.physics_executed, "failures": dict(result.failures)})
    for model, why in result.failures.items():
        print(f"llmscaffold bench: error: {model}: {why} (finished answers are kept; re-run to retry)",
              file=sys.stderr)
    return bool(result.failures)


def _write_leaderboard(out: str, rows: list, include: bool, plots: bool, console: Console) -> dict:
    """leaderboard.md/.html/.json and its plot (PNG, SVG) over every suite benched; leaderboard.json's content."""
    import json

    from llmscaffold.evals.bench.leaderboard import write

    paths = write(rows, out, include_disagreements=include, plots=plots)
    console.note(f"leaderboard: {', '.join(str(p) for p in paths.values())}")
    return json.loads(paths["json"].read_text(encoding="utf-8"))


def _write_index(out: str, winners: list[tuple[str, str]], console: Console) -> None:
    """best.md: the best model of every suite, one line each."""
    from pathlib import Path

    lines = ["# Best model per suite", ""] + [f"- {line}" for _, line in winners]
    from llmscaffold.core.store.outputs import write_text_atomic

    path = Path(out) / "best.md"
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, "\n".join(lines) + "\n", what="--out")
    console.result("\n".join(lines))
    console.note(f"(also in {path})")
