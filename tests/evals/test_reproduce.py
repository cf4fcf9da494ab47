"""`llmscaffold reproduce`: the plan, --dry-run, a resumable reproduction on fake backends, and the embedded model."""

from __future__ import annotations

import json

import pytest

from llmscaffold.backends.fakes import ScriptedBackend
from llmscaffold.backends.registry import register_backend
from llmscaffold.core.cli.main import main
from llmscaffold.core.presets import PRESETS
from llmscaffold.core.store import RunStore
from llmscaffold.evals.experiments import reproduce

# asks for another set once in a while, else picks the first candidate: every step has an action
_REPLIES = ["Selected action is : 1", "Selected action is : a new set", "Selected action is : 2"]
register_backend("reproduce-pick", lambda model, **kw: ScriptedBackend(_REPLIES, model=model, cycle=True))


def _args(tmp_path, *extra):
    return ["reproduce", "--db", str(tmp_path / "r.db"), "--out", str(tmp_path / "out"), "--sessions", "1",
            "--steps", "2", "--mode", "symbolic", "--no-snapshots", "--no-progress", *extra]


def test_plan_runs_every_preset_with_its_compared_policies(monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    runs = reproduce.plan(sessions=2, mode="symbolic")
    assert {r.preset for r in runs} == set(PRESETS)
    random = {r.preset for r in runs if r.policy == "random"}
    assert random == {n for n, p in PRESETS.items() if "random" in p.provenance.compare_with}
    assert {"exp1", "exp2", "exp3", "exp5"} <= random
    assert all(r.config.model == "local/smollm2" and r.config.sessions == 2 and r.config.mode == "symbolic"
               for r in runs)
    assert all(r.calls == 20 for r in runs if r.policy == "llm") and all(r.calls == 0 for r in runs if r.policy == "random")
    assert [r.config.name for r in runs if r.preset == "exp3"] == ["exp3", "exp3-random"]
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test")
    assert reproduce.default_model() == "gpt-3.5-turbo"


def test_dry_run_prints_the_plan_and_the_cost(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    assert main(["reproduce", "--dry-run", "--sessions", "2", "--mode", "symbolic"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "embedded model local/smollm2" in lines[0]
    assert any(line.startswith("exp6b-ask:") and "tower_ask_new_set" in line for line in lines)
    assert "cost: none" in lines[-1]
    assert main(["reproduce", "--dry-run", "--model", "gpt-3.5-turbo", "--sessions", "2"]) == 0
    out = capsys.readouterr().out
    assert "180 model calls" in out and "cost: about $" in out
    assert main(["reproduce", "--dry-run", "--model", "openai/no-such-model", "--json"]) == 0
    out, err = capsys.readouterr()
    plan = json.loads(out)  # the plan as JSON on stdout, its lines on stderr
    assert "LiteLLM has no price for openai/no-such-model" in err and err.splitlines() == plan["lines"]
    assert len(plan["plan"]) == len(reproduce.plan("openai/no-such-model", None, None, None))
    assert {r["config"]["model"] for r in plan["plan"] if r["policy"] == "llm"} == {"openai/no-such-model"}
    assert not (tmp_path / "r.db").exists()


@pytest.mark.parametrize("extra, match", [
    (["--sessions", "0"], "--sessions must be at least 1"),
    (["--steps", "-1"], "--steps must be at least 1"),
    (["--model", " "], "--model is empty"),
])
def test_bad_input_is_one_line(tmp_path, capsys, extra, match):
    assert main(_args(tmp_path, *extra)) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1
    assert main(["reproduce"]) == 2
    assert "give --out DIR" in capsys.readouterr().err


def test_reproduce_records_resumes_and_reports(tmp_path, capsys):
    assert main(_args(tmp_path, "--model", "reproduce-pick")) == 0
    out = tmp_path / "out"
    md = (out / "report.md").read_text()
    assert md.splitlines()[0] == "# llmscaffold reproduce: run on reproduce-pick (the paper used gpt-3.5-turbo)"
    assert "The paper's reported outcomes beside ours" in md and "LLM reaches 5 in 8 of 40 sessions" in md
    assert "Requests for another set of actions" in md and "exp6b-ask llm reproduce-pick" in md
    with RunStore(tmp_path / "r.db") as store:
        first = {r.run_id: r.n_steps for r in store.runs()}
    assert len(first) == len(reproduce.plan("reproduce-pick", 1, "symbolic", 2)) and set(first.values()) == {2}
    # a re-run continues the recorded runs: no new run, no step repeated
    capsys.readouterr()
    assert main(_args(tmp_path, "--model", "reproduce-pick", "--json")) == 0
    doc = json.loads(capsys.readouterr().out)  # the report's tables, as report.md shows them
    assert set(doc["runs"]) == set(first) and doc["markdown"] == str(out / "report.md")
    ref = next(t for t in doc["tables"] if t["section"] == "The paper's reported outcomes beside ours")
    assert any("LLM reaches 5 in 8 of 40 sessions" in c for row in ref["rows"] for c in row)
    for row in (row for t in doc["tables"] for row in t["rows"]):
        assert "| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" in md, row
    with RunStore(tmp_path / "r.db") as store:
        assert {r.run_id: r.n_steps for r in store.runs()} == first
        ask = next(r for r in store.runs() if r.config["name"] == "exp6a-ask")
        steps = list(store.steps(ask.run_id))
    assert any(s.decision.new_sets for s in steps) and all(s.decision.action is not None for s in steps)


def test_reproduce_echo_backend_records_steps_without_action(tmp_path):
    # the echo backend's answers select nothing: every step is re-asked, then recorded without an action
    assert main(_args(tmp_path, "--model", "echo", "--steps", "1")) == 0
    assert "steps without action" in (tmp_path / "out" / "report.md").read_text()


@pytest.mark.slow
@pytest.mark.local_model
def test_reproduce_on_the_embedded_model(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    # One short session per preset: every preset's real prompts on the real model, end to end.
    # (2 x 10 steps took 8 of the suite's 15 minutes; a default 10-step exp1 session and every
    # prompt kind at default settings are in test_embedded_defaults.py.)
    args = ["reproduce", "--sessions", "1", "--steps", "4", "--mode", "symbolic", "--db", str(tmp_path / "r.db"),
            "--out", str(tmp_path / "out"), "--no-progress"]
    assert main(args) == 0
    md = (tmp_path / "out" / "report.md").read_text()
    assert md.splitlines()[0].startswith("# llmscaffold reproduce: run on the embedded model local/smollm2")
    assert "The paper's reported outcomes beside ours" in md
    for name in PRESETS:
        assert f"| {name} |" in md or name.endswith("-ask")
    with RunStore(tmp_path / "r.db") as store:
        runs = store.runs()
    assert len(runs) == len(reproduce.plan(sessions=1, steps=4, mode="symbolic")) and all(r.n_steps == 4 for r in runs)
