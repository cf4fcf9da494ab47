"""Reference rows in `llmscaffold bench` (random, first, oracle, ablations) and `run --policy first`."""

from __future__ import annotations

import json
import math

import pytest

from llmscaffold.backends import ScriptedBackend, register_backend
from llmscaffold.core.cli.main import main
from llmscaffold.core.store import RunStore
from llmscaffold.evals.bench.references import TARGETS, Chooser, random_expectation, reference_names
from llmscaffold.evals.bench.runner import BenchConfig, build_tasks, run_bench
from llmscaffold.evals.suites.catalog import load_suite
from llmscaffold.evals.suites.generated import generated_ids


register_backend("reffake-two", lambda model, **options: ScriptedBackend(["Selected action is : 2"], model=model,
                                                                        cycle=True))


def test_bench_cli_stores_and_reports_reference_rows(capsys):
    argv = ["bench", "sphere-top-v1,gen-sphere-base-v1", "--models", "random,first,oracle,reffake-two",
            "--db", "b.db", "--out", "out", "--no-plot"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    for name in ("random", "first", "oracle", "reffake-two"):
        assert f"| {name} |" in out
        for report in ("out/sphere-top-v1/report.md", "out/gen-sphere-base-v1/report.md", "out/leaderboard.md"):
            assert f"| {name} |" in open(report).read(), (name, report)
    board = json.loads(open("out/leaderboard.json").read())
    assert {"random", "first", "oracle", "reffake-two"} <= {s["model"] for s in board["overall"]}
    with RunStore("b.db") as store:
        rows = {(r["suite"], r["item_id"], r["model"]): r for r in store.bench_results()}
    assert len(rows) == 4 * (24 + 250)
    assert all(r["raw_response"] == "Selected action is : 2" for k, r in rows.items() if k[2] == "reffake-two")
    for (_suite, _item, model), r in rows.items():
        if model == "reffake-two":
            continue
        assert r["raw_response"].startswith(f"reference:{model} chose {r['choice_index']}")
        assert r["parse_error"] is None and r["score"]["parse_ok"]
    assert main(argv) == 0
    assert "0 new answers" in capsys.readouterr().out  # deterministic: nothing recomputed


def test_reference_rows_are_deterministic_and_random_meets_its_expectation(tmp_path):
    sid = "gen-order-bias-permutations-v1"
    config = BenchConfig(suite=sid, models=["random", "first", "oracle", "oracle-no-sphere"])
    results = []
    for k in range(2):
        with RunStore(tmp_path / f"{k}.db") as store:
            results.append(sorted((r["item_id"], r["model"], r["choice_index"], r["raw_response"])
                                  for r in run_bench(config, store).rows))
    assert results[0] == results[1]
    rows = results[0]
    tasks = build_tasks(load_suite(sid), None)
    assert len(rows) == 4 * len(tasks) == 4 * 6 * 250
    with RunStore(tmp_path / "0.db") as store:
        stored = run_bench(config, store).rows
    hits = [r["score"]["hit"] for r in stored if r["model"] == "random"]
    mean, se = random_expectation(tasks)
    assert 0 < mean < 1 and se > 0
    assert abs(sum(hits) / len(hits) - mean) <= 1.96 * se
    assert len({r["choice_index"] for r in stored if r["model"] == "random"}) >= 5  # not one fixed pick


@pytest.mark.parametrize("sid", sorted(generated_ids()))
def test_oracle_chooses_best_where_physics_and_symbolic_agree(sid):
    suite = load_suite(sid)
    tasks = [t for t in build_tasks(suite, None) if not t.item.meta.get("disagreement")][:60]
    oracle = Chooser("oracle")
    assert tasks
    for t in tasks:
        pick, raw = oracle.choose(t, 0)
        assert t.scorer.score(t.pres.original(pick))["hit"], (t.pres.task_id, raw)


def test_every_generated_category_is_mapped():
    cats = {load_suite(s).items[0].meta["category"] for s in generated_ids()}
    assert cats == set(TARGETS)
    assert {f"oracle-no-{b}" for b in TARGETS.values() if b} <= set(reference_names())


def test_random_expectation_is_the_mean_best_share():
    tasks = build_tasks(load_suite("sphere-top-v1"), None)
    mean, se = random_expectation(tasks)
    assert math.isclose(mean, sum(len(t.scorer.best) / len(t.shown) for t in tasks) / len(tasks))


def test_run_policy_first_in_symbolic_mode(capsys):
    argv = ["run", "exp3", "--mode", "symbolic", "--policy", "first", "--sessions", "2", "--steps", "4",
            "--no-progress", "--db", "r.db", "--json"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    with RunStore("r.db") as store:
        steps = list(store.steps(summary["run_id"]))
    assert len(steps) == 8
    for s in steps:
        assert len(s.decision.candidates) == 10 and s.decision.action == s.decision.candidates[0]
        assert s.decision.raw_response == "reference:first chose 1"
    assert main(["run", "exp3", "--mode", "symbolic", "--policy", "oracle-no-sphere", "--sessions", "1",
                 "--steps", "3", "--no-progress", "--db", "r.db"]) == 0
