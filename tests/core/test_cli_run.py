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


def _trajectory(db: str, run_id: str) -> list[tuple]:
    with RunStore(db) as store:
        return [(r.session_index, r.step, r.decision.action.source, r.decision.action.target,
                 r.decision.action.position, r.height_after) for r in store.steps(run_id)]


_RUN_SPECIFIC = ("run_id",)


def test_run_preset_json_summary(capsys):
    argv = ["run", "exp1", *FAST, "--sessions", "3", "--steps", "4", "--json"]
    s = _json(capsys, argv)
    assert s["sessions"] == 3 and s["steps"] == 4 and s["tallest_possible"] == 4
    assert s["objects"] == "4 cubes" and s["policy"] == "random" and s["name"] == "exp1-random"
    assert s["sessions_done"] == 3 and s["steps_recorded"] == 12
    with RunStore("llmscaffold.db") as store:  # default --db in the working directory
        (run,) = store.runs()
        assert run.run_id == s["run_id"] and run.n_steps == 12
        assert run.config["positions"] == ["top", "next"] and run.config["position_weights"] is None \
            and run.experiment_config().weights() == {"top": 2.0, "next": 1.0}
    traj = _trajectory("llmscaffold.db", s["run_id"])
    # the summary's curve is the recorded heights' mean per step
    for step in range(4):
        heights = [t[5] for t in traj if t[1] == step]
        assert len(heights) == 3 and s["mean_max_height_per_step"][step] == pytest.approx(sum(heights) / 3, abs=1e-4)
    assert s["sessions_reaching_tallest"] == sum(f is not None for f in s["first_step_reaching_tallest"])
    assert sum(s["best_height_histogram"].values()) == 3
    # the same seed in a fresh store: the same run, step for step; another seed: another trajectory
    again = _json(capsys, argv + ["--db", "again.db"])
    assert {k: v for k, v in again.items() if k not in _RUN_SPECIFIC} == \
        {k: v for k, v in s.items() if k not in _RUN_SPECIFIC}
    assert _trajectory("again.db", again["run_id"]) == traj
    other = _json(capsys, argv + ["--db", "other.db", "--seed", "1"])
    assert other["seed"] == 1 and _trajectory("other.db", other["run_id"]) != traj


def test_positions_flag_resets_a_presets_weights(capsys):
    s = _json(capsys, ["run", "exp1", *FAST, "--positions", "top,next,front", "--sessions", "1", "--steps", "50",
                       "--json"])
    with RunStore("llmscaffold.db") as store:
        info = store.run(s["run_id"])
        assert info.config["position_weights"] is None
        assert info.experiment_config().weights() == {"top": 1.0, "next": 1.0, "front": 1.0}
    drawn = [t[4] for t in _trajectory("llmscaffold.db", s["run_id"])]
    assert all(drawn.count(p) >= 5 for p in ("top", "next", "front")), drawn  # each expected ~17 times
    # exp3 (top 2 : next 1 : front 1) limited to top,next: the two-position defaults, not a refusal
    s = _json(capsys, ["run", "exp3", *FAST, "--positions", "top,next", "--sessions", "1", "--steps", "2",
                       "--db", "x.db", "--json"])
    with RunStore("x.db") as store:
        assert store.run(s["run_id"]).experiment_config().weights() == {"top": 2.0, "next": 1.0}


