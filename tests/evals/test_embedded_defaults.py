"""The embedded model at its defaults, as a new user meets it: `run` and `bench` from the CLI, and
the real prompt of every preset and variant."""

from __future__ import annotations

import pytest

from llmscaffold.core.cli.main import main
from llmscaffold.core.store import RunStore

pytestmark = [pytest.mark.slow, pytest.mark.local_model]


def test_run_exp1_one_session_at_default_settings(tmp_path, capsys):
    db = tmp_path / "runs.db"
    assert main(["run", "exp1", "--sessions", "1", "--db", str(db)]) == 0
    with RunStore(db) as store:
        (run,) = store.runs()
        steps = list(store.steps(run.run_id))
        calls = [c for _, _, c in store.model_calls(run.run_id)]
    assert run.config["model"] == "local/smollm2" and run.config["max_tokens"] == 512
    assert len(steps) == run.config["steps"] == 10
    assert calls and all(c.completion_tokens > 0 and c.error is None for c in calls)
    # constrained decoding: every step's answer parsed into an action
    assert all(s.decision.action is not None for s in steps)


def test_bench_sphere_top_at_default_settings(tmp_path, capsys):
    db, out = tmp_path / "bench.db", tmp_path / "report"
    assert main(["bench", "sphere-top-v1", "--models", "local/smollm2", "--db", str(db), "--out", str(out),
                 "--no-plot"]) == 0
    printed = capsys.readouterr().out
    assert "local/smollm2" in printed
    assert any(out.iterdir())


@pytest.mark.parametrize("variant", ["interesting", "novel", "tower"])
def test_every_preset_prompt_gets_a_parsed_answer(variant, tmp_path):
    from llmscaffold.core.config import make_config
    from llmscaffold.core.presets import PRESETS
    from llmscaffold.core.runtime.experiment import run_experiment

    for name, preset in PRESETS.items():
        # one step of each preset's real prompt; the model, budget and temperature stay the preset's
        config = make_config(preset.config, variant=variant, sessions=1, steps=1, mode="symbolic")
        with RunStore(tmp_path / f"{name}-{variant}.db") as store:
            run_id = run_experiment(config, store)
            (step,) = list(store.steps(run_id))
        assert step.decision.action is not None, (name, variant, step.decision)
