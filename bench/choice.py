"""Benchmark score mode against generate mode on the embedded model: items answered per second.

    python bench/choice.py [--quick] [--json PATH] [--floor NAME=VALUE] [--repeats 3] [--items 24]

The same items (the first N of a generated suite, each shown once) are benched through
evals.bench.runner.run_bench with each embedded model at its defaults, once with --choice generate
and once with --choice score, alternating within each repeat (which goes first alternates too),
each run with a fresh store (so no answer comes from the cache). Figures per model: items per
second of each mode, and per repeat the ratio score / generate, median and range over the
repeats. The floor (2x) gates the default model, local/smollm2; local/gemma3-270m's ratio is info
(--models picks which are measured; the first named is gated).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

from gate import Gate  # noqa: E402

SPEEDUP_FLOOR = 2.0
SUITE = "gen-sphere-top-v1"


def subset(path: str, items: int) -> str:
    """Write the first `items` items of the suite, each shown once, to path; returns it."""
    from llmscaffold.evals.suites.catalog import load_suite
    from llmscaffold.evals.suites.format import write_suite

    suite = load_suite(SUITE)
    chosen = [it.model_copy(update={"meta": {**it.meta, "permutations": 1}}) for it in suite.items[:items]]
    write_suite(chosen, path)
    return path


def one_run(suite_path: str, choice: str, folder: str, model: str) -> tuple[float, int]:
    """(wall seconds, rows) of one bench of the items in one mode, with a fresh store."""
    from llmscaffold.core.store import RunStore
    from llmscaffold.evals.bench.runner import BenchConfig, run_bench

    db = os.path.join(folder, f"{choice}-{time.monotonic_ns()}.db")
    config = BenchConfig(suite=suite_path, models=[model], choices=[choice], permutations=1)
    with RunStore(db) as store:
        start = time.perf_counter()
        result = run_bench(config, store)
        wall = time.perf_counter() - start
    if result.failures:
        raise SystemExit(f"bench failed: {result.failures}")
    if result.new != len(result.rows) or any(r["score"].get("cached") for r in result.rows):
        raise SystemExit("a fresh store answered from its cache: the timing would not be the model's")
    return wall, len(result.rows)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(ap, "2 repeats of 8 items")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--items", type=int, default=24)
    ap.add_argument("--models", default="local/smollm2,local/gemma3-270m",
                    help="embedded models to measure, comma-separated; the first is gated")
    args = ap.parse_args()
    gate = Gate("choice", args)
    repeats, items = (2, 8) if args.quick else (args.repeats, args.items)
    from llmscaffold.evals.experiments.demo import local_model_problem

    models = [m.strip() for m in args.models.split(",") if m.strip()]
    for model in models:
        problem = local_model_problem(model)
        if problem:
            print(f"the embedded model {model} is unavailable: {problem}", file=sys.stderr)
            return 2
    with tempfile.TemporaryDirectory() as tmp:
        path = subset(os.path.join(tmp, "items.jsonl"), items)
        for gated, model in enumerate(models):
            rates: dict[str, list[float]] = {"generate": [], "score": []}
            ratios = []
            one_run(subset(os.path.join(tmp, "warm.jsonl"), 1), "generate", tmp, model)  # loads the model
            for r in range(repeats):
                order = ("generate", "score") if r % 2 == 0 else ("score", "generate")
                this = {}
                for choice in order:
                    wall, n = one_run(path, choice, tmp, model)
                    this[choice] = n / wall
                    rates[choice].append(n / wall)
                ratios.append(this["score"] / this["generate"])
            tag = model.removeprefix("local/").replace("-", "_").replace(".", "_")
            for choice in ("generate", "score"):
                gate.figure(f"{tag}_{choice}_items_per_s", f"{model}, {choice} mode: items per second", rates[choice],
                            "repeats", fmt=".2f")
            gate.figure(f"{tag}_score_speedup", f"{model}: score / generate items per second, same {items} items, "
                        "same repeat", ratios, "repeats", floor=SPEEDUP_FLOOR if gated == 0 else None, fmt=".2f")
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
