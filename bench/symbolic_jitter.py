"""How much of the effect model's disagreement with physics the release jitter decides, per shape.

Run: python bench/symbolic_jitter.py [--quick] [--json PATH] [--shapes lying_cylinder,plank]
[--n 300] [--seeds 3] [--draws 8] [--cases 6].

The sessions, actions and physics runs are bench/symbolic.py's per-shape agreement runs (same
seeds, same random actions, the world's own jitter). Besides that run, every action is also
executed `--draws` times more in kinematic physics from a fresh rebuild of the same state, each
with its own release jitter (World.execute's seed). Printed per shape, medians [min – max] over
seeds (info rows, no floors):
- agreement: as bench/symbolic.py's (the symbolic prediction against the session's physics);
- jitter ceiling: the mean share of the draws that the most frequent outcome takes, the best
  any predictor can agree with when it does not know the jitter (the symbolic model is one); an
  estimate from few draws, which reads high (the largest of a few sampled shares);
- expected agreement: the mean share of the draws that the prediction's outcome takes;
- the session's disagreements, split by what the draws say: the session's outcome is none of
  the draws' (the jitter spreads the outcomes wider than the draws sample: the cases looked at
  had velocities under 1 cm/s before the action, nothing carried over), "jitter-decided" (the
  draws end in more than one outcome;
  "prediction among them" when one of them is the predicted one) or "every draw the same" (the
  jitter does not decide it: a model error), and printed examples of the last.
An outcome is what the agreement compares: the relation triples and the tower height.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter

import numpy as np

from gate import Gate
from llmscaffold.core.types import SceneState, WorldConfig, make_objects
from llmscaffold.symbolic import EffectModel, SceneGraph
from symbolic import SHAPE_CONFIGS, random_action, start_state


def _key(state: SceneState):
    """What agreement compares (None for a state the symbolic reading refuses)."""
    try:
        graph = SceneGraph.from_state(state)
    except ValueError:
        return None
    return graph.relation_triples(), graph.tower_height()


def _describe(state: SceneState) -> str:
    return " ".join(f"{i}:{o.shape}({p.position[0]:.3f},{p.position[1]:.3f},{p.position[2]:.3f})"
                    for i, (o, p) in enumerate(zip(state.objects, state.poses)))


def run(shape: str, n: int, seed: int, draws: int, keep: int = 4) -> dict:
    """One seed of bench/symbolic.py's kinematic agreement for the shape, with jitter draws per action."""
    from llmscaffold.physics import World

    shapes = SHAPE_CONFIGS[shape]
    rests = [w.split(":") for w in shapes]
    objects = make_objects([r[0] for r in rests])
    rng = np.random.default_rng(seed)
    model = EffectModel()
    agree = total = 0
    ceiling = expected = 0.0
    kinds: Counter = Counter()
    examples: list[str] = []
    session = 0
    with World(WorldConfig(objects=objects)) as probe:
        while total < n:
            with World(WorldConfig(objects=objects)) as world:
                state = start_state(world, rests, seed * 10_000 + session)
                for _ in range(10):
                    if total >= n:
                        break
                    action = random_action(rng, 5)
                    pred = model.predict(state, action)
                    predicted = (tuple((("on", "next", "front")[c], s, o) for c, s, o in pred.rels), pred.tower_height)
                    outs: Counter = Counter()
                    for k in range(draws):
                        probe.load(state, seed=0)
                        outs[_key(probe.execute(action, "kinematic", seed=seed * 1_000_003 + total * 101 + k)
                                  .state_after)] += 1
                    out = world.execute(action, "kinematic")
                    got = _key(out.state_after)
                    total += 1
                    ceiling += outs.most_common(1)[0][1] / draws
                    expected += outs[predicted] / draws
                    if got == predicted:
                        agree += 1
                    elif got not in outs:
                        kinds["the session's outcome is none of the draws' (more outcomes than the draws sample)"] += 1
                    elif len(outs) > 1:
                        kinds["jitter-decided, prediction among the draws" if outs[predicted]
                              else "jitter-decided, prediction in no draw"] += 1
                    else:
                        kinds["every draw the same, prediction differs (a model error)"] += 1
                        if len(examples) < keep:
                            examples.append(f"{action} on {_describe(state)}: physics {got} vs predicted {predicted}")
                    if got is None:
                        break  # the physics left a state we refuse (as bench/symbolic.py)
                    state = out.state_after
            session += 1
    return {"agree": agree / total, "ceiling": ceiling / total, "expected": expected / total, "total": total,
            "kinds": kinds, "examples": examples}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(parser, "fewer actions, seeds and draws (a minute)")
    parser.add_argument("--shapes", default="lying_cylinder,plank",
                        help=f"which of bench/symbolic.py's shape configs ({', '.join(SHAPE_CONFIGS)})")
    parser.add_argument("--n", type=int, default=None, help="actions per seed (300, as bench/symbolic.py)")
    parser.add_argument("--seeds", type=int, default=None, help="seeds, from 7 as bench/symbolic.py (3)")
    parser.add_argument("--draws", type=int, default=None, help="jitter draws per action (8)")
    parser.add_argument("--cases", type=int, default=4, help="model-error examples printed per shape")
    args = parser.parse_args(argv)
    q = args.quick
    n, seeds, draws = args.n or (40 if q else 300), args.seeds or (1 if q else 3), args.draws or (4 if q else 8)
    shapes = [s.strip() for s in args.shapes.split(",") if s.strip()]
    bad = [s for s in shapes if s not in SHAPE_CONFIGS]
    if bad or min(n, seeds, draws) < 1:
        parser.error(f"--shapes takes {', '.join(SHAPE_CONFIGS)} (got {', '.join(bad) or 'none wrong'}); "
                     "--n, --seeds and --draws must be positive")
    gate = Gate("symbolic_jitter", args)
    for shape in shapes:
        per_seed = [run(shape, n, seed, draws, args.cases) for seed in range(7, 7 + seeds)]
        what = f"3 cubes + 2 {shape.replace('_', ' ')}s, {per_seed[0]['total']} actions per seed"
        gate.figure(f"agreement_{shape}", f"agreement with kinematic physics ({what})",
                    [r["agree"] for r in per_seed], "seeds", fmt=".1%")
        gate.figure(f"jitter_ceiling_{shape}", f"jitter ceiling: the best a jitter-blind prediction agrees ({draws} "
                    "draws per action)", [r["ceiling"] for r in per_seed], "seeds", fmt=".1%")
        gate.figure(f"expected_agreement_{shape}", "expected agreement of the prediction over the draws",
                    [r["expected"] for r in per_seed], "seeds", fmt=".1%")
        kinds: Counter = Counter()
        for r in per_seed:
            kinds.update(r["kinds"])
        for kind, count in kinds.most_common():
            gate.note(f"{shape}: disagreement: {kind}: {count}")
        for line in [e for r in per_seed for e in r["examples"]][:args.cases]:
            gate.note(f"{shape}: e.g. {line}")
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
