"""Benchmark the session runner and the run store: throughput, workers, streaming memory.

Run: python bench/runtime.py [--quick] [--json PATH] [--floor NAME=VALUE]. Figures, each as the
median and range over seeds or repeats, with its floor and the baseline it names:
- runner steps/s (symbolic mode, random policy, every step committed) vs the bare loop
  (the same world and actions, relations and heights, no records, no store);
- workers=2 vs workers=1 (same run; on a shared 2-core machine expect no gain);
- store writes/s of LLM-sized step records (one commit each);
- peak memory of streaming 1,000 sessions x 10 steps with RunStore.steps() vs materialising
  them in a list (each measured in a fresh process).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

from gate import Gate, measured
from llmscaffold.core.base.records import Observation
from llmscaffold.core.config import ExperimentConfig
from llmscaffold.core.runtime.experiment import run_experiment
from llmscaffold.core.runtime.policies import make_policy
from llmscaffold.core.runtime.stepping import session_seed, step_seed
from llmscaffold.core.store import RunStore

RUNNER_FLOOR = 50.0  # steps/s in symbolic mode
OVERHEAD_FLOOR = 0.4  # runner / bare loop
WRITES_FLOOR = 100.0  # committed steps/s
MEMORY_FLOOR_MB = 500.0  # the brief: evals process 1,000 sessions under 500 MB


def bare_loop(config: ExperimentConfig) -> float:
    """Steps/s of the same sessions without records or a store (the baseline)."""
    from llmscaffold.physics import World
    from llmscaffold.symbolic import relations, tower_height

    policy = make_policy("random", positions=config.positions, weights=config.weights())
    t0 = time.perf_counter()
    with World(config.world_config()) as world:
        for i in range(config.sessions):
            seed = session_seed(config.seed, i)
            state = world.reset(seed)
            history = []
            for step in range(config.steps):
                obs = Observation(state=state, history=list(history), step=step, seed=step_seed(seed, step))
                action = policy.choose(obs).action
                out = world.execute(action, mode=config.mode)
                relations(out.state_after), tower_height(out.state_after)
                history.append(action)
                state = out.state_after
    return config.sessions * config.steps / (time.perf_counter() - t0)


def runner_rate(config: ExperimentConfig, path: str, workers: int = 1) -> float:
    """Steps/s of run_experiment (records, one commit per step)."""
    with RunStore(path) as store:
        t0 = time.perf_counter()
        run_experiment(config, store, workers=workers, progress=False)
        return config.sessions * config.steps / (time.perf_counter() - t0)


def fill_store(path: str, n_sessions: int) -> tuple[float, int]:
    """A store of n_sessions x 10 LLM-policy steps (prompts, answers, calls); (writes/s, bytes per record)."""
    seed_cfg = ExperimentConfig(
        objects="4 cubes + 1 sphere", positions="top,next,front", policy="llm", model="scripted",
        mode="symbolic", sessions=10, steps=10, seed=1,
        policy_options={"client_options": {"replies": ["<reasoning>A tall tower is interesting.</reasoning>\n"
                                                       "Selected action is : 3"], "cycle": True}},
    )
    with RunStore(path) as store:
        run_id = run_experiment(seed_cfg, store, progress=False)
        template = list(store.steps(run_id))
        t0 = time.perf_counter()
        n = 0
        for s in range(10, n_sessions):
            store.start_session(run_id, s, seed=s)
            for rec in template[(s % 10) * 10:(s % 10) * 10 + 10]:
                store.add_step(rec.model_copy(update={"session_index": s}))
                n += 1
            store.finish_session(run_id, s)
        rate = n / (time.perf_counter() - t0)
        size = store.execute("SELECT AVG(LENGTH(record)) FROM steps").fetchone()[0]
    return rate, int(size)


_READER = """
import sys, time
from llmscaffold.core.store import RunStore

def rss_mb():
    return int(next(l for l in open("/proc/self/status") if l.startswith("VmRSS")).split()[1]) / 1024

