"""`llmscaffold export`: (state, action, effect, next state) rows as JSONL and Parquet."""

import json

import pytest

from llmscaffold.core.base.types import SceneState
from llmscaffold.core.cli.main import main
from llmscaffold.core.config import ExperimentConfig
from llmscaffold.core.runtime.experiment import run_experiment
from llmscaffold.core.store import RunStore
from llmscaffold.core.store.export import export_run

CFG = ExperimentConfig(objects="3 cubes + 1 sphere", positions="top,next,front", policy="random",
                       mode="symbolic", sessions=2, steps=4, seed=3)


@pytest.fixture
def recorded():
    store = RunStore("e.db")
    run_id = run_experiment(CFG, store, progress=False)
    return store, run_id


def test_jsonl_rows_are_transitions(recorded):
    store, run_id = recorded
    assert export_run(store, run_id, "out.jsonl") == 8
    rows = [json.loads(line) for line in open("out.jsonl")]
    recs = list(store.steps(run_id))
    assert len(rows) == len(recs) == 8
    for row, rec in zip(rows, recs):
        assert (row["session_index"], row["step"]) == (rec.session_index, rec.step)
        assert SceneState.from_minimal(row["state"]) == rec.state_before
        assert SceneState.from_minimal(row["next_state"]) == rec.state_after
        assert row["action"]["source"] == rec.decision.action.source
        assert row["action"]["text"].startswith("Put the ")
        eff = row["effect"]
        assert eff["height_after"] == rec.height_after and eff["status"] == rec.status.value
        assert len(eff["delta"]) == 4
        displaced = {i for i, d in enumerate(eff["delta"]) if sum(c * c for c in d) ** 0.5 > 0.011}
        assert displaced <= set(eff["moved"]) == set(rec.moved)
        added = {(r["kind"], r["subject"], r["object"]) for r in eff["relations_added"]}
        after = {(r["kind"], r["subject"], r["object"]) for r in row["next_state"]["relations"]}
        before = {(r["kind"], r["subject"], r["object"]) for r in row["state"]["relations"]}
        assert added == after - before
    # consecutive rows of a session chain: next_state of one is the state of the next
    assert rows[0]["next_state"]["state_id"] == rows[1]["state"]["state_id"]


def test_parquet_has_the_same_rows(recorded):
    pq = pytest.importorskip("pyarrow.parquet")
    store, run_id = recorded
    export_run(store, run_id, "out.jsonl")
    assert export_run(store, run_id, "out.parquet") == 8
    table = pq.read_table("out.parquet")
    assert table.num_rows == 8 and set(table.column_names) >= {"state", "action", "effect", "next_state"}
    jsonl = [json.loads(line) for line in open("out.jsonl")]
    assert table.to_pylist() == jsonl


def test_export_cli_and_bad_input(recorded, capsys):
    store, run_id = recorded
    assert main(["export", "--db", "e.db", "--run", run_id, "--out", "x.parquet", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {"run_id": run_id, "rows": 8, "out": "x.parquet", "status": "done"}
    assert main(["export", "--db", "e.db", "--out", "latest.jsonl"]) == 0  # default: the latest run
    assert "wrote 8 rows" in capsys.readouterr().out
    for argv, match in [
        (["export", "--db", "e.db", "--run", run_id, "--out", "x.csv"], ".jsonl or .parquet"),
        (["export", "--db", "e.db", "--run", "nope", "--out", "x.jsonl"], "no run 'nope'"),
        (["export", "--db", "missing.db", "--out", "x.jsonl"], "does not exist"),
        (["export", "--db", "e.db", "--run", run_id, "--out", "no/dir/x.jsonl"], "does not exist"),
    ]:
        assert main(argv) == 2
        assert match in capsys.readouterr().err
    import os

    assert not os.path.exists("x.jsonl") and not os.path.exists("x.csv")
