"""The fair protocol: every run trains on its first N transitions (N equal across runs), all are
tested on one shared held-out set, several training seeds per point, the symbolic model as ceiling."""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

from llmscaffold.core.base.types import ObjectSpec, UserError

from .data import RunData, load_runs, read_rows, world_key
from llmscaffold.symbolic.learned.features import true_effect
from llmscaffold.symbolic.learned.model import EffectLearner, Majority, SymbolicCeiling, all_right, score
from .testset import TestSet, cells_of, generate

DEFAULT_SIZES = (50, 100, 200, 400)


@dataclass
class Options:
    """What `llmscaffold learn` was asked for."""

    run_ids: list[str] | None = None
    sizes: list[int] | None = None
    """Training sizes N; None: DEFAULT_SIZES up to the smallest run."""
    seeds: int = 5
    test: str | None = None
    """An exported .jsonl/.parquet file to test on instead of the generated set."""
    test_seed: int = 0
    test_mode: str | None = None
    """symbolic or kinematic labels for the generated set; None: symbolic if every run is."""
    per_cell: int = 30


@dataclass
class Curve:
    """One run's learning curve: per size, one score dict per training seed."""

    run_id: str
    label: str
    available: int
    """Transitions the run holds."""
    learner: dict[int, list[dict[str, float]]] = field(default_factory=dict)
    tall: dict[int, list[dict[str, float]]] = field(default_factory=dict)
    """The learner's scores on the test items whose tower is at least tallest - 1 high."""
    majority: dict[int, list[dict[str, float]]] = field(default_factory=dict)
    fit_s: dict[int, list[float]] = field(default_factory=dict)
    by_height: dict[int, float] = field(default_factory=dict)
    """Whole-effect accuracy per tower height before, at the largest size (median over seeds)."""
    p_vs_majority: float | None = None
    """Exact McNemar p of learner vs majority on whole-effect correctness (largest size, seed 0)."""


@dataclass
class LearnResult:
    """Everything the report shows."""

    curves: list[Curve]
    sizes: list[int]
    seeds: int
    test: TestSet
    ceiling: dict[str, float]
    ceiling_tall: dict[str, float]
    ceiling_by_height: dict[int, float]
    tall_from: int
    notes: list[str] = field(default_factory=list)


def median(values: Sequence[float]) -> float:
    """The median (nan for none)."""
    return statistics.median(values) if values else float("nan")


def select_runs(store: Any, run_ids: list[str] | None) -> tuple[list[str], list[str]]:
    """(run ids to compare, notes): the given ones (one world), or every run of the latest run's world."""
    notes: list[str] = []
    if run_ids:
        infos = [store.run(r) for r in run_ids]
        keys = {world_key(i.config) for i in infos}
        if len(keys) > 1:
            raise UserError("--runs mix runs of different worlds (objects, positions or displacement); "
                            "compare runs of one world at a time")
        return run_ids, notes
    infos = [r for r in store.runs() if r.n_steps]
    if not infos:
        raise UserError("the store has no run with steps; record some with `llmscaffold run`")
    key = world_key(infos[-1].config)
    chosen = [i.run_id for i in infos if world_key(i.config) == key]
    if len(chosen) < len(infos):
        notes.append(f"{len(infos) - len(chosen)} run(s) of other worlds left out (give --runs to choose)")
    return chosen, notes


def _sizes(requested: list[int] | None, runs: list[RunData]) -> list[int]:
    smallest = min(r.n for r in runs)
    if smallest == 0:
        empty = next(r for r in runs if r.n == 0)
        raise UserError(f"run {empty.run_id} has no transitions to learn from")
    if requested is None:
        sizes = [n for n in DEFAULT_SIZES if n <= smallest] or [smallest]
        return sizes
    over = [n for n in requested if n > smallest]
    if over:
        short = min(runs, key=lambda r: r.n)
        raise UserError(f"--sizes {max(over)} is more than run {short.run_id} holds ({short.n} transitions); "
                        f"N must be equal across runs: give sizes up to {smallest}")
    return sorted(set(requested))


def _test_set(opts: Options, runs: list[RunData]) -> TestSet:
    if opts.test:
        ts = read_rows(opts.test)
        return TestSet(ts, cells_of(ts), source=f"file {opts.test}")
    config = runs[0].config
    objects = [ObjectSpec.model_validate(o) for o in config["objects"]]
    modes = {r.config.get("mode") for r in runs}
    mode = opts.test_mode or ("symbolic" if modes == {"symbolic"} else "kinematic")
    return generate(objects, tuple(config["positions"]), seed=opts.test_seed, per_cell=opts.per_cell, mode=mode,
                    object_order=config.get("object_order", "fixed"), displacement=float(config.get("displacement", 0.15)))


