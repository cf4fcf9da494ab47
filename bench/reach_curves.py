"""Benchmark: the random baseline's reach curve to step 10 for every preset, its seconds and its check.

For each preset, on the initial scenes of its first sessions (seed 0, as `llmscaffold run PRESET
--policy random` spawns them), the curve P(tallest possible tower by step t), t = 1..10, is
computed cold (no cache) by evals/experiments/reach_curves.py: exact (the column chain) or, where that does
not apply, Monte Carlo with its standard error. Prints per preset the seconds per scene (floor:
<= 10 s) and the method, and checks the curve against a real random run of the preset in symbolic
mode (the session runner, the policy, the store): the share of its sessions with the tallest
tower by each step against the curve on the first scenes, by a binomial test (floor on the last
step: p >= 0.01). Presets that run the same task (objects, positions, weights) share one curve.

Usage: python bench/reach_curves.py [--quick] [--json PATH] [--floor NAME=VALUE] [--scenes 3]
       [--sessions 100] [--presets exp1,exp2,...]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

from gate import Gate  # noqa: E402

CURVE_FLOOR_S = 10.0
P_FLOOR = 0.01
STEPS = 10


def _config(preset: str, sessions: int):
    from llmscaffold.core.config import make_config
    from llmscaffold.core.presets import get_preset

    return make_config(get_preset(preset).config, policy="random", mode="symbolic", sessions=sessions,
                       steps=STEPS, seed=0)


def first_scenes(cfg, k: int):
    """The initial scenes of a run's first k sessions, spawned as the session runner spawns them."""
    from llmscaffold.core.runtime.stepping import default_world, session_seed

    out = []
    for i in range(k):
        world = default_world(cfg, None)
        try:
            out.append(world.reset(session_seed(cfg.seed, i)))
        finally:
            world.close()
    return out


def timed_curves(cfg, scenes):
    """(seconds per scene, curve per scene), each computed cold."""
    from llmscaffold.evals.experiments import reach_curves
    from llmscaffold.evals.experiments.faithful import sampler_for

    secs, curves = [], []
    for s in scenes:
        reach_curves._CACHE.clear()
        t0 = time.perf_counter()
        curves.append(reach_curves.reach_curve([s], sampler_for(cfg), STEPS, cfg.displacement))
        secs.append(time.perf_counter() - t0)
    return secs, curves


def random_run_check(cfg, folder: Path, scenes: int):
    """The faithfulness check of a real random run of cfg (symbolic mode), on its first scenes."""
    from llmscaffold.core.runtime.experiment import run_experiment
    from llmscaffold.core.store import RunStore
    from llmscaffold.evals.experiments.faithful import check_faithful, initial_states, sampler_for
    from llmscaffold.evals.experiments.metrics import compute_metrics
    from llmscaffold.symbolic import tallest_possible

    with RunStore(folder / f"{cfg.name}.db") as store:
        t0 = time.perf_counter()
        run_id = run_experiment(cfg, store, progress=False)
        wall = time.perf_counter() - t0
        m = compute_metrics(store.steps(run_id), run_id=run_id, label=cfg.name,
                            tallest_possible=tallest_possible(cfg.objects))
        res = check_faithful(m, initial_states(store, run_id), sampler_for(cfg), mode="symbolic",
                             displacement=cfg.displacement, exact_states=scenes)
    return res, wall


def main(argv: list[str] | None = None) -> int:
    from llmscaffold.core.presets import PRESETS

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    Gate.add_arguments(ap, "one scene per preset, 60-session random runs")
    ap.add_argument("--scenes", type=int, default=None, help="initial scenes per preset (default 3; quick 1)")
    ap.add_argument("--sessions", type=int, default=None,
                    help="sessions of each preset's real random run (default 100; quick 60; 0: none)")
    ap.add_argument("--presets", default=",".join(PRESETS), help="comma-separated presets")
    args = ap.parse_args(argv)
    k = args.scenes if args.scenes is not None else (1 if args.quick else 3)
    n_sessions = args.sessions if args.sessions is not None else (60 if args.quick else 100)
    names = [p.strip() for p in args.presets.split(",") if p.strip()]
    unknown = [p for p in names if p not in PRESETS]
    if unknown or k < 1 or n_sessions < 0:
        print(f"bad arguments: unknown presets {unknown} (known: {', '.join(PRESETS)}), or --scenes < 1, "
              "or --sessions < 0", file=sys.stderr)
        return 2
    gate = Gate("reach_curves", args)
    tasks: dict[tuple, tuple[str, list[float], list]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            cfg = _config(name, max(n_sessions, k))
            task = (tuple((o.shape, o.size, o.mass) for o in cfg.objects), tuple(cfg.positions),
                    tuple(sorted(cfg.weights().items())), cfg.displacement)
            shared = task in tasks
            if not shared:
                secs, curves = timed_curves(cfg, first_scenes(cfg, k))
                tasks[task] = (name, secs, curves)
            first, secs, curves = tasks[task]
            gate.figure(f"{name}_curve_s", f"{name} ({cfg.objects_text()}; {', '.join(cfg.positions)}): seconds for "
                        f"the random baseline's reach curve to step {STEPS}, one scene, cold"
                        + (f" (the task of {first}: its curves, shared)" if shared else ""),
                        secs, "scenes", floor=CURVE_FLOOR_S, op="<=", fmt=".2f", unit="s")
            for i, c in enumerate(curves):
                se = "" if c.method == "exact" else f" ± {max(c.se):.4f} (largest SE)"
                gate.note(f"scene {i}: {c.label()}{se}: " + ", ".join(f"{v:.4f}" for v in c.values)
                          + (f"  [{c.why}]" if c.why else ""))
            if n_sessions and not shared:
                res, wall = random_run_check(cfg, Path(tmp), k)
                gate.figure(f"{name}_random_run_p", f"{name}: real random run, {res.sessions} sessions (symbolic "
                            f"mode), share with the tallest tower by step {STEPS} against the {res.method_label()} "
                            f"curve on its first {k} scene(s), binomial p", [res.agreement.p_value], "runs",
                            floor=P_FLOOR, fmt=".3g")
                gate.note(f"empirical by step: {', '.join(f'{e:.3f}' for e in res.empirical)}; expected: "
                          f"{', '.join(f'{e:.3f}' for e in res.exact)}; smallest per-step p {min(res.step_p):.3g} "
                          f"({wall:.0f} s for the run)")
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
