"""The sphere's place in the object list: drawn per session, and mid-tower placements by place."""

from __future__ import annotations

from llmscaffold.core.base.types import Action
from llmscaffold.core.config import make_config
from llmscaffold.core.presets import get_preset
from llmscaffold.core.runtime.experiment import run_experiment
from llmscaffold.core.store import RunStore
from llmscaffold.evals.experiments.metrics import compute_metrics, sphere_list_position
from llmscaffold.evals.report.build import build_report, ReportOptions


def test_random_exp5_places_the_sphere_first_middle_last_as_one_in_five(tmp_path):
    config = make_config(get_preset("exp5").config, policy="random", mode="symbolic", sessions=400, steps=1)
    with RunStore(tmp_path / "r.db") as store:
        run_id = run_experiment(config, store, progress=False)
        m = compute_metrics(store.steps(run_id), run_id=run_id)
    counts = {pos: n for pos, (n, _, _) in m.sphere_order().items()}
    assert sum(counts.values()) == 400
    # binomial sd: sqrt(400 p (1 - p)) = 8 for p = 1/5 and 9.8 for 3/5; within 3.5 sd
    assert abs(counts["first"] - 80) < 28 and abs(counts["last"] - 80) < 28
    assert abs(counts["middle"] - 240) < 35


def test_fixed_order_keeps_the_sphere_last(tmp_path):
    config = make_config(get_preset("exp5").config, policy="random", mode="symbolic", sessions=5, steps=1,
                         object_order="fixed")
    with RunStore(tmp_path / "r.db") as store:
        m = compute_metrics(store.steps(run_experiment(config, store, progress=False)))
    assert m.sphere_order()["last"][0] == 5


def test_mid_tower_steps_counted_by_list_position_and_reported(tmp_path):
    # the scripted policy caps a 2-tower with the sphere while two cubes are left: mid-tower
    script = [Action(source=1, target=0, position="top"), Action(source=4, target=0, position="top")]
    config = make_config(get_preset("exp5").config, policy="scripted", mode="symbolic", sessions=1, steps=2,
                         object_order="fixed", policy_options={"actions": [a.model_dump() for a in script]})
    with RunStore(tmp_path / "r.db") as store:
        run_id = run_experiment(config, store, progress=False)
        steps = list(store.steps(run_id))
    assert sphere_list_position(steps[0].state_before) == "last"
    m = compute_metrics(steps)
    assert m.sphere_order()["last"] == (1, 1, 1)
    res = build_report(tmp_path / "r.db", tmp_path / "out", ReportOptions(exact=False, snapshots=False))
    md = res.markdown.read_text()
    assert "sphere listed first" in md and "1/1 sessions (1 steps)" in md
