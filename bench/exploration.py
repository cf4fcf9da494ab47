"""Benchmark compare-exploration: its wall time at the issue's budget, and whether active learning teaches more.

Run: python bench/exploration.py [--quick] [--json PATH] [--floor NAME=VALUE]. Both parts run the real
command (`llmscaffold compare-exploration`) on a fresh store:
- the comparison in symbolic mode, 20 sessions x 10 steps per policy (the command's defaults), all six
  policies, the embedded model for the llm, one run seed on exp2: its wall seconds (floor: 15 minutes);
- uncertainty against random on exp2, 3 run seeds (the first shared with the part above), the learner's
  whole-effect accuracy at N = 200 on the shared held-out set (median over 3 training seeds per run):
  the paired gain per run seed must be above 0 (floor 0.001).
--quick leaves out the llm (the other five policies) in the timing part; --keep DIR keeps the store and reports.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from gate import Gate, measured

COMPARE_FLOOR_S = 15 * 60.0
GAIN_FLOOR = 0.001  # whole-effect accuracy points; above 0 at three decimals
SETTING = "exp2"
SEEDS = 3


def _cli(args: list[str], cwd: Path) -> tuple[float, float, str]:
    """Run `llmscaffold ARGS` in cwd; (wall seconds, CPU seconds, stdout); raises on a non-zero exit."""
    import resource

    exe = Path(sys.executable).with_name("llmscaffold")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run([str(exe), *args], cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    if r.returncode != 0:
        raise SystemExit(f"llmscaffold {' '.join(args)} exited {r.returncode}: {r.stderr[-1500:]}")
    return wall, cpu, r.stdout


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(ap, "the timing part without the llm policy")
    ap.add_argument("--keep", metavar="DIR", help="copy the store and both reports there (default: nothing kept)")
    args = ap.parse_args(argv)
    gate = Gate("exploration", args)
    policies = "random,novelty,uncertainty,progress,oracle" if args.quick else \
        "random,llm,novelty,uncertainty,progress,oracle"
    with tempfile.TemporaryDirectory() as tmp:
        cwd = Path(tmp)
        load0 = os.getloadavg()[0]
        wall, cpu, out = _cli(["compare-exploration", "--settings", SETTING, "--seeds", "1", "--policies", policies,
                          "--db", "x.db", "--out", "one", "--no-progress"], cwd)
        data = json.loads((cwd / "one" / "exploration.json").read_text())
        per = data["settings"][0]["wall_s"]
        gate.note(f"load average at start {load0:.1f}; per policy (s): "
                  + ", ".join(f"{p} {s:.0f}" for p, s in per.items()))
        llm = [r for r in data["settings"][0]["runs"] if r["policy"] == "llm"]
        if llm:
            r = llm[0]
            gate.note(f"llm: {r['calls']} calls, {r['tokens']:,} tokens, {r['call_s']:.0f} s in calls")
        gate.figure("compare_s", f"compare-exploration {SETTING}, {policies.count(',') + 1} policies x 20 x 10 "
                    "steps, symbolic, 1 seed, learning curves included", [wall], "repeats", floor=COMPARE_FLOOR_S,
                    op="<=", unit="s", fmt=",.0f")
        # on a shared machine the wall time is mostly waiting: the CPU seconds are what the work costs
        gate.figure("compare_cpu_s", "the same run's CPU seconds (user + system; no floor)", [cpu], "repeats",
                    unit="s", fmt=",.0f")
        _, _, out = _cli(["compare-exploration", "--settings", SETTING, "--seeds", str(SEEDS), "--policies",
                       "random,uncertainty", "--sizes", "200", "--db", "x.db", "--out", "gain", "--no-progress"], cwd)
        acc = json.loads((cwd / "gain" / "exploration.json").read_text())["settings"][0]["accuracy"]
        # accuracy lists hold runs x training seeds in run-seed order: one median per run seed
        per_seed = {p: [statistics.median(v[i:i + 3]) for i in range(0, len(v), 3)] for p, v in
                    ((p, acc[p]["200"]) for p in ("random", "uncertainty"))}
        gate.figure("uncertainty_all_n200", f"whole effect right at N=200 from uncertainty's data ({SETTING})",
                    per_seed["uncertainty"], "run seeds", fmt=".3f",
                    baseline=measured("random's data, same seeds and test set", per_seed["random"]))
        gains = [u - r for u, r in zip(per_seed["uncertainty"], per_seed["random"])]
        gate.figure("uncertainty_gain_n200", "uncertainty minus random, paired by run seed", gains, "run seeds",
                    floor=GAIN_FLOOR, fmt=".3f")
        if args.keep:
            import shutil

            shutil.copytree(cwd, args.keep, dirs_exist_ok=True)
            gate.note(f"store and reports kept in {args.keep}")
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
