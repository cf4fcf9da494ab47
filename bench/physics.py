"""Benchmark the physics world: arm-mode speed, kinematic throughput, success and agreement.

Run: python bench/physics.py [--quick]. Prints each figure with its floor and, for the arm's
speed, the ratio to the authors' implementation (1 to 1.7 s per pick-and-place measured on
this 2-core machine). Random sessions of 10 actions from random initial scenes, as in the
paper; positions top / next / front drawn uniformly.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections import Counter

import numpy as np

from llmscaffold.core.types import Action, WorldConfig, make_objects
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


def arm_speed(n_sessions: int) -> tuple[list[float], Counter]:
    """Wall seconds of each arm-mode action over random sessions, and their statuses."""
    outs = [o for _, _, o in sessions("arm", n_sessions, 10, 1, WorldConfig())]
    return [o.wall_s for o in outs], Counter(o.status.value for o in outs)


def kinematic_rate(n_sessions: int) -> tuple[float, float]:
    """Kinematic actions per second: (per wall second of execute calls, overall incl. resets)."""
    t0 = time.perf_counter()
    walls = [o.wall_s for _, _, o in sessions("kinematic", n_sessions, 10, 2, WorldConfig())]
    return len(walls) / sum(walls), len(walls) / (time.perf_counter() - t0)


def top_success(n_trials: int) -> tuple[int, int]:
    """(successes, reachable trials) of arm top placements from fresh 5-cube scenes."""
    from llmscaffold.symbolic import SceneGraph

    rng = np.random.default_rng(3)
    ok = trials = 0
    with World() as world:
        for t in range(n_trials):
            state = world.reset(5000 + t)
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


def agreement(n_sessions: int, objects: str) -> tuple[int, int, list[str]]:
    """(identical relations, compared, examples of disagreement): kinematic vs arm outcomes.

    States come from random kinematic sessions; each (state, action) is replayed from a
    fresh rebuild of the state in both modes, with the same seed.
    """
    from llmscaffold.symbolic import relations

    config = WorldConfig(objects=make_objects(objects.split(",")))
    same = total = 0
    bad: list[str] = []
    for state, action, _ in sessions("kinematic", n_sessions, 10, 4, config):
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


def symbolic_agreement(n_sessions: int, objects: str) -> tuple[int, int]:
    """(identical relations, compared): the symbolic effect model vs kinematic physics."""
    from llmscaffold.symbolic import EffectModel, relations

    config = WorldConfig(objects=make_objects(objects.split(",")))
    model = EffectModel()
    same = total = 0
    for state, action, out in sessions("kinematic", n_sessions, 10, 5, config):
        pred = model.predict(state, action)
        total += 1
        same += int(pred.status == out.status
                    and relations(pred.state_after) == relations(out.state_after))
    return same, total


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer trials (a smoke run)")
    args = ap.parse_args()
    k = 0.2 if args.quick else 1.0

    c0 = time.process_time()
    times, statuses = arm_speed(max(1, int(6 * k)))
    cpu = (time.process_time() - c0) / len(times)
    med = statistics.median(times)
    print(f"arm-mode wall s per action (median of {len(times)}): {med:.3f} s  floor <= 0.15 s  "
          f"authors' implementation {AUTHORS_S[0]}-{AUTHORS_S[1]} s: "
          f"{AUTHORS_S[0] / med:.1f}x-{AUTHORS_S[1] / med:.1f}x faster  "
          f"(mean CPU s per action {cpu:.3f}; wall exceeds CPU when the cores are shared)")
    print("   arm-mode statuses of those actions:", dict(sorted(statuses.items())))
    rate, overall = kinematic_rate(max(2, int(30 * k)))
    print(f"kinematic-mode actions per s: {rate:.0f}  floor >= 100  "
          f"({overall:.0f}/s counting a world reset every 10 actions)")
    ok, trials = top_success(max(5, int(100 * k)))
    print(f"arm-mode top placements onto reachable targets: {ok}/{trials} = "
          f"{100 * ok / max(trials, 1):.1f}%  floor >= 99%")
    for objects in ("cube,cube,cube,cube,cube", "cube,cube,cube,cube,sphere"):
        same, total, bad = agreement(max(1, int(10 * k)), objects)
        print(f"kinematic vs arm identical relations ({objects}): {same}/{total} = "
              f"{100 * same / max(total, 1):.1f}%  floor >= 98%")
        for line in bad:
            print("   differs:", line)
    for objects in ("cube,cube,cube,cube,cube", "cube,cube,cube,cube,sphere"):
        same, total = symbolic_agreement(max(2, int(30 * k)), objects)
        print(f"symbolic effect model vs kinematic physics, identical relations ({objects}): "
              f"{same}/{total} = {100 * same / max(total, 1):.1f}%  (no floor; extra)")


if __name__ == "__main__":
    main()
