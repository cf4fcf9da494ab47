"""bench --choice score, saycan/<model> and feasible through the CLI, with a real store and report."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from llmscaffold.backends import LoopbackServer
from llmscaffold.backends.loopback import positions
from llmscaffold.core.cli.main import main
from llmscaffold.core.store import RunStore
from llmscaffold.evals.bench.distribution import order_shift, row_metrics


def _content(messages):
    return positions({"1": 0.5, "2": 0.3, "3": 0.1}, {"\n": 1.0})


def _rows(db: str) -> list[dict]:
    with RunStore(db) as store:
        return store.bench_results()


def test_bench_score_saycan_and_feasible_rows_beside_generate(tmp_path):
    db, out = str(tmp_path / "b.db"), str(tmp_path / "out")
    with LoopbackServer(reply="Selected action is : 2", logprobs=_content) as server:
        argv = ["bench", "sphere-top-v1", "--models", "openai/loop,saycan/openai/loop,feasible,first", "--choice",
                "generate,score", "--api-base", server.url, "--db", db, "--out", out, "--no-plot"]
        assert main(argv) == 0
        asked = len(server.requests)
        rows = _rows(db)
        key = "openai/loop"  # the server's address is no part of a model key
        # a reference chooser gets its one row, not a score row
        assert {r["model"] for r in rows} == {key, f"{key} [score]", f"saycan/{key}", "feasible", "first"}
        n = len([r for r in rows if r["model"] == key])
        # one generate and one score call per item; saycan reuses the score answers from the cache
        assert asked == 2 * n and sum(bool(r.get("logprobs")) for r in server.requests) == n
        by = {m: [r for r in rows if r["model"] == m] for m in {r["model"] for r in rows}}
        for model in (f"{key} [score]", f"saycan/{key}", "feasible"):
            assert len(by[model]) == n
            for r in by[model]:
                d = r["score"]["distribution"]
                assert sum(d["dist"]) == pytest.approx(1.0) and sorted(d["dist_original"]) == sorted(d["dist"])
                assert r["choice_index"] == d["chosen"] and r["score"]["parse_ok"]
        for r in by[f"{key} [score]"]:  # the argmax of 0.5/0.3/0.1: candidate 1 as shown
            assert r["choice_index"] == 1 and r["score"]["distribution"]["mass"] == pytest.approx(0.9)
        for r in by[f"saycan/{key}"]:
            feas = r["score"]["distribution"]["feasibility"]
            assert feas[r["choice_index"] - 1] == 1.0 or set(feas) == {0.01}
        for r in by["feasible"]:
            d = r["score"]["distribution"]
            assert r["score"]["distribution"]["feasibility"][r["choice_index"] - 1] == 1.0 or set(d["feasibility"]) == {0.01}
        report = Path(out, "report.md").read_text()
        assert "## Choice distributions" in report and f"{key} [score]" in report and "feasible" in report
        # a re-run asks nothing and records nothing new
        assert main(argv) == 0
        assert len(server.requests) == asked and len(_rows(db)) == len(rows)


def test_bench_score_refused_in_one_line_without_logprobs(tmp_path, capsys):
    db = str(tmp_path / "b.db")
    with LoopbackServer(reply="Selected action is : 2") as server:
        code = main(["bench", "sphere-top-v1", "--models", "openai/loop", "--choice", "score", "--api-base",
                     server.url, "--db", db, "--out", str(tmp_path / "o"), "--no-plot"])
    captured = capsys.readouterr()
    assert code == 2 and "no logprobs" in captured.out + captured.err and "Traceback" not in captured.err
    assert _rows(db) == []


def test_bench_choice_is_checked(tmp_path, capsys):
    code = main(["bench", "sphere-top-v1", "--models", "scripted", "--choice", "sampled", "--db",
                 str(tmp_path / "b.db")])
    assert code == 2 and "choices" in capsys.readouterr().err


def test_distribution_metrics():
    score = {"best": [2], "distribution": {"dist_original": [0.2, 0.5, 0.3], "entropy": 1.0}}
    m = row_metrics(score)
    assert m["expected_hit"] == pytest.approx(0.5)
    assert m["brier"] == pytest.approx((0.04 + 0.25 + 0.09) / 3)
    rows = [{"item_id": f"a#p{j}", "sample_index": 0, "score": {"item_id": "a", "distribution": {"dist_original": d}}}
            for j, d in enumerate(([1.0, 0.0], [0.0, 1.0], [1.0, 0.0]))]
    assert order_shift(rows) == {"a": pytest.approx(2 / 3)}  # pairs: 1, 0, 1


@pytest.mark.slow
@pytest.mark.local_model
def test_bench_score_embedded_model_cached_rerun(tmp_path):
    db, out = str(tmp_path / "b.db"), str(tmp_path / "out")
    argv = ["bench", "sphere-top-v1", "--models", "local/smollm2,saycan/local/smollm2", "--choice", "score",
            "--db", db, "--out", out, "--no-plot"]
    assert main(argv) == 0
    rows = _rows(db)
    assert {r["model"] for r in rows} == {"local/smollm2 [score]", "saycan/local/smollm2"}
    assert all(0 < r["score"]["distribution"]["mass"] <= 1 + 1e-9 for r in rows)
    assert main(argv) == 0
    assert len(_rows(db)) == len(rows)
    summary = json.loads(Path(out, "summary.json").read_text())
    assert {s["model"] for s in summary["summary"]} >= {"local/smollm2 [score]", "saycan/local/smollm2"}
    assert "## Choice distributions" in Path(out, "report.md").read_text()


def test_order_shift_separates_a_position_follower_from_feasibility(tmp_path):
    """A 'model' that always favours the first numbers shown moves its mass when the order rotates;
    feasibility reads content, so its distribution over the item's own candidates stays put."""
    from llmscaffold.evals.bench.distribution import summarize

    db, out = str(tmp_path / "b.db"), str(tmp_path / "out")
    with LoopbackServer(reply="1", logprobs=_content) as server:
        argv = ["bench", "gen-order-bias-permutations-v1", "--items", "3", "--models", "openai/loop,feasible",
                "--choice", "score", "--api-base", server.url, "--db", db, "--out", out, "--no-plot"]
        assert main(argv) == 0
        key = "openai/loop [score]"
    rows = _rows(db)
    by = {s["model"]: s for s in summarize(rows, include_disagreements=True)}
    assert by[key]["order_shift"][0] > 0.3 and by["feasible"]["order_shift"][0] == pytest.approx(0.0)
    assert by[key]["n"] == 18  # 3 items x 6 presentations
    assert "order shift" in Path(out, "report.md").read_text()


def test_scored_rows_refuse_ray_workers():
    from llmscaffold.core.base.types import UserError
    from llmscaffold.evals.bench.runner import BenchConfig
    from llmscaffold.evals.bench.score_mode import check_scored

    check_scored(BenchConfig(suite="sphere-top-v1", models=["m"]), executor=object())  # generate: fine
    for models, choices in ((["m"], ["score"]), (["saycan/m"], ["generate"]), (["feasible"], ["generate"])):
        with pytest.raises(UserError, match="--executor local"):
            check_scored(BenchConfig(suite="sphere-top-v1", models=models, choices=choices), executor=object())
    with pytest.raises(UserError, match="saycan/local/smollm2"):
        check_scored(BenchConfig(suite="sphere-top-v1", models=["saycan/"]), executor=None)
