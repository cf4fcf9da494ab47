"""Benchmark the frozen-state bench: item evaluations per second, physics verification rate.

Run: python bench/frozen.py [--quick]. Prints each figure with its floor and the ratio to it:
- item evaluations per second with fake backends and symbolic scoring, end to end through
  run_bench (render, client with the SQLite response cache, parse, score, store) and for the
  in-memory core (render, fake answer, parse, score), against a naive scorer that runs the
  effect model for every answer instead of once per candidate;
- physics verification in kinematic mode (distinct states per second), one reused world
  against a fresh PyBullet world per state.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

FLOOR_EVALS = 2000.0
FLOOR_PHYSICS = 50.0
SUITES = ("sphere-top-v1", "sphere-base-v1", "tower-continue-v1", "order-bias-v1")
VARIANTS = ["interesting", "tower", "novel"]


def _clients(names, cache):
    from llmscaffold.backends import LLMClient, ScriptedBackend

    replies = {"fake-first": ["Selected action is : 1"], "fake-third": ["<reasoning>x</reasoning>\nSelected action is : 3"]}
    return {n: LLMClient(n, cache=cache, backend=ScriptedBackend(replies[n], model=n, cycle=True), max_concurrency=1)
            for n in names}


def end_to_end(samples: int) -> tuple[int, float, float]:
    """(evaluations, wall s, CPU s) of run_bench over every curated suite, two fake models."""
    from llmscaffold.core.store import RunStore
    from llmscaffold.evals.bench_runner import BenchConfig, run_bench

    models = ["fake-first", "fake-third"]
    n, t, cpu = 0, 0.0, 0.0
    with tempfile.TemporaryDirectory() as tmp, RunStore(Path(tmp) / "bench.db") as store:
        clients = _clients(models, store.response_cache())
        for suite in SUITES:
            cfg = BenchConfig(suite=suite, models=models, variants=VARIANTS, samples=samples, temperature=0.7,
                              chunk=256)
            t0, c0 = time.perf_counter(), time.process_time()
            res = run_bench(cfg, store, clients=clients)
            t += time.perf_counter() - t0
            cpu += time.process_time() - c0
            n += res.new
    return n, t, cpu


def core_loop(samples: int, naive: bool) -> tuple[int, float, float]:
    """(evaluations, wall s, CPU s) of render + fake answer + parse + score, no client or store."""
    from llmscaffold.evals.bench_runner import _parse, _render, build_tasks, score_answer
    from llmscaffold.evals.scoring import consequence
    from llmscaffold.evals.suite import load_suite
    from llmscaffold.symbolic import EffectModel

    model = EffectModel()
    n = 0
    t0, c0 = time.perf_counter(), time.process_time()
    for suite in SUITES:
        tasks = build_tasks(load_suite(suite), None)
        for variant in VARIANTS:
            for task in tasks:
                msgs = _render(task, variant, [], False)
                for k in range(samples):
                    text = f"Selected action is : {1 + (k + n) % len(task.shown)}"
                    index, _ = _parse(text, task, False)
                    if naive:
                        consequence(task.item.state, task.shown[index - 1], model)
                    else:
                        score_answer(task, index, None)
                    n += 1
                assert msgs
    return n, time.perf_counter() - t0, time.process_time() - c0


def physics_rate(n_items: int, reuse: bool) -> tuple[int, float, float, int]:
    """(states verified, wall s, CPU s, agreeing with symbolic) over curated items' candidates."""
    from llmscaffold.evals.curated import build_suite
    from llmscaffold.evals.scoring import ItemScorer, PhysicsVerifier

    items = [it for s in SUITES for it in build_suite(s)[:n_items]]
    scored = [(it, ItemScorer(it.state, it.candidates)) for it in items]
    agree = 0
    with PhysicsVerifier(reuse=reuse) as v:
        t0, c0 = time.perf_counter(), time.process_time()
        for it, sc in scored:
            for action, cons in zip(it.candidates, sc.consequences):
                agree += v.verify(it.state, action, cons)["agrees"]
        return v.executed, time.perf_counter() - t0, time.process_time() - c0, agree


def _line(label: str, n: int, wall: float, cpu: float, floor: float, unit: str) -> str:
    rate = n / wall
    # On a shared machine the wall rate depends on the neighbours; the CPU rate does not.
    return (f"{label}: {rate:,.1f} {unit}/s  floor >= {floor:,.0f}/s  ratio {rate / floor:.2f}x  "
            f"(per CPU second: {n / cpu:,.1f}/s, ratio {n / cpu / floor:.2f}x; {n} {unit})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a smaller workload (smoke run)")
    args = ap.parse_args()
    samples = 1 if args.quick else 3
    n_items = 2 if args.quick else 6
    from llmscaffold.physics import World  # noqa: F401  (import and PyBullet start-up are not timed)

    print(_line("item evaluations, end to end (run_bench: SQLite cache + store)", *end_to_end(samples),
                FLOOR_EVALS, "evals"))
    n, wall, cpu = core_loop(samples, naive=False)
    print(_line("item evaluations, core (render + fake answer + parse + score)", n, wall, cpu, FLOOR_EVALS, "evals"))
    n2, wall2, cpu2 = core_loop(samples, naive=True)
    print(f"  baseline: naive scorer (effect model per answer) {n2 / wall2:,.0f}/s; "
          f"core is {(n / cpu) / (n2 / cpu2):.1f}x faster per CPU second")
    m, wall, cpu, agree = physics_rate(n_items, reuse=True)
    print(_line("physics verification, kinematic, one reused world", m, wall, cpu, FLOOR_PHYSICS, "states"))
    m2, wall2, cpu2, _ = physics_rate(max(1, n_items // 2), reuse=False)
    print(f"  baseline: a fresh PyBullet world per state {m2 / wall2:.1f} states/s; "
          f"reuse is {(m / cpu) / (m2 / cpu2):.1f}x faster per CPU second")
    print(f"symbolic vs physics agreement (height and fell) on those states: {agree}/{m} = {100 * agree / m:.1f}%")


if __name__ == "__main__":
    main()
