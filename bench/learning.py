"""Benchmark the effect-model learner: training time, what random and oracle data teach, the ceiling.

Run: python bench/learning.py [--quick] [--json PATH] [--floor NAME=VALUE]. Figures, each as the
median and range over training seeds (or test-set seeds), with its floor and the baseline it names:
- seconds to train on 200 transitions and predict the test set (one thread);
- seconds to train on 10,000 transitions and evaluate (the issue's floor: 60 s on this machine);
- the symbolic effect model's status and whole-effect accuracy on kinematic (PyBullet) labels,
  the ceiling a learner is compared with;
- whole-effect accuracy of learners trained on the first 200 transitions of exp3 random and
  oracle runs (kinematic), against the majority-class baseline, and the McNemar p against it.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from gate import Gate, measured
from llmscaffold.core import RunStore, get_preset, make_config, run_experiment
from llmscaffold.core.base.types import make_objects
from llmscaffold.evals.learning import EffectLearner, Majority, SymbolicCeiling, generate, load_runs, score
from llmscaffold.evals.learning.protocol import _mcnemar
from llmscaffold.symbolic.learned.features import true_effect
from llmscaffold.symbolic.learned.model import all_right

TRAIN_200_FLOOR_S = 10.0
TRAIN_10K_FLOOR_S = 60.0
CEILING_STATUS_FLOOR = 0.95
CEILING_ALL_FLOOR = 0.85
RANDOM_ALL_FLOOR = 0.5  # whole effect right from 200 random transitions (majority: ~0)
P_FLOOR = 1e-3


def record(store: RunStore, policy: str, sessions: int, mode: str, seed: int = 0) -> str:
    """An exp3 run of the policy; its id."""
    config = make_config(get_preset("exp3").config, policy=policy, sessions=sessions, mode=mode, seed=seed)
    return run_experiment(config, store, workers=1)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(ap, "3 seeds and 2,000 instead of 10,000 transitions for the large fit")
    args = ap.parse_args(argv)
    gate = Gate("learning", args)
    seeds = 3 if args.quick else 5
    large = 2000 if args.quick else 10_000
    with tempfile.TemporaryDirectory() as tmp:
        with RunStore(Path(tmp) / "runs.db") as store:
            t0 = time.perf_counter()
            ids = [record(store, p, 40, "kinematic") for p in ("random", "oracle")]
            big = record(store, "random", large // 10, "symbolic", seed=1)
            gate.note(f"recorded exp3 random + oracle (40 x 10 steps each, kinematic) and {large // 10:,} "
                      f"symbolic random sessions in {time.perf_counter() - t0:.0f} s")
            runs = {r.label: r for r in load_runs(store, ids)}
            (big_run,) = load_runs(store, [big])
        objects, positions = runs["random"].sessions[0][0].state.objects, ("top", "next", "front")
        test = generate(objects, positions, seed=0, per_cell=20, mode="kinematic")
        # the ceiling on a world with a sphere too: with 5 cubes nothing falls and every status is ok
        ceil_status, ceil_all, ceil_fell = [], [], []
        for s in range(3):
            for objs in (objects, make_objects(["cube"] * 4 + ["sphere"])):
                ts = test if (s == 0 and objs is objects) else generate(objs, positions, seed=s, per_cell=20,
                                                                         mode="kinematic")
                sc = score([true_effect(t) for t in ts.transitions], SymbolicCeiling().predict(ts.transitions))
                ceil_status.append(sc["status"])
                ceil_all.append(sc["all"])
                ceil_fell.append(sc["fell"])
        truth = [true_effect(t) for t in test.transitions]
        gate.note(f"test set: {len(test.transitions)} items, kinematic labels, stratified over heights 1-5 and "
                  "categories")
        fit_s, learned, majority, pvals, oracle = [], [], [], [], []
        for seed in range(seeds):
            train = runs["random"].first(200, seed)
            t0 = time.perf_counter()
            pred = EffectLearner(seed=seed).fit(train).predict(test.transitions)
            fit_s.append(time.perf_counter() - t0)
            maj = Majority().fit(train).predict(test.transitions)
            learned.append(score(truth, pred)["all"])
            majority.append(score(truth, maj)["all"])
            pvals.append(_mcnemar(all_right(truth, pred), all_right(truth, maj)))
            opred = EffectLearner(seed=seed).fit(runs["oracle"].first(200, seed)).predict(test.transitions)
            oracle.append(score(truth, opred)["all"])
        gate.figure("train_200_s", "train on 200 transitions and predict the test set, 1 thread", fit_s, "seeds",
                    floor=TRAIN_200_FLOOR_S, op="<=", fmt=".2f", unit="s")
        t0 = time.perf_counter()
        big_pred = EffectLearner(seed=0).fit(big_run.first(large, 0)).predict(test.transitions)
        big_s = time.perf_counter() - t0
        gate.figure("train_large_s", f"train on {large:,} transitions and evaluate, 1 thread", [big_s], "repeats",
                    floor=TRAIN_10K_FLOOR_S * large / 10_000, op="<=", fmt=".1f", unit="s")
        gate.note(f"whole effect right after {large:,} symbolic random transitions: {score(truth, big_pred)['all']:.3f}")
        over, on = "test sets", "on kinematic labels (3 test seeds x 5 cubes, 4 cubes + 1 sphere)"
        gate.figure("ceiling_status", f"symbolic model's status accuracy {on}", ceil_status, over,
                    floor=CEILING_STATUS_FLOOR, fmt=".3f")
        gate.figure("ceiling_fell", f"symbolic model's fell accuracy {on} (no floor)", ceil_fell, over, fmt=".3f")
        gate.figure("ceiling_all", f"symbolic model's whole-effect accuracy {on}", ceil_all, over,
                    floor=CEILING_ALL_FLOOR, fmt=".3f")
        gate.figure("random_all_n200", "whole effect right, learner on 200 random transitions", learned, "seeds",
                    floor=RANDOM_ALL_FLOOR, fmt=".3f",
                    baseline=measured("majority-class baseline on the same rows", majority))
        gate.figure("random_p_vs_majority", "exact McNemar p, learner vs majority (largest over seeds)",
                    [max(pvals)], "maxima", floor=P_FLOOR, op="<=", fmt=".2g")
        gate.figure("oracle_all_n200", "whole effect right, learner on 200 oracle transitions (no floor)", oracle,
                    "seeds", fmt=".3f", baseline=measured("the same learner on 200 random transitions", learned))
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
