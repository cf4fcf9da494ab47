"""Benchmark score mode against generate mode on the embedded model: items answered per second.

    python bench/choice.py [--quick] [--json PATH] [--floor NAME=VALUE] [--repeats 3] [--items 24]

The same items (the first N of a generated suite, each shown once) are benched through
evals.bench_runner.run_bench with local/smollm2 at its defaults, once with --choice generate and
once with --choice score, alternating within each repeat (which goes first alternates too), each
run with a fresh store (so no answer comes from the cache). Figures: items per second of each
mode, and per repeat the ratio score / generate (floor 2x), median and range over the repeats.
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
    from llmscaffold.evals.suite import load_suite, write_suite

    suite = load_suite(SUITE)
    chosen = [it.model_copy(update={"meta": {**it.meta, "permutations": 1}}) for it in suite.items[:items]]
    write_suite(chosen, path)
    return path


def one_run(suite_path: str, choice: str, folder: str) -> tuple[float, int]:
    """(wall seconds, rows) of one bench of the items in one mode, with a fresh store."""
    from llmscaffold.core.store import RunStore
    from llmscaffold.evals.bench_runner import BenchConfig, run_bench

    db = os.path.join(folder, f"{choice}-{time.monotonic_ns()}.db")
    config = BenchConfig(suite=suite_path, models=["local/smollm2"], choices=[choice], permutations=1)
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
    args = ap.parse_args()
    gate = Gate("choice", args)
    repeats, items = (2, 8) if args.quick else (args.repeats, args.items)
    from llmscaffold.evals.demo import local_model_problem

    problem = local_model_problem()
    if problem:
        print(f"the embedded model is unavailable: {problem}", file=sys.stderr)
        return 2
    rates: dict[str, list[float]] = {"generate": [], "score": []}
    ratios = []
    with tempfile.TemporaryDirectory() as tmp:
        path = subset(os.path.join(tmp, "items.jsonl"), items)
        one_run(subset(os.path.join(tmp, "warm.jsonl"), 1), "generate", tmp)  # loads the model: neither mode pays it
        for r in range(repeats):
            order = ("generate", "score") if r % 2 == 0 else ("score", "generate")
            this = {}
            for choice in order:
                wall, n = one_run(path, choice, tmp)
                this[choice] = n / wall
                rates[choice].append(n / wall)
            ratios.append(this["score"] / this["generate"])
    over = f"repeats of {items} items"
    gate.figure("generate_items_per_s", "generate mode: items per second", rates["generate"], over.split(" of")[0],
                fmt=".2f")
    gate.figure("score_items_per_s", "score mode: items per second", rates["score"], over.split(" of")[0], fmt=".2f")
    gate.figure("score_speedup", f"score / generate items per second, same {items} items, same repeat", ratios,
                "repeats", floor=SPEEDUP_FLOOR, fmt=".2f")
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
