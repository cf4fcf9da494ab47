"""Benchmark the symbolic layer: throughput, and agreement of the effect model with physics.

Run: python bench/symbolic.py [--quick] [--json PATH] [--floor NAME=VALUE] [--seeds 5] [--n 1000]
[--arm-n 500] [--arm-seeds 3] [--speed-n 20000] [--skip-physics] [--skip-shapes] [--shape-n 300]
[--shape-seeds 3] [--shape-arm-n 60] [--draws 6].

Figures, each the median and range over seeds (never the fastest chunk), with its floor:
- per new shape (cylinder upright and lying, cone, plank, tall box), random sessions of 3 cubes
  + 2 of the shape: the agreement with kinematic physics on the jitter-stable actions (floor 97%,
  median over seeds). Every action is also executed `--draws` (6) times more from a fresh
  rebuild of its state, each with its own release jitter (4-8 mm, physics.world.JITTER); it is
  jitter-stable when the session's run and all the re-runs end in the same outcome (relation
  triples and tower height), and the figure is the share of those whose prediction is that
  outcome (the sessions and actions are those drawn, no other filter). Beside it (info): the
  strict agreement over every action (the session's run against the prediction), the jitter
  ceiling (the mean share of an action's runs its most frequent outcome takes: the best a
  prediction blind to the jitter can score, an estimate that reads high with few runs) and the
  share of the actions that are jitter-decided (not stable); the agreement with arm physics
  (info, no re-runs); effect predictions for 5 objects of the new shapes mixed (one of each
  shape but the sphere), warm and cold (info: issue 12's speed floors are the cube/sphere mix's);
- effect predictions per second for 5 mixed objects (5 cubes, or 4 cubes + 1 sphere: the scenes
  whose speed issue 12 says must "stay"), warm >= 50,000/s and cold >= 25,000/s (issue 12's
  floors), side by side: warm is 10 candidate actions per scene, as a session step or an
  affordance label asks (the scene's analysis is cached and reused), every field of the
  prediction read (state, moved, fell, tower height, noop); cold is a fresh scene for every
  prediction;
- scene graphs from poses per second: relations and tower height of fresh states;
- agreement with physics (kinematic and arm): random 10-action sessions from random scenes,
  alternately 5 cubes and 4 cubes + 1 sphere, positions top/next/front uniform; an action
  agrees when the relations and the tower height of the physics' settled state equal the
  prediction's. Printed with the speed ratio of the effect model to that physics mode.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections import Counter

import numpy as np

from gate import Gate
from llmscaffold.core.base.types import Action, Pose, SceneState, WorldConfig, make_objects
from llmscaffold.symbolic import EffectModel, SceneGraph
from llmscaffold.symbolic import scene as _scene
from llmscaffold.symbolic.geometry import resting_pose

POSITIONS = ("top", "next", "front")
# Issue 12: "effect predictions stay at 50k/s or more for 5 mixed objects (warm) and 25k/s or more
# cold": the cube/sphere scenes below (65,847 warm and 27,743 cold measured on a quiet machine)
WARM_FLOOR = 50_000.0
COLD_FLOOR = 25_000.0
# Floor from the spread measured on the shared 2-core development machine (README, Benchmarks)
GRAPHS_FLOOR = 10_000.0
AGREEMENT_FLOORS = {"kinematic": 0.985, "arm": 0.975}  # medians over 5 and 3 seeds
CONFIGS = (("5 cubes", ["cube"] * 5), ("4 cubes + 1 sphere", ["cube"] * 4 + ["sphere"]))
# Issue 12: per new shape, random sessions of 3 cubes + 2 of the shape ("cylinder:lying": starting
# lying, rolling); floors on the kinematic median over seeds (arm is printed, not gated).
SHAPE_CONFIGS = {
    "cylinder": ["cube"] * 3 + ["cylinder"] * 2,
    "lying_cylinder": ["cube"] * 3 + ["cylinder:lying"] * 2,
    "cone": ["cube"] * 3 + ["cone"] * 2,
    "plank": ["cube"] * 3 + ["plank"] * 2,
    "tall_box": ["cube"] * 3 + ["tall_box"] * 2,
}
SHAPE_FLOOR = 0.97
MIXED = ["cube", "cylinder", "cone", "plank", "tall_box"]  # 5 objects of the new shapes mixed (speed: info)


def start_state(world, rests: list[list[str]], seed: int) -> SceneState:
    """The world reset at seed, each object in the rest its entry names ("cylinder:lying")."""
    state = world.reset(seed)
    if any(len(r) > 1 for r in rests):
        state = world.load(SceneState(objects=state.objects, poses=tuple(
            resting_pose(o, *p.position[:2], rest=r[1]) if len(r) > 1 else p
            for o, p, r in zip(state.objects, state.poses, rests))), seed=seed)
    return state


def random_action(rng: np.random.Generator, n: int) -> Action:
    """Uniform source, uniform other target, uniform position."""
    src = int(rng.integers(n))
    tgt = int(rng.choice([i for i in range(n) if i != src]))
    return Action(source=src, target=tgt, position=POSITIONS[int(rng.integers(3))])


def mixed_states(rng: np.random.Generator, count: int) -> list[SceneState]:
    """Scenes of the 5 MIXED objects (the physics' spawn poses), after random symbolic sessions."""
    from llmscaffold.physics.scene import spawn_poses  # numpy only: no simulator is started

    model = EffectModel()
    objects = make_objects(MIXED)
    out: list[SceneState] = []
    while len(out) < count:
        state = SceneState(objects=objects, poses=spawn_poses(rng, objects, 0.15))
        for _ in range(int(rng.integers(0, 8))):
            state = model.predict(state, random_action(rng, 5)).state_after
        out.append(state)
    return out


def random_states(rng: np.random.Generator, count: int, mixed: bool = False) -> list[SceneState]:
    """Scenes with towers, offsets and fallen objects: random symbolic sessions from spread starts
    (mixed: of the 5 MIXED objects)."""
    if mixed:
        return mixed_states(rng, count)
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


def _rate(items: list, work) -> float:
    """Items per second of work(items), wall time, whatever else shares the cores."""
    t0 = time.perf_counter()
    done = work(items)
    return done / (time.perf_counter() - t0)


def throughput(n: int, seed: int, mixed: bool = False) -> dict[str, float]:
    """Predictions (warm and cold) and scene graphs per second, one run (mixed: of MIXED objects)."""
    rng = np.random.default_rng(seed)
    scenes = random_states(rng, max(210, n // 10), mixed)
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
    out = {"graphs": _rate([fresh(s, rng) for s in scenes], graphs)}
    _scene._CACHE.clear()  # the first prediction on a scene reads it; the other 9 reuse that
    out["warm"] = _rate(list(zip(scenes, actions)), warm)
    _scene._CACHE.clear()
    out["cold"] = _rate(list(zip([fresh(s, rng) for s in scenes], actions)), cold)
    return out


def outcome_key(state: SceneState):
    """What agreement compares: the relation triples and the tower height (None for a state the
    symbolic reading refuses, e.g. an object off the table)."""
    try:
        graph = SceneGraph.from_state(state)
    except ValueError:
        return None
    return graph.relation_triples(), graph.tower_height()


def describe(state: SceneState) -> str:
    """Each object's index, shape, position and (when turned) orientation, for printed examples."""
    def turned(q) -> str:
        return "" if abs(abs(q[3]) - 1.0) < 1e-4 else " q(" + ",".join(f"{c:.3f}" for c in q) + ")"

    return " ".join(f"{i}:{o.shape}({p.position[0]:.3f},{p.position[1]:.3f},{p.position[2]:.3f}{turned(p.orientation)})"
                    for i, (o, p) in enumerate(zip(state.objects, state.poses)))


def jitter_draws(probe, state: SceneState, action: Action, mode: str, seeds) -> Counter:
    """The outcomes of the action executed from the state as a fresh rebuild holds it (World.put_back
    on the reused probe world: one client; it loads unless a move is bit for bit the same) once per
    seed, each with that seed's release jitter."""
    outs: Counter = Counter()
    for s in seeds:
        probe.put_back(state)
        outs[outcome_key(probe.execute(action, mode, seed=s).state_after)] += 1
    return outs


def agreement(mode: str, n: int, seed: int, configs=CONFIGS, draws: int = 0, keep: int = 8) -> dict:
    """Compare physics outcomes with predictions over n random actions (sessions alternate configs).

    draws > 0: each action is also executed `draws` times from a fresh rebuild of its state with
    its own release jitter (the sessions, actions and their physics are the same as with none).
    An action is jitter-stable when the session's outcome and every draw's are one and the same;
    the result then also counts the stable actions ("stable") and those predicted ("stable_agree"),
    the summed share of the action's runs (the session's and the draws) that the most frequent
    outcome takes ("ceiling": the best a jitter-blind prediction agrees, per action), the summed
    share of the runs the prediction takes ("expected"), and the disagreements by what the draws say
    ("jitter_kinds", examples of model errors in "model_errors").
    """
    from llmscaffold.physics import World

    rng = np.random.default_rng(seed)
    model = EffectModel()
    agree, total, phys_s, sym_s = 0, 0, 0.0, 0.0
    stable = stable_agree = 0
    ceiling = expected = 0.0
    kinds: Counter = Counter()
    jitter_kinds: Counter = Counter()
    examples: list[str] = []
    model_errors: list[str] = []
    session = 0
    probe = World(WorldConfig(objects=make_objects([w.split(":")[0] for w in configs[0][1]]))) if draws else None
    try:
        while total < n:
            name, shapes = configs[session % len(configs)]
            rests = [w.split(":") for w in shapes]  # "cylinder:lying": that shape, starting in that rest
            with World(WorldConfig(objects=make_objects([r[0] for r in rests]))) as world:
                state = start_state(world, rests, seed * 10_000 + session)
                for _ in range(10):
                    if total >= n:
                        break
                    action = random_action(rng, 5)
                    t0 = time.perf_counter()
                    pred = model.predict(state, action)
                    sym_s += time.perf_counter() - t0
                    predicted = (tuple((("on", "next", "front")[c], s, o) for c, s, o in pred.rels), pred.tower_height)
                    outs = (jitter_draws(probe, state, action, mode, (seed * 1_000_003 + total * 101 + k
                                                                      for k in range(draws)))
                            if probe is not None else None)
                    t0 = time.perf_counter()
                    out = world.execute(action, mode)
                    phys_s += time.perf_counter() - t0
                    total += 1
                    got = outcome_key(out.state_after)
                    same = got == predicted
                    agree += same
                    if outs is not None:
                        runs = outs + Counter([got])
                        ceiling += runs.most_common(1)[0][1] / (draws + 1)
                        expected += runs[predicted] / (draws + 1)
                        if len(runs) == 1:
                            stable += 1
                            stable_agree += same
                        if same:
                            pass
                        elif got not in outs:
                            jitter_kinds["the session's outcome is none of the draws'"] += 1
                        elif len(outs) > 1:
                            jitter_kinds["jitter-decided, prediction among the draws" if outs[predicted]
                                         else "jitter-decided, prediction in no draw"] += 1
                        else:
                            jitter_kinds["every draw the same, prediction differs (a model error)"] += 1
                            if len(model_errors) < keep:
                                model_errors.append(f"{action} on {describe(state)}: physics {got} vs predicted "
                                                    f"{predicted}")
                    if got is None:  # the physics left a state we refuse (e.g. off the table)
                        kinds[f"physics state refused ({out.status.value})"] += 1
                        if len(examples) < keep:
                            examples.append(f"{name} {action}: {describe(out.state_after)}")
                        break
                    if not same:
                        kinds[f"physics {out.status.value}, predicted {pred.status.value}"
                              f"{', fell' if out.fell else ''}"] += 1
                        if len(examples) < keep:
                            examples.append(f"{name} {action}: physics {got[0]} h{got[1]}"
                                            f" vs predicted {pred.relations()} h{pred.tower_height}")
                    state = out.state_after
            session += 1
    finally:
        if probe is not None:
            probe.close()
    return {"agree": agree, "total": total, "phys_s": phys_s / total, "sym_s": sym_s / total,
            "kinds": kinds, "examples": examples, "stable": stable, "stable_agree": stable_agree,
            "ceiling": ceiling, "expected": expected, "jitter_kinds": jitter_kinds, "model_errors": model_errors}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(parser, "fewer predictions, actions and seeds (seconds)")
    parser.add_argument("--n", type=int, default=None, help="actions compared in kinematic mode per seed (1000)")
    parser.add_argument("--arm-n", type=int, default=None, help="actions compared in arm mode per seed (500)")
    parser.add_argument("--speed-n", type=int, default=None, help="predictions timed per seed (20000)")
    parser.add_argument("--seeds", type=int, default=None, help="seeds of the throughput and kinematic runs (5)")
    parser.add_argument("--arm-seeds", type=int, default=None, help="seeds of the arm runs (3)")
    parser.add_argument("--skip-physics", action="store_true", help="throughput only")
    parser.add_argument("--modes", default="kinematic,arm", help="physics modes to compare")
    parser.add_argument("--skip-shapes", action="store_true", help="no per-shape agreement (issue 12's new shapes)")
    parser.add_argument("--shape-n", type=int, default=None, help="kinematic actions per new shape and seed (300)")
    parser.add_argument("--shape-seeds", type=int, default=None, help="kinematic seeds per new shape (3)")
    parser.add_argument("--shape-arm-n", type=int, default=None, help="arm actions per new shape and seed, 2 seeds (60)")
    parser.add_argument("--draws", type=int, default=6, help="fresh-jitter re-runs per kinematic action of a new "
                        "shape, to tell the jitter-stable actions (6)")
    args = parser.parse_args(argv)
    q = args.quick
    n = args.n or (150 if q else 1000)
    arm_n = args.arm_n or (30 if q else 500)
    speed_n = args.speed_n or (3000 if q else 20000)
    seeds = args.seeds or (2 if q else 5)
    arm_seeds = args.arm_seeds or (1 if q else 3)
    if min(n, arm_n, speed_n, seeds, arm_seeds) < 1:
        parser.error("--n, --arm-n, --speed-n, --seeds and --arm-seeds must be positive")
    if args.draws < 1:
        parser.error("--draws must be positive (the jitter-stable actions need at least one re-run)")
    gate = Gate("symbolic", args)
    runs = [throughput(speed_n, seed) for seed in range(seeds)]
    # cold and warm side by side: warm reuses the scene analysis for the 10 actions of a step
    rows = (("predictions_warm_per_s", "effect predictions, warm, 5 mixed objects (cubes / 4 cubes + sphere; "
             "10 actions per scene, all fields read)", "warm", WARM_FLOOR, "predictions/s"),
            ("predictions_cold_per_s", "effect predictions, cold, 5 mixed objects (cubes / 4 cubes + sphere; "
             "a new scene each time)", "cold", COLD_FLOOR, "predictions/s"),
            ("graphs_per_s", "scene graphs from poses (relations and tower height)", "graphs", GRAPHS_FLOOR, "graphs/s"))
    for name, label, key, floor, unit in rows:
        gate.figure(name, label, [r[key] for r in runs], "seeds", floor=floor, fmt=",.0f", unit=unit)
    mixed = [throughput(speed_n, seed, mixed=True) for seed in range(seeds)]
    for key in ("warm", "cold"):  # info: issue 12's floors are the cube/sphere rows above
        gate.figure(f"predictions_mixed_{key}_per_s", f"info: effect predictions, {key}, 5 new-shape objects mixed "
                    f"({', '.join(MIXED)})", [r[key] for r in mixed], "seeds", floor=None, fmt=",.0f",
                    unit="predictions/s")
    if not args.skip_physics:
        for mode in [m.strip() for m in args.modes.split(",") if m.strip()]:
            per_seed = [agreement(mode, n if mode == "kinematic" else arm_n, seed)
                        for seed in range(7, 7 + (seeds if mode == "kinematic" else arm_seeds))]
            phys = statistics.median(r["phys_s"] for r in per_seed)
            sym = statistics.median(r["sym_s"] for r in per_seed)
            gate.figure(f"agreement_{mode}", f"agreement of the effect model with {mode} physics "
                        f"({per_seed[0]['total']} random actions per seed)",
                        [r["agree"] / r["total"] for r in per_seed], "seeds", floor=AGREEMENT_FLOORS[mode], fmt=".1%")
            gate.note(f"speed: physics {phys * 1e3:.1f} ms/action, effect model {sym * 1e6:.1f} us/action, "
                      f"{phys / sym:,.0f}x faster (medians over seeds)")
            kinds: Counter = Counter()
            for r in per_seed:
                kinds.update(r["kinds"])
            for kind, count in kinds.most_common():
                gate.note(f"disagreement: {kind}: {count}")
            for line in per_seed[0]["examples"][:4]:
                gate.note(f"e.g. {line}")
        if not args.skip_shapes:
            shape_agreement(gate, args, q)
    return gate.finish()


def shape_agreement(gate: Gate, args, quick: bool) -> None:
    """Per new shape: agreement with kinematic physics on the jitter-stable actions (gated, median
    over seeds), beside it the strict agreement, the jitter ceiling and the share of jitter-decided
    actions (info); agreement with arm physics (info)."""
    n = args.shape_n or (60 if quick else 300)
    seeds = args.shape_seeds or (2 if quick else 3)
    arm_n = args.shape_arm_n or (15 if quick else 60)
    draws = args.draws
    for shape, shapes in SHAPE_CONFIGS.items():
        cfg = ((f"3 cubes + 2 {shape}", shapes),)
        what = f"3 cubes + 2 {shape.replace('_', ' ')}s"
        if "kinematic" in args.modes:
            per_seed = [agreement("kinematic", n, seed, cfg, draws=draws) for seed in range(7, 7 + seeds)]
            total = per_seed[0]["total"]
            gate.figure(f"agreement_kinematic_{shape}", f"agreement with kinematic physics on the jitter-stable "
                        f"actions (the session run and {draws} fresh-jitter re-runs end alike), {what} ({total} random "
                        "actions per seed)", [r["stable_agree"] / max(1, r["stable"]) for r in per_seed], "seeds",
                        floor=SHAPE_FLOOR, fmt=".1%")
            gate.figure(f"agreement_kinematic_all_{shape}", "info: strict agreement, every action (the session run)",
                        [r["agree"] / r["total"] for r in per_seed], "seeds", fmt=".1%")
            gate.figure(f"jitter_ceiling_{shape}", f"info: jitter ceiling: the mean share of the {draws + 1} runs "
                        "of an action that its most frequent outcome takes", [r["ceiling"] / r["total"]
                                                                             for r in per_seed], "seeds", fmt=".1%")
            gate.figure(f"jitter_decided_{shape}", "info: share of the actions that are jitter-decided (not stable)",
                        [1 - r["stable"] / r["total"] for r in per_seed], "seeds", fmt=".1%")
            kinds: Counter = Counter()
            for r in per_seed:
                kinds.update(r["jitter_kinds"])
            for kind, count in kinds.most_common():
                gate.note(f"disagreement: {kind}: {count}")
        if "arm" in args.modes:
            per_seed = [agreement("arm", arm_n, seed, cfg) for seed in range(7, 9)]
            gate.figure(f"agreement_arm_{shape}", f"agreement with arm physics, {what} ({per_seed[0]['total']} "
                        "random actions per seed)", [r["agree"] / r["total"] for r in per_seed], "seeds", fmt=".1%")
            kinds = Counter()
            for r in per_seed:
                kinds.update(r["kinds"])
            for kind, count in kinds.most_common(3):
                gate.note(f"disagreement: {kind}: {count}")


if __name__ == "__main__":
    sys.exit(main())
