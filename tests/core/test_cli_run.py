"""`llmscaffold run` and `experiments` in-process (and once as a subprocess)."""

import json
import subprocess
import sys

import pytest

from llmscaffold.core.cli.main import main
from llmscaffold.core.store import RunStore

FAST = ["--mode", "symbolic", "--policy", "random", "--no-progress"]


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_run_preset_json_summary(capsys):
    s = _json(capsys, ["run", "exp1", *FAST, "--sessions", "3", "--steps", "4", "--json"])
    assert s["sessions"] == 3 and s["steps"] == 4 and s["tallest_possible"] == 4
    assert s["objects"] == "4 cubes" and s["policy"] == "random" and s["name"] == "exp1-random"
    assert len(s["mean_max_height_per_step"]) == 4 and all(1 <= h <= 4 for h in s["mean_max_height_per_step"])
    assert 0 <= s["sessions_reaching_tallest"] <= 3 and s["sessions_done"] == 3
    with RunStore("llmscaffold.db") as store:  # default --db in the working directory
        (run,) = store.runs()
        assert run.run_id == s["run_id"] and run.n_steps == 12
        assert run.config["positions"] == ["top", "next"] and run.config["position_weights"] == {"top": 2.0, "next": 1.0}


def test_run_adhoc_flags_reach_the_config(capsys):
    s = _json(capsys, ["run", *FAST, "--objects", "3 cubes + 1 sphere", "--positions", "top,front",
                       "--position-weights", "top=3,front=1", "--steps", "2", "--sessions", "2", "--seed", "5",
                       "--db", "x.db", "--json"])
    assert s["tallest_possible"] == 4 and s["positions"] == ["top", "front"] and s["seed"] == 5
    with RunStore("x.db") as store:
        cfg = store.run(s["run_id"]).experiment_config()
    assert cfg.weights() == {"top": 3.0, "front": 1.0} and cfg.objects[-1].shape == "sphere"
    assert all(r.decision.action.position in ("top", "front") for r in RunStore("x.db").steps(s["run_id"]))


def test_same_seed_same_summary_whatever_workers(capsys):
    base = ["run", "exp2", *FAST, "--sessions", "4", "--steps", "3", "--json"]
    a = _json(capsys, base + ["--db", "a.db"])
    b = _json(capsys, base + ["--db", "b.db", "--workers", "2"])
    for key in ("mean_max_height_per_step", "sessions_reaching_tallest", "best_height_histogram"):
        assert a[key] == b[key]


def test_resume_flag_finishes_an_existing_run(capsys):
    first = _json(capsys, ["run", "exp1", *FAST, "--sessions", "2", "--steps", "2", "--json"])
    again = _json(capsys, ["run", "exp1", *FAST, "--sessions", "2", "--steps", "2", "--resume", "--json"])
    assert again["run_id"] == first["run_id"] and again["steps_recorded"] == 4
    by_id = _json(capsys, ["run", "--run", first["run_id"], "--json"])
    assert by_id["run_id"] == first["run_id"]


def test_text_output(capsys):
    assert main(["run", "exp3", *FAST, "--sessions", "2", "--steps", "2"]) == 0
    out = capsys.readouterr().out
    assert "tallest possible tower 5" in out and "mean tower height after each step" in out


@pytest.mark.parametrize("argv, match", [
    (["run", "exp9"], "unknown preset 'exp9'"),
    (["run", "--policy", "clever", "--mode", "symbolic"], "unknown policy 'clever'"),
    (["run", "--variant", "boring", "--mode", "symbolic"], "boring"),
    (["run", "--objects", "3 pyramids"], "pyramid"),
    (["run", "--positions", "top,up"], "positions"),
    (["run", "--position-weights", "top=lots"], "position weight"),
    (["run", "--steps", "0"], "steps"),
    (["run", "--candidates", "0"], "candidates"),
    (["run", "--workers", "0", "--policy", "random"], "workers"),
    (["run", "--run", "nope", "--db", "x.db"], "no run 'nope'"),
    (["run", "exp1", "--run", "nope"], "drop exp1"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, argv, match):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err and "Traceback" not in err


def test_newer_store_is_refused_with_exit_2(capsys):
    import sqlite3

    RunStore("x.db").close()
    with sqlite3.connect("x.db") as c:
        c.execute("INSERT INTO migrations (name, applied) VALUES ('999_future', 'later')")
    assert main(["run", "exp1", *FAST, "--db", "x.db"]) == 2
    assert "newer llmscaffold" in capsys.readouterr().err


def test_experiments_lists_presets_with_provenance(capsys):
    assert main(["experiments"]) == 0
    out = capsys.readouterr().out
    for name in ("exp1", "exp2", "exp3", "exp4", "exp5", "exp6a", "exp6b"):
        assert name in out
    assert "Fig. 2a" in out and "1 of 40" in out
    rows = _json(capsys, ["experiments", "--json"])
    assert [r["name"] for r in rows][-1] == "exp6b" and rows[-1]["variant"] == "tower"
    assert rows[4]["objects"] == "4 cubes + 1 sphere" and rows[4]["provenance"]["figure"]


def test_run_as_a_subprocess(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "llmscaffold.core.cli.main", "run", "exp1", *FAST, "--sessions", "2",
         "--steps", "3", "--json", "--db", str(tmp_path / "sub.db")],
        capture_output=True, text=True, timeout=120,
    )
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["steps_recorded"] == 6 and s["status"] == "done"
    bad = subprocess.run([sys.executable, "-m", "llmscaffold.core.cli.main", "run", "exp9"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr


@pytest.mark.parametrize("model", ["gpt-3.5-turbo", "nosuchprovider/zzz"])
def test_unusable_model_records_nothing(capsys, model):
    assert main(["run", "exp1", "--mode", "symbolic", "--model", model, "--db", "m.db", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert ("OPENAI_API_KEY" in err) if model == "gpt-3.5-turbo" else ("zzz" in err)
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    with RunStore("m.db") as store:
        assert store.runs() == []


def test_config_file_and_policy_options(capsys, tmp_path):
    (tmp_path / "c.toml").write_text('objects = "3 cubes"\npolicy = "random"\nmode = "symbolic"\nsessions = 2\nsteps = 2\n')
    s = _json(capsys, ["run", "--config", "c.toml", "--steps", "3", "--json", "--no-progress"])
    assert s["objects"] == "3 cubes" and s["steps"] == 3 and s["sessions"] == 2
    s = _json(capsys, ["run", "exp1", "--mode", "symbolic", "--model", "scripted", "--sessions", "1", "--steps", "2",
                       "--policy-option", "max_reasks=0", "--policy-option",
                       'client_options={"replies": ["Selected action is : 4"], "cycle": true}', "--json"])
    assert s["model_calls"] == 2
    with RunStore("llmscaffold.db") as store:
        cfg = store.run(s["run_id"]).experiment_config()
    assert cfg.policy_options["max_reasks"] == 0 and cfg.policy_options["client_options"]["cycle"] is True


@pytest.mark.parametrize("content, match", [
    ('{"objects": 3', "not valid JSON"),
    ('{"stesp": 3}', "stesp"),
    ('[1, 2]', "expected a table"),
])
def test_malformed_config_file_exit_2(capsys, tmp_path, content, match):
    (tmp_path / "bad.json").write_text(content)
    assert main(["run", "--config", "bad.json"]) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1
