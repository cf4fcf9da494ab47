"""`llmscaffold bench` in-process: report files, resume, bad input, listing and freezing."""

import json

import pytest

from llmscaffold.backends import BackendError, ScriptedBackend, register_backend
from llmscaffold.core.cli.main import main

BACKENDS: dict[str, ScriptedBackend] = {}


def _sphere_on_top(messages, params):
    for line in messages[-1]["content"].splitlines():
        if "sphere on top of" in line and " ) " in line:
            return "Selected action is : " + line.split(" )")[0]
    return "Selected action is : 1"


def _factory(reply):
    def make(model, **options):
        BACKENDS[model] = ScriptedBackend([reply], model=model, cycle=True)
        return BACKENDS[model]

    return make


register_backend("benchfake-smart", _factory(_sphere_on_top))
register_backend("benchfake-first", _factory("Selected action is : 1"))


def _broken(model, **options):
    raise BackendError(f"model {model!r}: BENCHFAKE_KEY is not set: export it", model=model)


register_backend("benchfake-broken", _broken)


def test_bench_writes_table_report_and_resumes(capsys):
    argv = ["bench", "sphere-top-v1", "--models", "benchfake-smart,benchfake-first",
            "--variants", "interesting,tower", "--db", "b.db", "--out", "out"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "| benchfake-smart | tower | 24 | 100% [100, 100] | 100% [100, 100] |" in out
    assert "Best model on sphere-top-v1: **benchfake-smart**" in out
    assert "96 new answers" in out
    summary = json.loads(open("out/summary.json").read())
    assert summary["best"] == {"model": "benchfake-smart", "variant": "interesting"}
    first = next(s for s in summary["summary"] if s["model"] == "benchfake-first")
    assert first["hit"][1] <= first["hit"][0] <= first["hit"][2] < 1
    for name in ("report.md", "summary.csv", "results.csv", "plot.png"):
        assert (__import__("pathlib").Path("out") / name).stat().st_size > 0
    assert len(open("out/results.csv").read().splitlines()) == 1 + 96
    assert main(argv + ["--no-plot"]) == 0
    assert "0 new answers, 96 already recorded" in capsys.readouterr().out


def test_unusable_model_fails_before_any_call(capsys):
    BACKENDS.clear()
    rc = main(["bench", "sphere-top-v1", "--models", "benchfake-first,benchfake-broken", "--db", "b.db"])
    err = capsys.readouterr().err
    assert rc == 2 and "benchfake-broken" in err and "BENCHFAKE_KEY" in err
    assert BACKENDS["benchfake-first"].calls == []


@pytest.mark.slow  # imports litellm
def test_unknown_litellm_model_fails_before_any_call(capsys):
    BACKENDS.clear()
    rc = main(["bench", "sphere-top-v1", "--models", "benchfake-first,gpt-4o", "--db", "b.db", "--out", "o"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "gpt-4o" in err and "OPENAI_API_KEY" in err and "Traceback" not in err
    assert BACKENDS["benchfake-first"].calls == []


def test_malformed_suite_names_file_and_line(tmp_path, capsys):
    bad = tmp_path / "broken.jsonl"
    good = (__import__("llmscaffold.evals.suites.catalog", fromlist=["curated_path"]).curated_path("sphere-top-v1")
            .read_text().splitlines()[0])
    bad.write_text(good + "\n{not json\n")
    BACKENDS.clear()
    rc = main(["bench", str(bad), "--models", "benchfake-first", "--db", "b.db"])
    assert rc == 2
    assert "broken.jsonl:2: not valid JSON" in capsys.readouterr().err
    assert not BACKENDS  # no model was even built


def test_order_bias_suite_reports_the_probe(capsys):
    assert main(["bench", "order-bias-v1", "--models", "benchfake-first", "--db", "b.db", "--out", "ob",
                 "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert "## Order bias" in out
    row = next(line for line in out.splitlines() if line.startswith("| benchfake-first | interesting | 0."))
    assert "| 1.00 (0.20) |" in row  # always picks #1, where chance is 1 in 5


def test_usage_errors_and_list(capsys):
    assert main(["bench", "--models", "benchfake-first"]) == 2
    assert "give a suite" in capsys.readouterr().err
    assert main(["bench", "sphere-top-v1"]) == 2
    assert "--models" in capsys.readouterr().err
    assert main(["bench", "sphere-top-v1", "--models", "benchfake-first", "--samples", "0"]) == 2
    assert "samples" in capsys.readouterr().err
    assert main(["bench", "--list"]) == 0
    listed = capsys.readouterr().out
    assert all(s in listed for s in ("sphere-top-v1", "sphere-base-v1", "tower-continue-v1", "order-bias-v1"))


def _record_run(db="r.db"):
    """A run of two sessions, three steps each, every step offering candidates; returns its id."""
    from llmscaffold.core.base.records import Decision, StepRecord
    from llmscaffold.core.base.types import OutcomeStatus
    from llmscaffold.core.store import RunStore
    from llmscaffold.evals.suites.curated import build_suite

    items = build_suite("sphere-base-v1")[:2]
    with RunStore("r.db") as store:
        run_id = store.start_run({"name": "exp6b", "policy": "llm", "seed": 0})
        for s, item in enumerate(items):
            store.start_session(run_id, s, seed=s)
            for t in range(3):  # the same frozen state recorded three times, for brevity
                store.add_step(StepRecord(
                    run_id=run_id, session_index=s, step=t, state_before=item.state, relations_before=[],
                    height_before=1, decision=Decision(action=item.candidates[0], candidates=list(item.candidates)),
                    status=OutcomeStatus.ok, state_after=item.state, relations_after=[], height_after=1,
                ))
    return run_id


def test_freeze_from_a_recorded_run(capsys):
    run_id = _record_run()
    assert main(["bench", "--freeze", "mine.jsonl", "--run", run_id, "--step", "1,2", "--db", "r.db"]) == 0
    assert "wrote 4 states to mine.jsonl" in capsys.readouterr().out
    assert main(["bench", "mine.jsonl", "--models", "benchfake-first", "--db", "r.db", "--out", "m",
                 "--no-plot"]) == 0
    assert "| benchfake-first | interesting | 4 |" in capsys.readouterr().out


def test_freeze_limit_below_one_is_refused(capsys):
    from pathlib import Path

    run_id = _record_run()
    for bad in ("0", "-1"):
        assert main(["bench", "--freeze", "few.jsonl", "--run", run_id, "--limit", bad, "--db", "r.db"]) == 2
        err = capsys.readouterr().err
        assert "--limit must be at least 1" in err and f"got {bad}" in err
    assert not Path("few.jsonl").exists()
    assert main(["bench", "--freeze", "few.jsonl", "--run", run_id, "--limit", "1", "--db", "r.db"]) == 0
    assert "wrote 1 states" in capsys.readouterr().out


def test_freeze_from_a_missing_store_creates_nothing(capsys):
    from pathlib import Path

    rc = main(["bench", "--freeze", "x.jsonl", "--experiment", "exp6b", "--db", "missing.db"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and "--db missing.db does not exist" in err
    assert not Path("missing.db").exists() and not Path("x.jsonl").exists()


def test_freeze_condition_errors_name_the_fix(capsys):
    run_id = _record_run()
    assert main(["bench", "--freeze", "c.jsonl", "--run", run_id, "--condition", "height>=x", "--db", "r.db"]) == 2
    assert "height clause is height>=N" in capsys.readouterr().err
    assert main(["bench", "--freeze", "c.jsonl", "--run", run_id, "--condition", "polcy=llm", "--db", "r.db"]) == 2
    err = capsys.readouterr().err
    assert "unknown run config key 'polcy'" in err and "policy" in err and "no recorded step" not in err


@pytest.mark.slow  # PyBullet
def test_verify_physics_adds_physics_columns(capsys):
    assert main(["bench", "sphere-top-v1", "--models", "benchfake-smart", "--verify", "physics", "--db", "b.db",
                 "--out", "phys", "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert "sym=phys" in out and "physics: 24 distinct actions re-executed (kinematic)" in out
    row = next(line for line in out.splitlines() if line.startswith("| benchfake-smart |"))
    assert row.rstrip().endswith("| +1.00 [+1.00, +1.00] | 100% [100, 100] | 100% [100, 100] |")


def test_several_suites_name_the_best_model_per_suite(capsys):
    assert main(["bench", "sphere-top-v1,tower-continue-v1", "--models", "benchfake-smart,benchfake-first",
                 "--db", "b.db", "--out", "many", "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert "# Best model per suite" in out
    best = open("many/best.md").read()
    assert "Best model on sphere-top-v1: **benchfake-smart**" in best
    assert "Best model on tower-continue-v1:" in best
    for suite in ("sphere-top-v1", "tower-continue-v1"):
        assert json.loads(open(f"many/{suite}/summary.json").read())["suite"] == suite


def test_json_carries_the_markdown_figures_of_every_suite(capsys):
    from llmscaffold.evals.bench.summary import _fmt

    argv = ["bench", "sphere-top-v1,tower-continue-v1", "--models", "benchfake-smart,benchfake-first",
            "--db", "b.db", "--out", "j", "--no-plot", "--json"]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    doc = json.loads(out)  # one document on stdout; the Markdown went to stderr
    assert "# Bench sphere-top-v1" in err and "# Bench" not in out
    assert [s["suite"] for s in doc["suites"]] == ["sphere-top-v1", "tower-continue-v1"] and doc["store"] == "b.db"
    for s in doc["suites"]:
        md = open(f"j/{s['suite']}/report.md").read()
        assert s["new_answers"] + s["recorded_answers"] == sum(e["n"] for e in s["summary"]) > 0
        for e in s["summary"]:  # each row of the table, figure by figure
            cells = [e["model"], e["variant"], str(e["n"]), _fmt(e.get("hit")), _fmt(e.get("parse_ok")),
                     _fmt(e.get("height_gain"), pct=False)]
            assert "| " + " | ".join(cells) + " |" in md, cells
        assert f"Best model on {s['suite']}: **{s['best']['model']}**" in md
    assert doc["leaderboard"] == json.loads(open("j/leaderboard.json").read())
    assert main([*argv, "--quiet"]) == 0
    out, err = capsys.readouterr()
    again = json.loads(out)
    assert err == "" and [s["new_answers"] for s in again["suites"]] == [0, 0]
    assert [s["summary"] for s in again["suites"]] == [s["summary"] for s in doc["suites"]]


def test_list_json_and_quiet_keep_only_the_result(capsys):
    assert main(["bench", "--list", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["suites"]
    assert {"sphere-top-v1", "gen-cone-apex-v1"} <= {r["id"] for r in rows}
    assert main(["bench", "sphere-top-v1", "--models", "benchfake-first", "--db", "q.db", "--no-plot", "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("# Bench sphere-top-v1") and "new answers" not in out and err == ""
