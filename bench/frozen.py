"""Benchmark the frozen-state bench: item evaluations per second, physics verification rate.

Run: python bench/frozen.py [--quick] [--json PATH] [--floor NAME=VALUE]. Prints each figure as
the median and range over repeats, with its floor and the baseline it names:
- item evaluations per second with fake backends and symbolic scoring, end to end through
  run_bench (render, client with the SQLite response cache, parse, score, store), with the
  cache cold (empty) and warm (every answer cached) side by side, and for the
  in-memory core (render, fake answer, parse, score), against a naive scorer that runs the
  effect model for every answer instead of once per candidate;
- physics verification in kinematic mode (distinct states per second), one reused world
  against a fresh PyBullet world per state.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from contextlib import nullcontext
from pathlib import Path

from gate import Gate, measured

FLOOR_EVALS = 2000.0
FLOOR_PHYSICS = 50.0
SUITES = ("sphere-top-v1", "sphere-base-v1", "tower-continue-v1", "order-bias-v1")
VARIANTS = ["interesting", "tower", "novel"]


def _clients(names, cache):
    from llmscaffold.backends import LLMClient, ScriptedBackend

    replies = {"fake-first": ["Selected action is : 1"], "fake-third": ["<reasoning>x</reasoning>\nSelected action is : 3"]}
    return {n: LLMClient(n, cache=cache, backend=ScriptedBackend(replies[n], model=n, cycle=True), max_concurrency=1)
            for n in names}


def end_to_end(samples: int) -> dict[str, tuple[int, float, float]]:
    """{'cold': ..., 'warm': ...}: (evaluations, wall s, CPU s) of run_bench over every curated suite, two
    fake models; cold with an empty response cache, warm into a fresh store with every answer in the cache."""
    from llmscaffold.core.store import RunStore
    from llmscaffold.evals.bench.runner import BenchConfig, run_bench

    models = ["fake-first", "fake-third"]
    out = {}
    with tempfile.TemporaryDirectory() as tmp, RunStore(Path(tmp) / "cold.db") as first:
        clients = _clients(models, first.response_cache())  # the warm run reads the answers the cold one cached
        for phase in ("cold", "warm"):
            with RunStore(Path(tmp) / "warm.db") if phase == "warm" else nullcontext(first) as store:
                n, t, cpu = 0, 0.0, 0.0
                for suite in SUITES:
                    cfg = BenchConfig(suite=suite, models=models, variants=VARIANTS, samples=samples,
                                      temperature=0.7, chunk=256)
                    t0, c0 = time.perf_counter(), time.process_time()
                    res = run_bench(cfg, store, clients=clients)
                    t += time.perf_counter() - t0
                    cpu += time.process_time() - c0
                    n += res.new
                out[phase] = (n, t, cpu)
    return out


def core_loop(samples: int, naive: bool) -> tuple[int, float, float]:
    """(evaluations, wall s, CPU s) of render + fake answer + parse + score, no client or store."""
    from llmscaffold.evals.bench.runner import build_tasks, parse_answer, render_messages, score_answer
    from llmscaffold.evals.scoring import consequence
    from llmscaffold.evals.suites.catalog import load_suite
    from llmscaffold.symbolic import EffectModel

    model = EffectModel()
    n = 0
    t0, c0 = time.perf_counter(), time.process_time()
    for suite in SUITES:
        tasks = build_tasks(load_suite(suite), None)
        for variant in VARIANTS:
            for task in tasks:
                msgs = render_messages(task, variant, [], False)
                for k in range(samples):
                    text = f"Selected action is : {1 + (k + n) % len(task.shown)}"
                    index, _ = parse_answer(text, task, False)
                    if naive:
                        consequence(task.item.state, task.shown[index - 1], model)
                    else:
                        score_answer(task, index, None)
                    n += 1
                assert msgs
    return n, time.perf_counter() - t0, time.process_time() - c0


def physics_rate(n_items: int, reuse: bool) -> tuple[int, float, float, int]:
    """(states verified, wall s, CPU s, agreeing with symbolic) over curated items' candidates."""
    from llmscaffold.evals.scoring import ItemScorer, PhysicsVerifier
    from llmscaffold.evals.suites.curated import build_suite

    items = [it for s in SUITES for it in build_suite(s)[:n_items]]
    scored = [(it, ItemScorer(it.state, it.candidates)) for it in items]
    agree = 0
    with PhysicsVerifier(reuse=reuse) as v:
        t0, c0 = time.perf_counter(), time.process_time()
        for it, sc in scored:
            for action, cons in zip(it.candidates, sc.consequences):
                agree += v.verify(it.state, action, cons)["agrees"]
        return v.executed, time.perf_counter() - t0, time.process_time() - c0, agree


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(ap, "a smaller workload, fewer repeats (smoke run)")
    args = ap.parse_args(argv)
    samples = 1 if args.quick else 3
    n_items = 2 if args.quick else 6
    repeats = 2 if args.quick else 5
    from llmscaffold.physics import World  # noqa: F401  (import and PyBullet start-up are not timed)

    gate = Gate("frozen", args)
    end_to_end(1), core_loop(1, naive=False)  # warm-up: first-use imports and caches are not the figures
    runs = [end_to_end(samples) for _ in range(repeats)]
    n_e2e = runs[0]["cold"][0]
    for phase in ("cold", "warm"):  # side by side: an empty response cache, then every answer cached
        gate.figure(f"evals_per_s_{phase}", f"item evaluations/s end to end (run_bench, SQLite store), {phase} "
                    f"response cache ({n_e2e} evaluations)", [r[phase][0] / r[phase][1] for r in runs], "repeats",
                    floor=FLOOR_EVALS, fmt=",.0f", unit="evals/s")
    gate.note("per CPU second: " + ", ".join(
        f"{phase} {statistics.median(r[phase][0] / r[phase][2] for r in runs):,.0f}/s" for phase in ("cold", "warm")))
    core = [core_loop(samples, naive=False) for _ in range(repeats)]
    naive = [core_loop(samples, naive=True) for _ in range(repeats)]
    gate.figure("core_evals_per_s", f"item evaluations/s, core (render + fake answer + parse + score, "
                f"{core[0][0]} evaluations)", [n / w for n, w, _ in core], "repeats", floor=FLOOR_EVALS, fmt=",.0f",
                unit="evals/s", baseline=measured("a naive scorer (the effect model per answer)", [n / w for n, w, _ in naive]))
    phys = [physics_rate(n_items, reuse=True) for _ in range(repeats)]
    fresh = [physics_rate(max(1, n_items // 2), reuse=False) for _ in range(repeats)]
    gate.figure("physics_states_per_s", f"physics verification, kinematic, one reused world ({phys[0][0]} states)",
                [m / w for m, w, _, _ in phys], "repeats", floor=FLOOR_PHYSICS, fmt=",.1f", unit="states/s",
                baseline=measured("a fresh PyBullet world per state", [m / w for m, w, _, _ in fresh]))
    m, _, _, agree = phys[0]
    gate.note(f"symbolic vs physics agreement (height and fell) on those states: {agree}/{m} = {agree / m:.1%}")
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
