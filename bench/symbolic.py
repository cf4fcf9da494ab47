"""Benchmark the symbolic layer: throughput, and agreement of the effect model with physics.

Run: python bench/symbolic.py [--n 1000] [--arm-n 1000] [--speed-n 20000] [--skip-physics].

Prints each figure with its floor:
- effect predictions per second (floor 50,000): 10 candidate actions per scene, as a session
  step or an affordance label asks, every field of the prediction read (state, moved, fell,
  tower height, noop); also the cold figure (a fresh scene for every prediction);
- scene graphs from poses per second (floor 10,000): relations and tower height of fresh states;
  each rate is timed in 7 chunks and printed for the fastest chunk (the code's own speed, as
  timeit's min of repeats) and overall (what it got while other work shared the cores);
- agreement with physics (floors 99% kinematic, 98% arm): random 10-action sessions from random
  scenes, alternately 5 cubes and 4 cubes + 1 sphere, positions top/next/front uniform; an
  action agrees when the relations and the tower height of the physics' settled state equal
  the prediction's. Printed with the speed ratio of the effect model to that physics mode.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np

from llmscaffold.core.types import Action, Pose, SceneState, WorldConfig, make_objects
from llmscaffold.symbolic import EffectModel, SceneGraph
from llmscaffold.symbolic import scene as _scene

POSITIONS = ("top", "next", "front")
CONFIGS = (("5 cubes", ["cube"] * 5), ("4 cubes + 1 sphere", ["cube"] * 4 + ["sphere"]))


def random_action(rng: np.random.Generator, n: int) -> Action:
    """Uniform source, uniform other target, uniform position."""
    src = int(rng.integers(n))
    tgt = int(rng.choice([i for i in range(n) if i != src]))
    return Action(source=src, target=tgt, position=POSITIONS[int(rng.integers(3))])


def random_states(rng: np.random.Generator, count: int) -> list[SceneState]:
    """Scenes with towers, offsets and fallen objects: random symbolic sessions from spread starts."""
    model = EffectModel()
    out: list[SceneState] = []
    while len(out) < count:
        shapes = CONFIGS[len(out) % 2][1]
        objects = make_objects(shapes)
        while True:
            xy = np.column_stack([rng.uniform(0.5, 1.0, 5), rng.uniform(-0.5, 0.5, 5)])
            d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
            if (d + np.eye(5)).min() > 0.08:
                break
        state = SceneState(objects=objects, poses=tuple(Pose(position=(float(x), float(y), 0.425)) for x, y in xy))
        for _ in range(int(rng.integers(0, 8))):
            state = model.predict(state, random_action(rng, 5)).state_after
        out.append(state)
    return out


def fresh(state: SceneState, rng: np.random.Generator) -> SceneState:
    """The same scene rebuilt from poses with sub-mm noise (a new object, as physics returns)."""
    noise = rng.normal(0.0, 2e-4, (len(state.poses), 3))
    return SceneState(objects=state.objects, poses=tuple(
        Pose(position=tuple(float(c) for c in np.add(p.position, e)), orientation=p.orientation)  # type: ignore[arg-type]
        for p, e in zip(state.poses, noise)))


def _timed(chunks: list, work) -> tuple[float, float]:
    """(items per second overall, items per second in the fastest chunk). Other engineers' jobs
    share the 2 cores: the fastest chunk (timeit's 'min of repeats') shows the code's own speed,
    the overall figure what it got under the contention of the moment."""
    total_items, total_s, best = 0, 0.0, 0.0
    for chunk in chunks:
        t0 = time.perf_counter()
        items = work(chunk)
        dt = time.perf_counter() - t0
        total_items += items
        total_s += dt
        best = max(best, items / dt)
    return total_items / total_s, best


def _split(items: list, k: int = 7) -> list[list]:
    size = max(1, len(items) // k)
    return [items[i:i + size] for i in range(0, len(items), size)]


def throughput(n: int, seed: int) -> dict[str, tuple[float, float]]:
    """Predictions and scene graphs per second (overall, fastest chunk)."""
    rng = np.random.default_rng(seed)
    scenes = random_states(rng, max(210, n // 10))
    actions = [[random_action(rng, 5) for _ in range(10)] for _ in scenes]
    model = EffectModel()

    def graphs(chunk):
        for s in chunk:
            g = SceneGraph.from_state(s)
            g.relations()
            g.tower_height()
        return len(chunk)

    def warm(chunk):
        for s, acts in chunk:
            for a in acts:
                p = model.predict(s, a)
                p.tower_height, p.noop, p.moved, p.fell  # noqa: B018 - read every field
        return 10 * len(chunk)

    def cold(chunk):
        for s, acts in chunk:
            p = model.predict(s, acts[0])
            p.tower_height, p.noop  # noqa: B018
        return len(chunk)

    _scene._CACHE.clear()
    out = {"graphs": _timed(_split([fresh(s, rng) for s in scenes]), graphs)}
    _scene._CACHE.clear()  # the first prediction on a scene reads it; the other 9 reuse that
    out["warm"] = _timed(_split(list(zip(scenes, actions))), warm)
    _scene._CACHE.clear()
    out["cold"] = _timed(_split(list(zip([fresh(s, rng) for s in scenes], actions))), cold)
    return out


def agreement(mode: str, n: int, seed: int) -> dict:
    """Compare physics outcomes with predictions over n random actions."""
    from llmscaffold.physics import World

    rng = np.random.default_rng(seed)
    model = EffectModel()
    agree, total, phys_s, sym_s = 0, 0, 0.0, 0.0
    kinds: Counter = Counter()
    examples: list[str] = []
    session = 0
    while total < n:
        name, shapes = CONFIGS[session % 2]
        with World(WorldConfig(objects=make_objects(shapes))) as world:
            state = world.reset(seed * 10_000 + session)
            for _ in range(10):
                if total >= n:
                    break
                action = random_action(rng, 5)
                t0 = time.perf_counter()
                pred = model.predict(state, action)
                sym_s += time.perf_counter() - t0
                t0 = time.perf_counter()
                out = world.execute(action, mode)
                phys_s += time.perf_counter() - t0
                total += 1
                try:
                    graph = SceneGraph.from_state(out.state_after)
                except ValueError as exc:  # the physics left a state we refuse (e.g. off the table)
                    kinds[f"physics state refused ({out.status.value})"] += 1
                    if len(examples) < 8:
                        examples.append(f"{name} {action}: {exc}")
                    break
                same = graph.relation_triples() == tuple((("on", "next", "front")[c], s, o) for c, s, o in pred.rels)
                same = same and graph.tower_height() == pred.tower_height
                if same:
                    agree += 1
                else:
                    kinds[f"physics {out.status.value}, predicted {pred.status.value}"
                          f"{', fell' if out.fell else ''}"] += 1
                    if len(examples) < 8:
                        examples.append(f"{name} {action}: physics {graph.relation_triples()} h{graph.tower_height()}"
                                        f" vs predicted {pred.relations()} h{pred.tower_height}")
                state = out.state_after
        session += 1
    return {"agree": agree, "total": total, "phys_s": phys_s / total, "sym_s": sym_s / total,
            "kinds": kinds, "examples": examples}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1000, help="actions compared in kinematic mode")
    parser.add_argument("--arm-n", type=int, default=None, help="actions compared in arm mode (default --n)")
    parser.add_argument("--speed-n", type=int, default=20000, help="predictions timed")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--skip-physics", action="store_true", help="throughput only")
    parser.add_argument("--modes", default="kinematic,arm", help="physics modes to compare")
    args = parser.parse_args()
    if args.n < 1 or args.speed_n < 1:
        parser.error("--n and --speed-n must be positive")

    print("symbolic benchmark (2-core machine shared with other work: figures as measured)")
    t = throughput(args.speed_n, args.seed)
    rows = (("effect predictions/s (10 actions per scene, all fields read)", "warm", 50_000),
            ("effect predictions/s (cold: a new scene each time)", "cold", None),
            ("scene graphs from poses/s", "graphs", 10_000))
    for label, key, floor in rows:
        overall, best = t[key]
        tail = (f"   floor {floor:,}   ratio to floor {best / floor:.2f} (fastest chunk), "
                f"{overall / floor:.2f} (overall)") if floor else ""
        print(f"{label}: {best:,.0f} in the fastest of 7 chunks, {overall:,.0f} overall{tail}")
    if args.skip_physics:
        return
    floors = {"kinematic": 0.99, "arm": 0.98}
    for mode in [m.strip() for m in args.modes.split(",") if m.strip()]:
        n = args.n if mode == "kinematic" or args.arm_n is None else args.arm_n
        r = agreement(mode, n, args.seed)
        rate = r["agree"] / r["total"]
        print(f"agreement with physics ({mode}): {r['agree']}/{r['total']} = {rate:.1%}   floor {floors[mode]:.0%}   "
              f"{'PASS' if rate >= floors[mode] else 'BELOW FLOOR'}")
        print(f"  speed: physics {r['phys_s'] * 1e3:.1f} ms/action, effect model {r['sym_s'] * 1e6:.1f} us/action, "
              f"ratio {r['phys_s'] / r['sym_s']:,.0f}x")
        for kind, count in r["kinds"].most_common():
            print(f"  disagreement: {kind}: {count}")
        for line in r["examples"]:
            print(f"  e.g. {line}")


if __name__ == "__main__":
    main()
