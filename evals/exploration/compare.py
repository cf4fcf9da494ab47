"""compare-exploration: run every policy at one budget, then measure towers, coverage, cost and what the data teaches.

Runs are recorded in the store and resumed by a re-run (run_experiment(resume=True) continues the
latest run of the same config), learn results are stored keyed by run, test-set hash and N, and
the report is written from what the store holds.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from .metrics import RunFigures, run_figures
from .plan import Planned

DEFAULT_SIZES = (50, 100, 200)
"""Training sizes N of the learning curves (each at most sessions x steps)."""


@dataclass
class SettingResult:
    """One setting's runs, their figures and their learning curves."""

    setting: str
    objects: str
    positions: list[str]
    tallest_possible: int
    figures: list[RunFigures]
    learn: Any
    """evals.learning.protocol.LearnResult over the setting's runs."""
    wall_s: dict[str, float] = field(default_factory=dict)
    """Wall seconds of each policy's runs (all seeds), as run now (0 for runs already in the store)."""


def run_all(planned: list[Planned], store: Any, progress: bool, say: Callable[[str], None]) -> dict[str, float]:
    """Run (or resume) every planned run; return the wall seconds per (setting, policy) key 'setting/policy'."""
    from llmscaffold.core.runtime.experiment import run_experiment

    wall: dict[str, float] = {}
    for k, p in enumerate(planned, 1):
        t0 = time.perf_counter()
        say(f"[{k}/{len(planned)}] {p.setting} {p.policy} seed {p.seed}")
        run_experiment(p.config, store, resume=True, progress=progress)
        key = f"{p.setting}/{p.policy}"
        wall[key] = wall.get(key, 0.0) + time.perf_counter() - t0
    return wall


def run_ids(planned: list[Planned], store: Any) -> dict[tuple[str, str, int], str]:
    """(setting, policy, seed) -> the latest recorded run of that config."""
    out = {}
    for p in planned:
        info = store.latest_run(p.config)
        if info is None:
            from llmscaffold.core.base.types import UserError

            raise UserError(f"no recorded run of {p.setting} {p.policy} seed {p.seed}; run the comparison again")
        out[(p.setting, p.policy, p.seed)] = info.run_id
    return out


def compare(planned: list[Planned], db: str | Path, sizes: tuple[int, ...] = DEFAULT_SIZES, learn_seeds: int = 3,
            per_cell: int = 30, progress: bool = True, say: Callable[[str], None] = lambda _: None) -> list[SettingResult]:
    """Run the plan, then per setting: figures per run and the learning protocol over its runs (stored)."""
    from llmscaffold.core.base.types import UserError
    from llmscaffold.core.store import RunStore
    from llmscaffold.evals.learning.protocol import Options, run_protocol, stored_rows
    from llmscaffold.symbolic import tallest_possible

    budget = min(p.config.sessions * p.config.steps for p in planned)
    if max(sizes) > budget:
        raise UserError(f"--sizes {max(sizes)} is more than a run's {budget} steps (sessions x steps); "
                        f"give sizes up to {budget}")
    out = []
    with RunStore(db) as store:
        wall = run_all(planned, store, progress, say)
        ids = run_ids(planned, store)
        for setting in dict.fromkeys(p.setting for p in planned):
            mine = [p for p in planned if p.setting == setting]
            cfg = mine[0].config
            possible = int(tallest_possible(cfg.objects))
            figures = [run_figures(store, ids[(p.setting, p.policy, p.seed)], possible) for p in mine]
            say(f"{setting}: learning curves ({len(mine)} runs x {len(sizes)} sizes x {learn_seeds} seeds)")
            # test_mode symbolic: the runs' own mode decides otherwise, and a comparison tests all on one set
            opts = Options(run_ids=[ids[(p.setting, p.policy, p.seed)] for p in mine], sizes=list(sizes),
                           seeds=learn_seeds, per_cell=per_cell,
                           test_mode="symbolic" if cfg.mode == "symbolic" else "kinematic")
            learn = run_protocol(store, opts)
            store.add_learn_results(stored_rows(learn))
            out.append(SettingResult(setting, cfg.objects_text(), list(cfg.positions), possible, figures, learn,
                                     {k.split("/", 1)[1]: v for k, v in wall.items() if k.startswith(f"{setting}/")}))
    return out


def accuracy(result: SettingResult, policy: str, n: int, metric: str = "all") -> list[float]:
    """The learner's held-out scores at N for the policy's runs: one per (run seed, training seed)."""
    by_run = {f.run_id: f.policy for f in result.figures}
    return [s[metric] for c in result.learn.curves if by_run.get(c.run_id) == policy for s in c.learner.get(n, [])]


def run_medians(result: SettingResult, policy: str, n: int, metric: str = "all") -> list[float]:
    """One value per run of the policy: the median over training seeds of its score at N."""
    import statistics

    by_run = {f.run_id: f.policy for f in result.figures}
    return [statistics.median(s[metric] for s in c.learner[n]) for c in result.learn.curves
            if by_run.get(c.run_id) == policy and n in c.learner]
