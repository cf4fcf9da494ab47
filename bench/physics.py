"""Benchmark the physics world: arm-mode speed, kinematic throughput, success and agreement.

Run: python bench/physics.py [--quick] [--json PATH] [--floor NAME=VALUE]. Prints each figure
as the median and range over seeds (or over actions, for the arm's seconds per action) with
its floor and, for the arm's speed, the ratio to the authors' implementation (reported: 1 to
1.7 s per pick-and-place, REFERENCE.md). Random sessions of 10 actions from random initial
scenes, as in the paper; positions top / next / front drawn uniformly.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections import Counter

import numpy as np

from gate import Gate, reported
from llmscaffold.core.base.types import Action, WorldConfig, make_objects
from llmscaffold.physics import World

AUTHORS_S = (1.0, 1.7)


def random_action(rng: np.random.Generator, n: int, positions=("top", "next", "front")) -> Action:
    """Uniform source, uniform target among the others, uniform position."""
    src = int(rng.integers(n))
    tgt = int(rng.choice([i for i in range(n) if i != src]))
    return Action(source=src, target=tgt, position=positions[int(rng.integers(len(positions)))])


def sessions(mode: str, n_sessions: int, steps: int, seed: int, config: WorldConfig):
    """Yield (state_before, action, outcome) over random sessions."""
    rng = np.random.default_rng(seed)
    with World(config) as world:
        for s in range(n_sessions):
            state = world.reset(seed * 1000 + s)
            for _ in range(steps):
                action = random_action(rng, len(state.objects))
                out = world.execute(action, mode)
                yield state, action, out
                state = out.state_after


def arm_speed(n_sessions: int, seed: int) -> tuple[list[float], Counter]:
    """Wall seconds of each arm-mode action over random sessions, and their statuses."""
    outs = [o for _, _, o in sessions("arm", n_sessions, 10, seed, WorldConfig())]
    return [o.wall_s for o in outs], Counter(o.status.value for o in outs)


def kinematic_rate(n_sessions: int, seed: int) -> tuple[float, float]:
    """Kinematic actions per second: (per wall second of execute calls, overall incl. resets)."""
    t0 = time.perf_counter()
    walls = [o.wall_s for _, _, o in sessions("kinematic", n_sessions, 10, seed, WorldConfig())]
    return len(walls) / sum(walls), len(walls) / (time.perf_counter() - t0)


def top_success(n_trials: int, seed: int) -> tuple[int, int]:
    """(successes, reachable trials) of arm top placements from fresh 5-cube scenes."""
    from llmscaffold.symbolic import SceneGraph

    rng = np.random.default_rng(seed)
    ok = trials = 0
    with World() as world:
        for t in range(n_trials):
            state = world.reset(5000 + 1000 * seed + t)
            src, tgt = (int(v) for v in rng.choice(5, size=2, replace=False))
            out = world.execute(Action(source=src, target=tgt, position="top"), "arm")
            if out.status.value == "unreachable":
                continue
            trials += 1
            g = SceneGraph.from_state(out.state_after)
            before = SceneGraph.from_state(state)
            on_target = g.base_of(src) == g.base_of(tgt) and g.top_of(tgt) == src
            ok += int(out.status.value == "ok" and on_target
                      and g.heights()[src] == before.heights()[before.top_of(tgt)] + 1)
    return ok, trials


def agreement(n_sessions: int, objects: str, seed: int) -> tuple[int, int, list[str]]:
    """(identical relations, compared, examples of disagreement): kinematic vs arm outcomes.

    States come from random kinematic sessions; each (state, action) is replayed from a
    fresh rebuild of the state in both modes, with the same seed.
    """
    from llmscaffold.symbolic import relations

    config = WorldConfig(objects=make_objects(objects.split(",")))
    same = total = 0
    bad: list[str] = []
    for state, action, _ in sessions("kinematic", n_sessions, 10, seed, config):
        results = []
        for mode in ("kinematic", "arm"):
            with World.from_state(state, seed=7) as w:
                out = w.execute(action, mode)  # type: ignore[arg-type]
                results.append((out.status.value, relations(out.state_after)))
        total += 1
        if results[0] == results[1]:
            same += 1
        elif len(bad) < 5:
            bad.append(f"{action.sentence(state.objects)}: kinematic {results[0][0]} "
                       f"{len(results[0][1])} relations, arm {results[1][0]} {len(results[1][1])}")
    return same, total, bad


def symbolic_agreement(n_sessions: int, objects: str, seed: int) -> tuple[int, int]:
    """(identical relations, compared): the symbolic effect model vs kinematic physics."""
    from llmscaffold.symbolic import EffectModel, relations

    config = WorldConfig(objects=make_objects(objects.split(",")))
    model = EffectModel()
    same = total = 0
    for state, action, out in sessions("kinematic", n_sessions, 10, seed, config):
        pred = model.predict(state, action)
        total += 1
        same += int(pred.status == out.status
                    and relations(pred.state_after) == relations(out.state_after))
    return same, total


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(ap, "fewer seeds and trials (a smoke run)")
    args = ap.parse_args(argv)
    seeds = range(2) if args.quick else range(5)
    k = 0.2 if args.quick else 1.0
    gate = Gate("physics", args)

    times, statuses, cpu = [], Counter(), 0.0
    for seed in seeds:
        c0 = time.process_time()
        t, st = arm_speed(max(1, int(2 * k)), 10 + seed)
        cpu += time.process_time() - c0
        times += t
        statuses.update(st)
    gate.figure("arm_s_per_action", "arm mode, wall seconds per random pick-and-place (5 cubes)", times, "actions",
                floor=0.15, op="<=", fmt=".3f", unit="s",
                baseline=reported("the authors' implementation, headless, 2 cores (REFERENCE.md)", *AUTHORS_S))
    gate.note(f"mean CPU s per action {cpu / len(times):.3f} (wall exceeds CPU when the cores are shared); "
              f"statuses {dict(sorted(statuses.items()))}")
    rates = [kinematic_rate(max(2, int(6 * k)), 20 + seed) for seed in seeds]
    gate.figure("kinematic_actions_per_s", "kinematic mode, actions per second of execute calls",
                [r[0] for r in rates], "seeds", floor=100, fmt=",.0f", unit="actions/s")
    gate.note(f"counting a world reset every 10 actions: {statistics.median(r[1] for r in rates):,.0f}/s (median)")
    tops = [top_success(max(5, int(20 * k)), 30 + seed) for seed in seeds]
    gate.figure("arm_top_success", "arm top placements onto reachable targets that land on top",
                [ok / max(n, 1) for ok, n in tops], "seeds", floor=0.99, fmt=".1%")
    gate.note(f"pooled {sum(ok for ok, _ in tops)}/{sum(n for _, n in tops)}")
    for name, objects in (("5cubes", "cube,cube,cube,cube,cube"), ("sphere", "cube,cube,cube,cube,sphere")):
        res = [agreement(max(1, int(3 * k)), objects, 40 + seed) for seed in seeds]
        gate.figure(f"kinematic_arm_agreement_{name}", f"kinematic vs arm, identical relations ({objects})",
                    [same / max(total, 1) for same, total, _ in res], "seeds", floor=0.95, fmt=".1%")
        gate.note(f"pooled {sum(r[0] for r in res)}/{sum(r[1] for r in res)}")
        for line in [b for r in res for b in r[2]][:3]:
            gate.note(f"differs: {line}")
    for name, objects in (("5cubes", "cube,cube,cube,cube,cube"), ("sphere", "cube,cube,cube,cube,sphere")):
        res2 = [symbolic_agreement(max(2, int(6 * k)), objects, 50 + seed) for seed in seeds]
        gate.figure(f"symbolic_kinematic_agreement_{name}", f"symbolic model vs kinematic, identical relations "
                    f"({objects}; gated in bench/symbolic.py)", [s / max(t, 1) for s, t in res2], "seeds", fmt=".1%")
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
