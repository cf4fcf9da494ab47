"""Benchmark the generated, physics-labelled suites: size, categories, generation rate, a full bench.

Run: python bench/suites.py [--quick] [--json PATH] [--floor NAME=VALUE] [--sample N] [--repeats R]
Figures (median and range over categories or repeats, with floors):
- generated items shipped (>= 2,000) and categories (>= 8), read from the package's files;
- generation with physics labels (kinematic), items per second: every category's suite (all 250
  items by default; --sample N: the first N) regenerated through the same code path as the
  shipped files (worker processes, one reused PyBullet client each, the pool's start-up timed
  too), over repeats; the regenerated items must equal the shipped ones (same version + seed ->
  same item hashes);
- a bench of every suite (curated and generated) with the echo fake and a model behind the
  loopback OpenAI-compatible server (through LiteLLM) finishes; the re-run answers everything
  from the store with no new calls (the server counts the requests it gets).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

from gate import Gate  # noqa: E402

FLOOR_ITEMS = 2000
FLOOR_CATEGORIES = 8
FLOOR_ITEMS_PER_S = 50.0
SIZE = 250  # items per generated suite (evals.suites.generated.SIZE): the whole generation is timed
REPLY = "<reasoning>Stacking on the tallest tower keeps it standing.</reasoning>\n\nSelected action is : 1"


def shipped() -> dict[str, object]:
    """suite id -> Suite of every generated suite in the package."""
    from llmscaffold.evals.suites.generated import generated_ids, load_generated

    return {sid: load_generated(sid) for sid in generated_ids()}


def generation(suites: dict, n: int) -> tuple[float, float, int, int, float]:
    """(items, wall s, items equal to the shipped ones, items compared, CPU s of this process and its
    workers) over every category's first n items, one pool of labelling workers and one stream of
    jobs for all (the clock runs from before the pool starts to the last item made)."""
    import resource

    from llmscaffold.evals.suites.generated import generate_many, generated_ids
    from llmscaffold.evals.suites.labels import default_workers, labelling_pool

    def cpu() -> float:
        own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
        return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime

    workers = default_workers()
    t0, c0 = time.perf_counter(), cpu()
    pool = labelling_pool(workers)
    try:
        ids = generated_ids()
        made = generate_many(list(ids.values()), n, workers=workers, pool=pool)
        wall = time.perf_counter() - t0  # generation only: the comparison below is the check's
    finally:
        if pool is not None:
            pool.shutdown()  # the workers' CPU time is counted once they are reaped
    used = cpu() - c0
    total = sum(len(made[cat][0]) for cat in ids.values())
    same = sum(a.hash == b.hash for sid, cat in ids.items() for a, b in zip(made[cat][0], suites[sid].items[:n]))
    return total, wall, same, total, used


def full_bench(refs: list[str]) -> tuple[float, int, int, int, int]:
    """(wall s of the first run, answers stored, new answers on the re-run, server requests on the
    re-run, server requests on the first run) of every suite, echo + a loopback model."""
    from llmscaffold.backends import LLMClient
    from llmscaffold.backends.loopback import LoopbackServer
    from llmscaffold.core.store import RunStore
    from llmscaffold.evals.bench.runner import BenchConfig, run_bench

    models = ["echo", "openai/loopback"]
    with tempfile.TemporaryDirectory() as tmp, LoopbackServer(reply=REPLY) as srv, \
            RunStore(Path(tmp) / "bench.db") as store:
        def clients():
            cache = store.response_cache()
            return {"echo": LLMClient("echo", cache=cache),
                    "openai/loopback": LLMClient("openai/loopback", api_base=srv.url, api_key="sk-loopback",
                                                 cache=cache, max_concurrency=8)}

        def once() -> tuple[float, int, int]:
            t0, stored, new = time.perf_counter(), 0, 0
            cl = clients()
            for ref in refs:
                res = run_bench(BenchConfig(suite=ref, models=models, chunk=256), store, clients=cl)
                if res.failures:
                    raise RuntimeError(f"{ref}: {res.failures}")
                stored += len(res.rows)
                new += res.new
            return time.perf_counter() - t0, stored, new

        r0 = len(srv.requests)
        wall, stored, _ = once()
        r1 = len(srv.requests)
        _, _, new_again = once()
        r2 = len(srv.requests)
        return wall, stored, new_again, r2 - r1, r1 - r0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(ap, "fewer items per category, one repeat, the bench on two suites (smoke run)")
    ap.add_argument("--sample", type=int, default=None,
                    help="items per category regenerated (default: all 250, as the shipped files; quick 12)")
    ap.add_argument("--repeats", type=int, default=None, help="generation repeats (default 2; quick 1)")
    args = ap.parse_args(argv)
    n = args.sample or (12 if args.quick else SIZE)
    repeats = args.repeats or (1 if args.quick else 2)
    gate = Gate("suites", args)
    suites = shipped()
    from llmscaffold.evals.suites.format import CURATED_IDS
    from llmscaffold.evals.suites.generated import generated_ids

    sizes = {sid: len(s) for sid, s in suites.items()}
    for sid, s in suites.items():
        gate.note(f"{sid}: {len(s)} items, hash {s.hash}, "
                  f"{sum(bool(i.meta.get('disagreement')) for i in s.items)} physics/symbolic disagreements")
    gate.figure("generated_items", "generated, physics-labelled items shipped", [sum(sizes.values())], "count",
                floor=FLOOR_ITEMS, fmt=",.0f", unit="items")
    gate.figure("categories", "affordance categories with a generated suite", [len(generated_ids())], "count",
                floor=FLOOR_CATEGORIES, fmt=".0f")
    runs = [generation(suites, n) for _ in range(repeats)]
    gate.figure("generation_items_per_s", f"generation with physics labels (kinematic), {runs[0][0]} items "
                f"({n} per category, {os.cpu_count()} CPUs)", [t / w for t, w, _, _, _ in runs], "repeats",
                floor=FLOOR_ITEMS_PER_S, fmt=",.1f", unit="items/s")
    gate.note("per CPU second (this process and its labelling workers): "
              + ", ".join(f"{t / c:.1f}" for t, _, _, _, c in runs) + " items; on a machine to itself the "
              "rate approaches this times the workers")
    gate.figure("regenerated_equal_shipped", "regenerated items equal to the shipped ones (same version + seed)",
                [s / c for _, _, s, c, _ in runs], "repeats", floor=1.0, fmt=".1%")
    refs = (["sphere-top-v1", next(iter(generated_ids()))] if args.quick
            else [*CURATED_IDS, *generated_ids()])
    wall, stored, new_again, calls_again, calls_first = full_bench(refs)
    gate.note(f"bench of {len(refs)} suites, echo + openai/loopback (LiteLLM -> loopback server): {stored} answers "
              f"stored in {wall:.1f} s, {calls_first} server requests")
    gate.figure("bench_all_answers", f"answers stored by a bench of {len(refs)} suites (2 models)", [stored], "run",
                floor=1, fmt=",.0f")
    gate.figure("rerun_new_answers", "new answers when the same bench is run again (all from the store)",
                [new_again], "run", floor=0, op="<=", fmt=".0f")
    gate.figure("rerun_server_calls", "loopback server requests on the re-run", [calls_again], "run",
                floor=0, op="<=", fmt=".0f")
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
