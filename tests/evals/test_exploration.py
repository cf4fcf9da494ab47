"""`llmscaffold compare-exploration`: the runs, the figures, the stored learn results, re-runs, bad input."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("sklearn")

from llmscaffold.core import RunStore  # noqa: E402
from llmscaffold.core.cli.main import main  # noqa: E402

ARGS = ["compare-exploration", "--settings", "exp1", "--policies", "random,oracle", "--seeds", "2",
        "--sessions", "3", "--steps", "10", "--sizes", "10,30", "--learn-seeds", "1", "--per-cell", "4",
        "--db", "x.db", "--no-progress"]


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    """One comparison, run in its own folder: (folder, what it printed, its JSON)."""
    import contextlib
    import io
    import os

    where = tmp_path_factory.mktemp("explore")
    here = os.getcwd()
    os.chdir(where)
    try:
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            assert main([*ARGS, "--out", "a"]) == 0
    finally:
        os.chdir(here)
    return where, out.getvalue(), json.loads((where / "a" / "exploration.json").read_text())


def test_every_policy_and_seed_is_run_measured_and_learned_from(compared):
    where, printed, data = compared
    (setting,) = data["settings"]
    assert setting["setting"] == "exp1" and setting["tallest_possible"] == 4 and setting["sizes"] == [10, 30]
    runs = setting["runs"]
    assert sorted((r["policy"], r["seed"]) for r in runs) == [(p, s) for p in ("oracle", "random") for s in (0, 1)]
    assert all(r["steps"] == 30 and r["classes_per_100"] > 0 and r["graphs_per_100"] > 0 for r in runs)
    oracle = [r for r in runs if r["policy"] == "oracle"]
    assert all(r["tallest"] == 4 and r["reached_max"] == 1.0 for r in oracle)  # the upper bound reaches it
    acc = setting["accuracy"]
    assert all(len(acc[p][n]) == 2 and all(0 <= v <= 1 for v in acc[p][n]) for p in acc for n in ("10", "30"))
    for name in ("exploration.md", "exploration.html", "figures/exploration_exp1.png"):
        assert (where / "a" / name).is_file(), name
    assert "outcome classes / 100 steps" in printed and "N=30" in printed


def test_learn_results_are_stored_and_a_re_run_adds_neither_runs_nor_results(compared, monkeypatch, capsys):
    where, _, data = compared
    monkeypatch.chdir(where)
    with RunStore("x.db") as store:
        runs_before = [r.run_id for r in store.runs()]
        rows = store.learn_results()
    assert len(runs_before) == 4 and len(rows) == 4 * 2 * 1  # runs x sizes x training seeds
    assert {r["test_hash"] for r in rows} == {data["settings"][0]["test_hash"]}
    assert main([*ARGS, "--out", "b"]) == 0
    with RunStore("x.db") as store:
        assert [r.run_id for r in store.runs()] == runs_before and len(store.learn_results()) == len(rows)
    again = json.loads((where / "b" / "exploration.json").read_text())
    assert again["settings"][0]["accuracy"] == data["settings"][0]["accuracy"]
    # the report of the store gains the section
    assert main(["report", "--db", "x.db", "--out", "rep", "--no-snapshots", "--no-exact"]) == 0
    text = (where / "rep" / "report.md").read_text()
    assert "## What exploration taught" in text and "N = 30" in text


@pytest.mark.parametrize("extra, words", [
    (["--settings", "exp9"], "unknown setting 'exp9'"),
    (["--policies", "random,curious"], "unknown policy 'curious'"),
    (["--sizes", "500"], "more than a run's 30 steps"),
    (["--learn-seeds", "0"], "--learn-seeds must be at least 1"),
])
def test_bad_input_is_one_line_and_exit_2(extra, words, capsys):
    assert main([*ARGS, "--out", "c", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and len(err.splitlines()) == 1


def test_the_help_names_the_plans_defaults():
    from llmscaffold.core.cli.main import build_parser
    from llmscaffold.evals.exploration import DEFAULT_SETTINGS, POLICIES, SETTINGS

    sub = next(a for a in build_parser()._subparsers._group_actions if a.choices)
    text = " ".join(sub.choices["compare-exploration"].format_help().split())
    assert f"of {', '.join(SETTINGS)} (default: {','.join(DEFAULT_SETTINGS)})" in text
    assert f"(default: {','.join(POLICIES)})" in text