def test_resume_with_other_workers_finds_the_run(capsys):
    import sqlite3

    argv = ["run", "exp1", *FAST, "--sessions", "2", "--steps", "2", "--json"]
    first = _json(capsys, argv + ["--workers", "1"])
    again = _json(capsys, argv + ["--workers", "2", "--resume"])
    assert again["run_id"] == first["run_id"] and again["steps_recorded"] == 4
    with RunStore("llmscaffold.db") as store:
        assert len(store.runs()) == 1 and "workers" not in store.run(first["run_id"]).config
    # a run stored when the config still had `workers` loads and resumes
    with sqlite3.connect("llmscaffold.db") as c:
        (cfg,) = c.execute("SELECT config FROM runs WHERE run_id = ?", (first["run_id"],)).fetchone()
        c.execute("UPDATE runs SET config = ? WHERE run_id = ?", (json.dumps({**json.loads(cfg), "workers": 3}),
                                                                   first["run_id"]))
    assert _json(capsys, ["run", "--run", first["run_id"], "--workers", "2", "--json"])["run_id"] == first["run_id"]
    assert _json(capsys, argv + ["--resume"])["run_id"] == first["run_id"]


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
    (["run", "exp1", "--positions", "top,next,front", "--position-weights", "top=2,next=1"],
     "no weight for ['front']"),
    (["run", "--positions", "top,next", "--position-weights", "top=2,next=0"], "'next' must be a finite number > 0"),
    (["run", "--steps", "0"], "steps"),
    (["run", "--candidates", "0"], "candidates"),
    (["run", "--workers", "0", "--policy", "random"], "workers"),
    (["run", "--run", "nope", "--db", "x.db"], "no run 'nope'"),
    (["run", "exp1", "--run", "nope"], "drop exp1"),
    (["run", "--policy", "random", "--takeover"], "--takeover only applies when resuming"),
    (["run", "--run", "nope", "--policy-option", "max_reasks=5"], "drop --policy-option"),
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
    by_name = {r["name"]: r for r in rows}
    assert [r["name"] for r in rows][:7] == ["exp1", "exp2", "exp3", "exp4", "exp5", "exp6a", "exp6b"]
    assert by_name["exp6b"]["variant"] == "tower" and by_name["exp6b-ask"]["variant"] == "tower_ask_new_set"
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


def test_workers_in_a_config_file_is_refused(capsys, tmp_path):
    (tmp_path / "w.json").write_text('{"policy": "random", "workers": 2}')
    assert main(["run", "--config", "w.json"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "workers is not part of an experiment config" in err and "--workers" in err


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


SECRET = "sk-test-0123456789abcdef"


@pytest.mark.parametrize("how", ["flag", "config file"])
def test_api_key_in_policy_options_is_refused_and_not_recorded(capsys, tmp_path, how):
    if how == "flag":
        argv = ["run", "exp1", *FAST, "--policy-option", f'client_options={{"api_key": "{SECRET}"}}']
    else:
        (tmp_path / "c.json").write_text(json.dumps({"policy": "random", "mode": "symbolic",
                                                     "policy_options": {"client_options": {"api_key": SECRET}}}))
        argv = ["run", "--config", "c.json", "--no-progress"]
    assert main(argv + ["--db", "k.db"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "client_options.api_key" in err and "environment variable" in err
    assert SECRET not in err and "Traceback" not in err
    assert not any(tmp_path.glob("k.db*"))  # refused before the store is opened: nothing recorded


def test_a_normal_run_stores_no_key(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    s = _json(capsys, ["run", "exp1", "--mode", "symbolic", "--model", "scripted", "--sessions", "1", "--steps", "2",
                       "--policy-option", 'client_options={"replies": ["Selected action is : 1"], "cycle": true}',
                       "--db", "n.db", "--no-progress", "--json"])
    assert s["model_calls"] == 2
    files = list(tmp_path.glob("n.db*"))
    assert files and all(SECRET.encode() not in f.read_bytes() for f in files)
    assert b"Selected action is : 1" in b"".join(f.read_bytes() for f in files)  # the search does see the rows


def test_resume_with_other_flags_names_the_unfinished_run_instead_of_starting_anew(capsys):
    s = _json(capsys, ["run", "exp1", *FAST, "--sessions", "2", "--steps", "3", "--json"])
    with RunStore("llmscaffold.db") as store:
        store.set_run_status(s["run_id"], "interrupted")
    assert main(["run", "exp1", *FAST, "--sessions", "2", "--steps", "4", "--resume"]) == 2
    err = capsys.readouterr().err
    assert f"run {s['run_id']} (exp1-random, interrupted) is unfinished" in err and f"--run {s['run_id']}" in err
    with RunStore("llmscaffold.db") as store:
        assert [r.run_id for r in store.runs()] == [s["run_id"]]  # nothing new was started
    # the same flags resume it; with nothing unfinished, --resume starts a run as before
    again = _json(capsys, ["run", "exp1", *FAST, "--sessions", "2", "--steps", "3", "--resume", "--json"])
    assert again["run_id"] == s["run_id"] and again["status"] == "done"
    other = _json(capsys, ["run", "exp1", *FAST, "--sessions", "1", "--steps", "2", "--resume", "--json"])
    assert other["run_id"] != s["run_id"]
