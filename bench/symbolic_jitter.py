"""How much of the effect model's disagreement with physics the release jitter decides, per shape.

Run: python bench/symbolic_jitter.py [--quick] [--json PATH] [--shapes lying_cylinder,plank]
[--n 300] [--seeds 3] [--draws 8] [--cases 6].

The sessions, actions and physics runs are bench/symbolic.py's per-shape agreement runs (same
seeds, same random actions, the world's own jitter; its agreement() with draws). Besides that
run, every action is also executed `--draws` times more in kinematic physics from a fresh
rebuild of the same state, each with its own release jitter (World.execute's seed). Printed per
shape, medians [min – max] over seeds (info rows, no floors):
- agreement: as bench/symbolic.py's strict one (the prediction against the session's physics);
- jitter ceiling: the mean share of an action's runs (the session's and the draws) that its most
  frequent outcome takes, the best any predictor can agree with when it does not know the
  jitter (the symbolic model is one); an estimate from few runs, which reads high (the largest
  of a few sampled shares);
- expected agreement: the mean share of the runs that the prediction's outcome takes;
- stable agreement: bench/symbolic.py's gated figure at this many draws (the share predicted of
  the actions whose session run and draws all end alike);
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

from gate import Gate
from symbolic import SHAPE_CONFIGS, agreement


def run(shape: str, n: int, seed: int, draws: int, keep: int = 4) -> dict:
    """One seed of bench/symbolic.py's kinematic agreement for the shape, with jitter draws per action."""
    r = agreement("kinematic", n, seed, ((f"3 cubes + 2 {shape}", SHAPE_CONFIGS[shape]),), draws=draws, keep=keep)
    total = r["total"]
    return {"agree": r["agree"] / total, "ceiling": r["ceiling"] / total, "expected": r["expected"] / total,
            "stable": r["stable_agree"] / max(1, r["stable"]), "total": total, "kinds": r["jitter_kinds"],
            "examples": r["model_errors"]}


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
        gate.figure(f"jitter_ceiling_{shape}", "jitter ceiling: the best a jitter-blind prediction agrees (the "
                    f"session run and {draws} draws per action)", [r["ceiling"] for r in per_seed], "seeds", fmt=".1%")
        gate.figure(f"expected_agreement_{shape}", "expected agreement of the prediction over the runs",
                    [r["expected"] for r in per_seed], "seeds", fmt=".1%")
        gate.figure(f"stable_agreement_{shape}", "agreement on the jitter-stable actions (the session run and every "
                    "draw end alike; bench/symbolic.py's gated figure at its --draws)", [r["stable"] for r in per_seed],
                    "seeds", fmt=".1%")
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