def _disjoint(test: TestSet, runs: list[RunData]) -> TestSet:
    """The test set without any (state, action) that a run holds (checked by state hash)."""
    seen = {t.key for r in runs for s in r.sessions for t in s}
    keep = [k for k, t in enumerate(test.transitions) if t.key not in seen]
    if not keep:
        raise UserError("every test item also appears in a training run; use another --test-seed or --test file")
    return TestSet([test.transitions[k] for k in keep], [test.cells[k] for k in keep],
                   [test.rows[k] for k in keep] if test.rows else [], test.source,
                   test.dropped + len(test.transitions) - len(keep))


def _mcnemar(a, b) -> float:
    from scipy.stats import binomtest

    only_a, only_b = int((a & ~b).sum()), int((b & ~a).sum())
    return 1.0 if only_a + only_b == 0 else float(binomtest(only_a, only_a + only_b, 0.5).pvalue)


def run_protocol(store: Any, opts: Options, progress: Callable[[int, int], None] | None = None) -> LearnResult:
    """Load the runs, build the shared test set, train and score every (run, size, seed).

    progress: told (fits done, fits in all) after each fit.
    """
    import numpy as np

    if opts.seeds < 1:
        raise UserError(f"--seeds must be at least 1, got {opts.seeds}")
    run_ids, notes = select_runs(store, opts.run_ids)
    runs = load_runs(store, run_ids)
    sizes = _sizes(opts.sizes, runs)
    test = _disjoint(_test_set(opts, runs), runs)
    if test.dropped:
        notes.append(f"{test.dropped} test item(s) dropped: the same (state, action) is in a training run")
    truth = [true_effect(t) for t in test.transitions]
    heights = np.array([c[0] for c in test.cells])
    tall_from = max(1, int(heights.max()) - 1)
    tall = heights >= tall_from
    ceiling_pred = SymbolicCeiling(float(runs[0].config.get("displacement", 0.15))).predict(test.transitions)
    ceiling_right = all_right(truth, ceiling_pred)
    curves, fits = [], 0
    for run in runs:
        curve = Curve(run.run_id, run.label, run.n)
        for n in sizes:
            for seed in range(opts.seeds):
                train = run.first(n, seed)
                t0 = time.perf_counter()
                learner = EffectLearner(seed=seed).fit(train)
                pred = learner.predict(test.transitions)
                curve.fit_s.setdefault(n, []).append(time.perf_counter() - t0)
                curve.learner.setdefault(n, []).append(score(truth, pred))
                curve.tall.setdefault(n, []).append(score(truth, pred, tall))
                maj = Majority().fit(train).predict(test.transitions)
                curve.majority.setdefault(n, []).append(score(truth, maj))
                if n == sizes[-1]:
                    right = all_right(truth, pred)
                    for h in sorted(set(heights.tolist())):
                        curve.by_height.setdefault(h, []).append(float(right[heights == h].mean()))
                    if seed == 0:
                        curve.p_vs_majority = _mcnemar(right, all_right(truth, maj))
                fits += 1
                if progress is not None:
                    progress(fits, len(runs) * len(sizes) * opts.seeds)
        curve.by_height = {h: median(v) for h, v in curve.by_height.items()}
        curves.append(curve)
    by_height = {int(h): float(ceiling_right[heights == h].mean()) for h in sorted(set(heights.tolist()))}
    return LearnResult(curves, sizes, opts.seeds, test, score(truth, ceiling_pred), score(truth, ceiling_pred, tall),
                       by_height, tall_from, notes)


def summary_rows(result: LearnResult, metric: str = "all") -> list[list[str]]:
    """One row per (run, size): median [min - max] over seeds of the learner, and the majority's median."""
    rows = []
    for c in result.curves:
        for n in result.sizes:
            vals = [s[metric] for s in c.learner[n]]
            tall = [s[metric] for s in c.tall[n]]
            maj = [s[metric] for s in c.majority[n]]
            rows.append([c.label, str(n), f"{median(vals):.3f} [{min(vals):.3f} – {max(vals):.3f}]",
                         f"{median(tall):.3f}", f"{median(maj):.3f}", f"{median(c.fit_s[n]):.2f}"])
    return rows


SUMMARY_HEAD = ["policy", "N", "learner: median [min – max]", "tall states", "majority", "train+test s"]


def stored_rows(result: LearnResult) -> list[dict[str, Any]]:
    """The result as the run store's learn results: one per (run, N, seed), keyed by the test set's hash."""
    from llmscaffold.symbolic.learned.model import LEARNER_ID

    from .testset import test_hash

    key, rows = test_hash(result.test), []
    for c in result.curves:
        for n in result.sizes:
            for seed, (learner, tall, maj, fit) in enumerate(zip(c.learner[n], c.tall[n], c.majority[n], c.fit_s[n])):
                rows.append(dict(run_id=c.run_id, test_hash=key, n=n, seed=seed, learner=LEARNER_ID,
                                 test_rows=len(result.test.transitions), test_source=result.test.source,
                                 scores={"learner": learner, "tall": tall, "majority": maj, "fit_s": fit,
                                         "label": c.label}))
    return rows