store = RunStore(sys.argv[1]); run_id = store.runs()[0].run_id
next(store.steps(run_id))  # warm up: first-use imports and validators are not the data
base = peak = rss_mb()
t0 = time.perf_counter()
if sys.argv[2] == "stream":
    n = 0
    for rec in store.steps(run_id):
        n += 1
        if n % 250 == 0:
            peak = max(peak, rss_mb())
else:
    recs = list(store.steps(run_id)); n = len(recs)
dt = time.perf_counter() - t0
peak = max(peak, rss_mb())
print(n, peak, peak - base, n / dt)
"""


def read_memory(path: str, how: str) -> tuple[int, float, float, float]:
    """(records, peak RSS MB, growth MB, records/s) of reading the whole run in a fresh process (RSS sampled)."""
    out = subprocess.run([sys.executable, "-c", _READER, path, how], capture_output=True, text=True, check=True)
    n, peak, growth, rate = out.stdout.split()
    return int(n), float(peak), float(growth), float(rate)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(ap, "fewer seeds and sessions (200 instead of 1,000 for memory)")
    args = ap.parse_args(argv)
    gate = Gate("runtime", args)
    sessions, seeds, repeats = (10, 3, 2) if args.quick else (30, 7, 3)
    n_mem = 200 if args.quick else 1000
    with tempfile.TemporaryDirectory() as tmp:
        warm_up = ExperimentConfig(objects="5 cubes", positions="top,next,front", policy="random", mode="symbolic",
                                   sessions=2, steps=10, seed=99)
        bare_loop(warm_up), runner_rate(warm_up, os.path.join(tmp, "warm.db"))  # first-use imports, caches
        bare, run1, run2 = [], [], []
        for seed in range(seeds):
            cfg = ExperimentConfig(objects="5 cubes", positions="top,next,front", policy="random", mode="symbolic",
                                   sessions=sessions, steps=10, seed=seed)
            bare.append(bare_loop(cfg))
            run1.append(runner_rate(cfg, os.path.join(tmp, f"a{seed}.db")))
            if seed < repeats:
                run2.append(runner_rate(cfg, os.path.join(tmp, f"b{seed}.db"), workers=2))
        gate.figure("runner_steps_per_s", f"session runner, symbolic mode, random policy, {sessions}x10 steps, "
                    "1 worker, a commit per step", run1, "seeds", floor=RUNNER_FLOOR, fmt=",.0f", unit="steps/s",
                    baseline=measured("the bare loop (same world and actions, no records, no store)", bare))
        gate.figure("runner_over_bare", "runner steps/s over the bare loop's, same seed",
                    [r / b for r, b in zip(run1, bare)], "seeds", floor=OVERHEAD_FLOOR, fmt=".2f")
        gate.figure("workers2_over_1", f"2 workers over 1, same run (no floor: {os.cpu_count()} shared cores)",
                    [w / r for w, r in zip(run2, run1)], "seeds", fmt=".2f")
        writes, sizes, stream, listed = [], [], [], []
        for rep in range(repeats):
            mem_db = os.path.join(tmp, f"mem{rep}.db")
            rate, size = fill_store(mem_db, n_mem)
            writes.append(rate)
            sizes.append(size)
            stream.append(read_memory(mem_db, "stream"))
            listed.append(read_memory(mem_db, "list"))
        gate.figure("store_writes_per_s", f"store writes of LLM-policy step records ({sizes[0]} bytes each, "
                    "a commit per step)", writes, "repeats", floor=WRITES_FLOOR, fmt=",.0f", unit="steps/s")
        n = stream[0][0]
        gate.figure("stream_peak_rss_mb", f"peak RSS streaming {n} steps ({n_mem} sessions x 10) with "
                    "RunStore.steps(), fresh process", [s[1] for s in stream], "repeats", floor=MEMORY_FLOOR_MB,
                    op="<=", fmt=",.0f", unit="MB",
                    baseline=measured("list(RunStore.steps()) in a fresh process", [x[1] for x in listed]))
        gate.note(f"growth while reading: streaming +{statistics.median(s[2] for s in stream):.0f} MB, list() "
                  f"+{statistics.median(x[2] for x in listed):.0f} MB; streaming reads "
                  f"{statistics.median(s[3] for s in stream):,.0f} records/s")
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
