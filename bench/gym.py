"""Benchmark the Gymnasium env llmscaffold/Tabletop-v0: env steps per second in one process, per mode.

Run: python bench/gym.py [--quick] [--json PATH] [--floor NAME=VALUE] [--repeats 5]
[--symbolic-steps 20000] [--kinematic-steps 200] [--arm-steps 60] [--objects '4 cubes + 1 sphere']
[--positions top,next,front].

Each repeat makes a fresh env (the issue's example scene: 4 cubes + 1 sphere, top/next/front, the
env's defaults otherwise: height reward, 10-step episodes, the paper's prompt and 10 candidates in
every info), resets it with the repeat's seed and plays random actions (drawn beforehand from its
action space, seeded) for the given number of steps, resetting when an episode ends; the figure is
steps over wall seconds, resets included. Floor (issue 25): >= 5,000 steps/s in symbolic mode,
median over repeats; kinematic and arm are reported, and symbolic with prompt=False (the info
holds no prompt, so no candidates are drawn). Beside each: the process CPU time per step.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

from gate import Gate
from llmscaffold.core.runtime.gym_env import TabletopEnv

SYMBOLIC_FLOOR = 5_000.0  # issue 25: "in symbolic mode, one process makes at least 5,000 env steps per second"


def rollout(mode: str, steps: int, seed: int, objects: str, positions: str, prompt: bool = True
            ) -> tuple[float, float]:
    """(steps per wall second, CPU seconds per step) of one env playing `steps` random actions."""
    env = TabletopEnv(objects=objects, positions=positions, mode=mode, prompt=prompt)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)]
    t0, c0 = time.perf_counter(), time.process_time()
    env.reset(seed=seed)
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    env.close()
    return steps / wall, cpu / steps


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(ap, "3 repeats of a tenth of the steps")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--symbolic-steps", type=int, default=20_000)
    ap.add_argument("--kinematic-steps", type=int, default=200)
    ap.add_argument("--arm-steps", type=int, default=60)
    ap.add_argument("--objects", default="4 cubes + 1 sphere")
    ap.add_argument("--positions", default="top,next,front")
    args = ap.parse_args(argv)
    gate = Gate("gym", args)
    repeats = 3 if args.quick else args.repeats
    scale = 10 if args.quick else 1
    plan = [("symbolic", True, args.symbolic_steps, SYMBOLIC_FLOOR), ("symbolic", False, args.symbolic_steps, None),
            ("kinematic", True, args.kinematic_steps, None), ("arm", True, args.arm_steps, None)]
    rollout("symbolic", 200, 0, args.objects, args.positions)  # imports and caches warm, not timed
    for mode, prompt, steps, floor in plan:
        steps = max(10, steps // scale)
        runs = [rollout(mode, steps, seed, args.objects, args.positions, prompt) for seed in range(repeats)]
        name = f"{mode}_steps_per_s" if prompt else f"{mode}_no_prompt_steps_per_s"
        what = "" if prompt else ", prompt=False (no prompt or candidates drawn)"
        gate.figure(name, f"{mode} env steps per second, one process{what} ({args.objects}; "
                    f"{args.positions}; {steps} random steps a repeat)", [r[0] for r in runs], "repeats",
                    floor=floor, unit="steps/s", fmt=",.0f")
        gate.note(f"CPU time per step: median {statistics.median(r[1] for r in runs) * 1e6:,.0f} us "
                  f"[{min(r[1] for r in runs) * 1e6:,.0f} - {max(r[1] for r in runs) * 1e6:,.0f}]")
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
