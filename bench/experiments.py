"""Benchmark: the paper's experiment 3 with the random policy, memory of a long run, faithful baseline.

Prints, each with its floor and the ratio to the baseline it names:
- wall seconds of exp3 (5 cubes; top, next, front), random policy, 40 sessions x 10 steps,
  in kinematic mode (floor <= 30 s) and in arm mode (baseline: the authors' 1-1.7 s per arm
  action, REFERENCE.md);
- peak RSS of a 1,000-session symbolic-mode run plus its metrics pass, in a child process
  (floor <= 500 MB);
- faithfulness of the random baseline in each mode: the share of exp1 sessions (4 cubes; top,
  next) with the tallest tower by step T against the exact symbolic reach probability.

Usage: python bench/experiments.py [--small] [--sessions 40] [--arm-sessions 40]
       [--memory-sessions 1000] [--faith-steps 10] [--faith-sessions symbolic=400,kinematic=200,arm=40]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

KINEMATIC_FLOOR_S = 30.0
RSS_FLOOR_MB = 500.0


def _config(preset: str, mode: str, sessions: int, steps: int, seed: int = 0):
    from llmscaffold.core.config import make_config
    from llmscaffold.core.presets import get_preset

    return make_config(get_preset(preset).config, policy="random", mode=mode, sessions=sessions, steps=steps,
                       seed=seed)


def timed_run(db: Path, preset: str, mode: str, sessions: int, steps: int, workers: int) -> tuple[float, str, int]:
    """(wall seconds, run id, steps recorded) of one random run."""
    from llmscaffold.core.session import run_experiment
    from llmscaffold.core.store import RunStore

    with RunStore(db) as store:
        t0 = time.perf_counter()
        run_id = run_experiment(_config(preset, mode, sessions, steps), store, workers=workers, progress=False)
        wall = time.perf_counter() - t0
        n = store.run(run_id).n_steps
    return wall, run_id, n


_CHILD = r"""
import json, os, resource, sys, time
os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
sys.path.insert(0, {bench_dir!r})
from experiments import _config
from llmscaffold.core.session import run_experiment
from llmscaffold.core.store import RunStore
from llmscaffold.evals.metrics import compute_metrics
store = RunStore({db!r})
t0 = time.perf_counter()
run_id = run_experiment(_config("exp3", "symbolic", {sessions}, {steps}), store, progress=False)
run_s = time.perf_counter() - t0
m = compute_metrics(store.steps(run_id), run_id=run_id, tallest_possible=5)
print(json.dumps({{"run_s": run_s, "steps": m.steps_total, "sessions": m.n_sessions,
                  "reached": m.sessions_reaching_tallest,
                  "maxrss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}}))
"""


def memory_run(db: Path, sessions: int, steps: int) -> dict:
    """Run a long symbolic run and its metrics pass in a fresh process; its peak RSS in MB."""
    code = _CHILD.format(bench_dir=str(Path(__file__).resolve().parent), db=str(db), sessions=sessions, steps=steps)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=3600)
    if proc.returncode != 0:
        raise SystemExit(f"memory run failed:\n{proc.stderr[-2000:]}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["peak_rss_mb"] = out["maxrss_kb"] / 1024.0  # Linux reports kilobytes
    return out


def faithfulness(db: Path, mode: str, sessions: int, steps: int, exact_states: int, workers: int):
    """Faithfulness of exp1's random baseline in one mode."""
    from llmscaffold.core.store import RunStore
    from llmscaffold.evals.faithful import check_faithful, initial_states, sampler_for
    from llmscaffold.evals.metrics import compute_metrics

    cfg = _config("exp1", mode, sessions, steps, seed=1)
    wall, run_id, _ = timed_run(db, "exp1", mode, sessions, steps, workers)
    with RunStore(db) as store:
        m = compute_metrics(store.steps(run_id), run_id=run_id, label=f"exp1 random {mode}", tallest_possible=4)
        t0 = time.perf_counter()
        res = check_faithful(m, initial_states(store, run_id), sampler_for(cfg), mode=mode,
                             displacement=cfg.displacement, exact_states=exact_states)
    return res, wall, time.perf_counter() - t0


def _parse_faith(text: str) -> dict[str, int]:
    out = {}
    for part in text.split(","):
        mode, _, n = part.partition("=")
        if mode.strip() not in ("symbolic", "kinematic", "arm") or not n.strip().isdigit():
            raise SystemExit(f"--faith-sessions: cannot read {part!r}; write e.g. symbolic=400,kinematic=200,arm=40")
        out[mode.strip()] = int(n)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--small", action="store_true", help="a quick run: few arm sessions, 100-session memory run")
    ap.add_argument("--sessions", type=int, default=40, help="exp3 sessions in kinematic mode (default 40)")
    ap.add_argument("--arm-sessions", type=int, default=None, help="exp3 sessions in arm mode (default 40; 0 skips)")
    ap.add_argument("--steps", type=int, default=10, help="steps per session (default 10)")
    ap.add_argument("--memory-sessions", type=int, default=None, help="sessions of the symbolic memory run (1000)")
    ap.add_argument("--faith-steps", type=int, default=None,
                    help="reach of the tallest tower by this step (default 10; 4 with --small)")
    ap.add_argument("--faith-sessions", default=None,
                    help="sessions per mode for faithfulness (default symbolic=400,kinematic=200,arm=40)")
    ap.add_argument("--exact-states", type=int, default=2, help="initial scenes the exact value averages (default 2)")
    ap.add_argument("--workers", type=int, default=1, help="worker processes for the runs (default 1)")
    ap.add_argument("--keep", metavar="DIR", help="keep the run stores in DIR (default: a temporary folder)")
    args = ap.parse_args(argv)
    arm_n = args.arm_sessions if args.arm_sessions is not None else (4 if args.small else 40)
    faith_steps = args.faith_steps if args.faith_steps is not None else (4 if args.small else 10)
    mem_n = args.memory_sessions if args.memory_sessions is not None else (100 if args.small else 1000)
    faith = _parse_faith(args.faith_sessions or ("symbolic=200,kinematic=40,arm=8" if args.small
                                                  else "symbolic=400,kinematic=200,arm=40"))
    from llmscaffold.evals.reference import AUTHORS_ARM_S_PER_ACTION

    tmp = tempfile.TemporaryDirectory() if not args.keep else None
    folder = Path(args.keep or tmp.name)  # type: ignore[union-attr]
    folder.mkdir(parents=True, exist_ok=True)
    print(f"llmscaffold bench/experiments.py on {os.cpu_count()} cores, load average "
          f"{os.getloadavg()[0]:.1f} (numbers measured under this load)")

    wall, _, n = timed_run(folder / "exp3.db", "exp3", "kinematic", args.sessions, args.steps, args.workers)
    ok = "ok" if wall <= KINEMATIC_FLOOR_S * args.sessions / 40 else "FAIL"
    print(f"exp3 random kinematic: {args.sessions} sessions x {args.steps} steps: {wall:.1f} s wall "
          f"({wall / max(n, 1) * 1000:.1f} ms/step) | floor <= {KINEMATIC_FLOOR_S:.0f} s for 40 sessions: {ok} | "
          f"ratio to the authors' {AUTHORS_ARM_S_PER_ACTION[0]}-{AUTHORS_ARM_S_PER_ACTION[1]} s per arm action: "
          f"{AUTHORS_ARM_S_PER_ACTION[0] / (wall / max(n, 1)):.0f}x-{AUTHORS_ARM_S_PER_ACTION[1] / (wall / max(n, 1)):.0f}x "
          "faster")
    if arm_n > 0:
        wall, _, n = timed_run(folder / "exp3.db", "exp3", "arm", arm_n, args.steps, args.workers)
        per = wall / max(n, 1)
        print(f"exp3 random arm: {arm_n} sessions x {args.steps} steps: {wall:.1f} s wall ({per:.2f} s/action; "
              f"{per * 400:.0f} s for 40 sessions) | baseline: the authors' {AUTHORS_ARM_S_PER_ACTION[0]}-"
              f"{AUTHORS_ARM_S_PER_ACTION[1]} s per arm action | ratio "
              f"{AUTHORS_ARM_S_PER_ACTION[0] / per:.2f}x-{AUTHORS_ARM_S_PER_ACTION[1] / per:.2f}x faster")

    mem = memory_run(folder / "memory.db", mem_n, args.steps)
    ok = "ok" if mem["peak_rss_mb"] <= RSS_FLOOR_MB else "FAIL"
    print(f"exp3 random symbolic: {mem['sessions']} sessions ({mem['steps']} steps) run + metrics pass: peak RSS "
          f"{mem['peak_rss_mb']:.0f} MB, run {mem['run_s']:.1f} s | floor <= {RSS_FLOOR_MB:.0f} MB: {ok} | "
          f"ratio to floor {mem['peak_rss_mb'] / RSS_FLOOR_MB:.2f}; {mem['reached']} sessions reached 5")

    print(f"faithfulness: exp1 random (4 cubes; top, next), share with a 4-tower by step {faith_steps}, "
          f"exact = symbolic.reach_probability averaged over {args.exact_states} initial scene(s); "
          "floor: binomial p >= 0.01")
    for mode, n in faith.items():
        if n <= 0:
            continue
        res, wall, exact_s = faithfulness(folder / f"faith_{mode}.db", mode, n, faith_steps, args.exact_states,
                                          args.workers)
        a = res.agreement
        print(f"  {mode:9s}: {res.sessions} sessions ({wall:.1f} s): empirical {a.observed:.3f} "
              f"[{a.low:.3f}, {a.high:.3f}] vs exact {a.expected:.3f} ({exact_s:.1f} s) | p = {a.p_value:.3g}: "
              f"{'ok' if a.agrees else 'FAIL'} | ratio empirical/exact "
              f"{(a.observed / a.expected) if a.expected else float('nan'):.2f}; curve empirical "
              f"{' '.join(f'{v:.3f}' for v in res.empirical)} exact {' '.join(f'{v:.3f}' for v in res.exact)}")
    if tmp is not None:
        tmp.cleanup()
    print(f"own peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
