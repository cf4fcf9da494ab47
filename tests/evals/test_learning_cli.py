"""`llmscaffold learn`: the report it writes, its reusable test set, and one line with exit 2 on bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytest.importorskip("sklearn")

from llmscaffold.core import RunStore, get_preset, make_config, run_experiment  # noqa: E402
from llmscaffold.core.cli.main import main  # noqa: E402


@pytest.fixture(scope="module")
def db(tmp_path_factory):
    """A random and an oracle exp3 run (symbolic) of 4 sessions x 10 steps."""
    path = tmp_path_factory.mktemp("learncli") / "runs.db"
    with RunStore(path) as store:
        for policy in ("random", "oracle"):
            run_experiment(make_config(get_preset("exp3").config, policy=policy, sessions=4, mode="symbolic"),
                           store, workers=1)
    return path


def _learn(db, *extra: str) -> int:
    return main(["learn", "--db", str(db), "--seeds", "1", "--per-cell", "4", *extra])


def test_writes_report_figure_and_reusable_test_set(db, tmp_path, capsys):
    assert _learn(db, "--sizes", "20,40", "--out", "a") == 0
    printed = capsys.readouterr().out
    assert "symbolic ceiling: whole effect 1.000" in printed and "random" in printed and "oracle" in printed
    for name in ("learn.md", "learn.html", "results.json", "testset.jsonl", "figures/learning_curves.png"):
        assert (tmp_path / "a" / name).is_file(), name
    first = json.loads((tmp_path / "a" / "results.json").read_text())
    assert first["sizes"] == [20, 40] and [r["label"] for r in first["runs"]] == ["random", "oracle"]
    assert "What exploration taught" in (tmp_path / "a" / "learn.md").read_text()
    with RunStore(db) as store:  # the scores are stored too, keyed by run, test set, N and seed
        rows = [r for r in store.learn_results() if r["n"] in (20, 40)]
        runs = {r.run_id for r in store.runs()}
    assert {(r["run_id"], r["n"], r["seed"]) for r in rows} == {(run, n, 0) for run in runs for n in (20, 40)}
    (key,) = {r["test_hash"] for r in rows}
    assert f"(test set {key})" in printed
    # the written test set, read back with --test, gives the same scores
    assert _learn(db, "--sizes", "20,40", "--out", "b", "--test", "a/testset.jsonl", "--json", "--quiet") == 0
    again = json.loads((tmp_path / "b" / "results.json").read_text())
    assert again["test_rows"] == first["test_rows"]
    assert [r["learner"] for r in again["runs"]] == [r["learner"] for r in first["runs"]]
    # --json: results.json, all of it, and every table of learn.md as it shows them; nothing on stderr
    out, err = capsys.readouterr()
    doc = json.loads(out)
    assert err == "" and doc == {**doc, **again}
    md = (tmp_path / "b" / "learn.md").read_text()
    assert len(doc["tables"]) == md.count("\n|---") >= 4
    for row in (row for t in doc["tables"] for row in t["rows"]):
        assert "| " + " | ".join(row) + " |" in md, row
    every = next(t for t in doc["tables"] if t["section"] == "Every target at the largest N")
    metric = every["headers"][1]
    assert every["rows"][-1][:2] == ["symbolic model (ceiling)", f"{doc['ceiling'][metric]:.3f}"]


def test_a_test_set_made_of_training_rows_is_refused(db, tmp_path, capsys):
    with RunStore(db) as store:
        run_id = store.runs()[0].run_id
    assert main(["export", "--db", str(db), "--run", run_id, "--out", "train.jsonl"]) == 0
    capsys.readouterr()
    assert _learn(db, "--sizes", "20", "--runs", run_id, "--test", "train.jsonl", "--out", "c") == 2
    err = capsys.readouterr().err.strip()
    assert "every test item also appears in a training run" in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("args, words", [
    (["--sizes", "5000"], "N must be equal across runs"),
    (["--sizes", "ten"], "whole numbers"),
    (["--sizes", "0"], "positive"),
    (["--seeds", "0"], "--seeds"),
    (["--runs", "nope"], "nope"),
    (["--runs", ","], "--runs is empty"),
    (["--test", "missing.jsonl"], "missing.jsonl"),
])
def test_bad_input_one_line_exit_2(db, capsys, args, words):
    assert _learn(db, *args, "--out", "x") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err and err.startswith("llmscaffold learn: error:")


def test_missing_store_exit_2(capsys):
    assert main(["learn", "--db", "none.db", "--out", "x"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_help_does_not_import_scikit_learn():
    code = ("import sys; from llmscaffold.core.cli.main import build_parser; build_parser().format_help();"
            "print([m for m in ('sklearn', 'matplotlib') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
