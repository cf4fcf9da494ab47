"""The report compares every random run, 5 objects included, with its exact (or labelled Monte Carlo) curve at every step."""

from __future__ import annotations

from llmscaffold.core.config import make_config
from llmscaffold.core.presets import get_preset
from llmscaffold.core.runtime.experiment import run_experiment
from llmscaffold.core.store import RunStore
from llmscaffold.evals.report.build import ReportOptions, build_report

STEPS = 6


def test_five_cube_and_sphere_runs_are_compared_at_every_step(tmp_path):
    db = tmp_path / "r.db"
    with RunStore(db) as store:
        runs = [run_experiment(make_config(get_preset(p).config, policy="random", mode="symbolic", sessions=8,
                                           steps=STEPS, seed=1), store, progress=False) for p in ("exp2", "exp5")]
    res = build_report(db, tmp_path / "out", ReportOptions(run_ids=runs, snapshots=False, n_boot=200))
    cubes, sphere = res.faithfulness
    assert cubes.label == "exp2 random" and cubes.method == "exact" and cubes.method_label() == "exact"
    assert len(cubes.exact) == STEPS and cubes.exact_se == [0.0] * STEPS and len(cubes.step_p) == STEPS
    assert 0.0 < cubes.exact[-1] < 0.05  # five cubes in one column within 6 random steps: rare
    assert sphere.label == "exp5 random" and sphere.method == "monte carlo" and sphere.mc_sessions > 1000
    assert sphere.exact_se[-1] > 0 and all(s < 0.02 for s in sphere.exact_se)
    md = res.markdown.read_text()
    assert "skipped" not in md and "more than 4" not in md
    assert "Random baseline vs the exact computation" in md
    # one table per run with every step: empirical, exact (or Monte Carlo ± SE), p
    assert md.count(f"step {STEPS}") >= 2 and "Monte Carlo (" in md and " ± " in md
    assert "compared with a Monte Carlo" in md  # the note names the method and why
