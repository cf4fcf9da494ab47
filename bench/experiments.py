"""Benchmark: the paper's experiment 3 with the random policy, memory of a long run, faithful baseline.

Prints, each as the median and range over seeds, with its floor and the baseline it names:
- wall seconds of exp3 (5 cubes; top, next, front), random policy, 40 sessions x 10 steps,
  in kinematic mode (floor <= 30 s) and in arm mode (baseline: the authors' 1-1.7 s per arm
  action, REFERENCE.md);
- peak RSS of a 1,000-session symbolic-mode run plus its metrics pass, in a child process
  (floor <= 500 MB);
- faithfulness of the random baseline in each mode: the share of exp1 sessions (4 cubes; top,
  next) with the tallest tower by step T against the exact symbolic reach probability.

Usage: python bench/experiments.py [--quick] [--json PATH] [--floor NAME=VALUE] [--seeds 3]
       [--sessions 40] [--arm-sessions 40]
       [--memory-sessions 1000] [--faith-steps 10] [--faith-sessions symbolic=400,kinematic=200,arm=40]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

from gate import Gate, reported  # noqa: E402

KINEMATIC_FLOOR_S = 30.0  # for 40 sessions
ARM_FLOOR_S = 0.15
RSS_FLOOR_MB = 500.0
P_FLOOR = 0.01


def _config(preset: str, mode: str, sessions: int, steps: int, seed: int = 0):
    from llmscaffold.core.config import make_config
    from llmscaffold.core.presets import get_preset

    return make_config(get_preset(preset).config, policy="random", mode=mode, sessions=sessions, steps=steps,
                       seed=seed)


def timed_run(db: Path, preset: str, mode: str, sessions: int, steps: int, workers: int,
              seed: int = 0) -> tuple[float, str, int]:
    """(wall seconds, run id, steps recorded) of one random run."""
    from llmscaffold.core.runtime.experiment import run_experiment
    from llmscaffold.core.store import RunStore

    with RunStore(db) as store:
        t0 = time.perf_counter()
        run_id = run_experiment(_config(preset, mode, sessions, steps, seed), store, workers=workers, progress=False)
        wall = time.perf_counter() - t0
        n = store.run(run_id).n_steps
    return wall, run_id, n


_CHILD = r"""
import json, os, resource, sys, time
os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
sys.path.insert(0, {bench_dir!r})
from experiments import _config
from llmscaffold.core.runtime.experiment import run_experiment
from llmscaffold.core.store import RunStore
from llmscaffold.evals.experiments.metrics import compute_metrics
store = RunStore({db!r})
t0 = time.perf_counter()
run_id = run_experiment(_config("exp3", "symbolic", {sessions}, {steps}, {seed}), store, progress=False)
run_s = time.perf_counter() - t0
m = compute_metrics(store.steps(run_id), run_id=run_id, tallest_possible=5)
print(json.dumps({{"run_s": run_s, "steps": m.steps_total, "sessions": m.n_sessions,
                  "reached": m.sessions_reaching_tallest,
                  "maxrss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}}))
"""


def memory_run(db: Path, sessions: int, steps: int, seed: int = 0) -> dict:
    """Run a long symbolic run and its metrics pass in a fresh process; its peak RSS in MB."""
    code = _CHILD.format(bench_dir=str(Path(__file__).resolve().parent), db=str(db), sessions=sessions, steps=steps,
                         seed=seed)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=3600)
    if proc.returncode != 0:
        raise SystemExit(f"memory run failed:\n{proc.stderr[-2000:]}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["peak_rss_mb"] = out["maxrss_kb"] / 1024.0  # Linux reports kilobytes
    return out


def faithfulness(db: Path, mode: str, sessions: int, steps: int, exact_states: int, workers: int, seed: int):
    """Faithfulness of exp1's random baseline in one mode."""
    from llmscaffold.core.store import RunStore
    from llmscaffold.evals.experiments.faithful import check_faithful, initial_states, sampler_for
    from llmscaffold.evals.experiments.metrics import compute_metrics

    cfg = _config("exp1", mode, sessions, steps, seed=seed)
    wall, run_id, _ = timed_run(db, "exp1", mode, sessions, steps, workers, seed)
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


def per_session_seconds(db: Path, run_id: str) -> list[float]:
    """Mean wall seconds executing an action, per session of a recorded run (the physics alone)."""
    from llmscaffold.core.store import RunStore

    by: dict[int, list[float]] = {}
    with RunStore(db) as store:
        for rec in store.steps(run_id):
            by.setdefault(rec.session_index, []).append(rec.exec_s)
    return [sum(v) / len(v) for v in by.values()]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(ap, "few sessions and one seed: 4 arm sessions, a 100-session memory run (smoke run)")
    ap.add_argument("--small", dest="quick", action="store_true", help="the same as --quick")
    ap.add_argument("--seeds", type=int, default=None, help="seeds of every run (default 3; 1 with --quick)")
    ap.add_argument("--sessions", type=int, default=40, help="exp3 sessions in kinematic mode (default 40)")
    ap.add_argument("--arm-sessions", type=int, default=None, help="exp3 sessions in arm mode (default 40; 0 skips)")
    ap.add_argument("--steps", type=int, default=10, help="steps per session (default 10)")
    ap.add_argument("--memory-sessions", type=int, default=None, help="sessions of the symbolic memory run (1000)")
    ap.add_argument("--faith-steps", type=int, default=None,
                    help="reach of the tallest tower by this step (default 10; 4 with --quick)")
    ap.add_argument("--faith-sessions", default=None,
                    help="sessions per mode for faithfulness (default symbolic=400,kinematic=200,arm=40)")
    ap.add_argument("--exact-states", type=int, default=2, help="initial scenes the exact value averages (default 2)")
    ap.add_argument("--workers", type=int, default=1, help="worker processes for the runs (default 1)")
    ap.add_argument("--keep", metavar="DIR", help="keep the run stores in DIR (default: a temporary folder)")
    args = ap.parse_args(argv)
    q = args.quick
    seeds = range(args.seeds or (1 if q else 3))
    arm_n = args.arm_sessions if args.arm_sessions is not None else (4 if q else 40)
    faith_steps = args.faith_steps if args.faith_steps is not None else (4 if q else 10)
    mem_n = args.memory_sessions if args.memory_sessions is not None else (100 if q else 1000)
    faith = _parse_faith(args.faith_sessions or ("symbolic=200,kinematic=40,arm=8" if q
                                                  else "symbolic=400,kinematic=200,arm=40"))
    from llmscaffold.evals.experiments.paper import AUTHORS_ARM_S_PER_ACTION as AUTHORS

    tmp = tempfile.TemporaryDirectory() if not args.keep else None
    folder = Path(args.keep or tmp.name)  # type: ignore[union-attr]
    folder.mkdir(parents=True, exist_ok=True)
    gate = Gate("experiments", args)

    n_actions = args.sessions * args.steps
    walls = [timed_run(folder / f"exp3_kin{seed}.db", "exp3", "kinematic", args.sessions, args.steps, args.workers,
                       seed)[0] for seed in seeds]
    gate.figure("exp3_kinematic_s", f"exp3 random, kinematic mode, {args.sessions} sessions x {args.steps} steps, "
                "wall seconds", walls, "seeds", floor=KINEMATIC_FLOOR_S * args.sessions / 40, op="<=", fmt=".1f",
                unit="s", baseline=reported(f"the authors' arm, {n_actions} actions at {AUTHORS[0]}-{AUTHORS[1]} s "
                                            "each (REFERENCE.md)", AUTHORS[0] * n_actions, AUTHORS[1] * n_actions))
    if arm_n > 0:
        per, walls = [], []
        for seed in seeds:
            db = folder / f"exp3_arm{seed}.db"
            wall, run_id, n = timed_run(db, "exp3", "arm", arm_n, args.steps, args.workers, seed)
            walls.append(wall / max(n, 1))
            per += per_session_seconds(db, run_id)
        gate.figure("exp3_arm_s_per_action", f"exp3 random, arm mode, wall seconds per action of each session "
                    f"({arm_n} sessions x {args.steps} steps per seed)", per, "sessions", floor=ARM_FLOOR_S, op="<=",
                    fmt=".3f", unit="s",
                    baseline=reported("the authors' arm per action (REFERENCE.md)", *AUTHORS))
        gate.note(f"whole run incl. world rebuilds and store: {statistics.median(walls):.3f} s per action "
                  f"(median over seeds), {statistics.median(walls) * 400:.0f} s for 40 sessions")

    mems = [memory_run(folder / f"memory{seed}.db", mem_n, args.steps, seed) for seed in seeds]
    gate.figure("memory_peak_rss_mb", f"exp3 random, symbolic mode, {mems[0]['sessions']} sessions "
                f"({mems[0]['steps']} steps) run + metrics pass, peak RSS of a fresh process",
                [m["peak_rss_mb"] for m in mems], "seeds", floor=RSS_FLOOR_MB, op="<=", fmt=",.0f", unit="MB")
    gate.note(f"run {statistics.median(m['run_s'] for m in mems):.1f} s (median); sessions reaching 5: "
              f"{', '.join(str(m['reached']) for m in mems)}")

    gate.note(f"faithfulness: exp1 random (4 cubes; top, next), share with a 4-tower by step {faith_steps} against "
              f"the exact symbolic.reach_probability (averaged over {args.exact_states} initial scene(s)); floor: "
              "binomial p >= 0.01")
    for mode, n in faith.items():
        if n <= 0:
            continue
        results = [faithfulness(folder / f"faith_{mode}{seed}.db", mode, n, faith_steps, args.exact_states,
                                args.workers, seed) for seed in seeds]
        gate.figure(f"faithful_p_{mode}", f"random baseline vs exact reach probability, {mode} mode, {n} sessions, "
                    "binomial p-value", [r.agreement.p_value for r, _, _ in results], "seeds", floor=P_FLOOR,
                    fmt=".3g")
        gate.note(f"{mode}: empirical " + ", ".join(f"{r.agreement.observed:.3f} [{r.agreement.low:.3f}, "
                                                     f"{r.agreement.high:.3f}]" for r, _, _ in results)
                  + f" vs exact {results[0][0].agreement.expected:.3f} "
                  f"({statistics.median(w for _, w, _ in results):.1f} s per run)")
    if tmp is not None:
        tmp.cleanup()
    gate.note(f"own peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
