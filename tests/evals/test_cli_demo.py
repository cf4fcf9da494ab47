"""`llmscaffold demo`: runs, reports, says where the plot is; explains how to get the local model."""

from __future__ import annotations

import json

import pytest

from llmscaffold.core.cli.main import main
from llmscaffold.core.store import RunStore
from llmscaffold.evals.experiments import demo


def _md_row(cells):
    """A table row as report.md writes it."""
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def _args(out, *extra):
    return ["demo", "--out", str(out), "--sessions", "2", "--steps", "3", "--mode", "symbolic", "--no-progress", *extra]


def test_demo_without_local_model_runs_random_and_says_how_to_install(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(demo, "local_model_problem", lambda model=demo.DEMO_MODEL: "llama-cpp-python is not installed")
    assert main(_args(tmp_path / "d")) == 0
    out = capsys.readouterr().out
    assert "pip install 'llmscaffold[local]'" in out and "llama-cpp-python is not installed" in out
    plot_line = next(line for line in out.splitlines() if line.startswith("plot: "))
    plot = plot_line.removeprefix("plot: ")
    assert plot.endswith("_heights.png") and (tmp_path / "d" / "figures").is_dir()
    assert open(plot, "rb").read(4) == b"\x89PNG"
    assert (tmp_path / "d" / "report.html").exists() and (tmp_path / "d" / "report.md").exists()
    [gif] = [line.split()[1] for line in out.splitlines() if line.startswith("replay: ")]  # the random run's
    assert open(gif, "rb").read(4) == b"GIF8" and "data:image/gif" in (tmp_path / "d" / "report.html").read_text()
    with RunStore(tmp_path / "d" / "demo.db") as store:
        runs = store.runs()
    assert [r.config["policy"] for r in runs] == ["random"]
    assert runs[0].n_steps == 2 * 3


def test_demo_again_reuses_recorded_runs(tmp_path, capsys):
    assert main(_args(tmp_path / "d", "--no-llm")) == 0
    first = capsys.readouterr().out
    assert main(_args(tmp_path / "d", "--no-llm", "--json")) == 0
    second, err = capsys.readouterr()
    run_line = [line for line in first.splitlines() if line.startswith("run random:")]
    assert run_line and run_line[0] in err  # the human lines on stderr, the JSON on stdout
    doc = json.loads(second)
    assert doc["runs"] == {"random": run_line[0].split(": ")[1]} and doc["store"] == str(tmp_path / "d" / "demo.db")
    md = (tmp_path / "d" / "report.md").read_text()
    assert doc["tables"] and all(_md_row(t["headers"]) in md and all(_md_row(r) in md for r in t["rows"])
                                 for t in doc["tables"])
    with RunStore(tmp_path / "d" / "demo.db") as store:
        assert len(store.runs()) == 1
    assert "install the 'local' extra" not in first  # --no-llm is a choice, not a missing install


@pytest.mark.parametrize("bad", [["--sessions", "0"], ["--steps", "0"]])
def test_demo_bad_counts(tmp_path, capsys, bad):
    assert main(["demo", "--out", str(tmp_path / "d"), "--no-llm", *bad]) == 2
    err = capsys.readouterr().err
    assert "at least 1" in err and err.count("\n") == 1


def test_demo_out_is_a_file(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    assert main(["demo", "--out", str(tmp_path / "f"), "--no-llm"]) == 2
    assert "not a folder" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.local_model
def test_demo_with_the_embedded_model(tmp_path, capsys):
    # the demo's own defaults (3 sessions x 10 steps, kinematic), as scripts/demo.sh runs it
    assert main(["demo", "--out", str(tmp_path / "d"), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "run llm:" in out and "run random:" in out
    with RunStore(tmp_path / "d" / "demo.db") as store:
        llm = [r for r in store.runs() if r.config["policy"] == "llm"]
        assert llm and llm[0].config["model"] == "local/smollm2" and llm[0].n_steps == 30
        calls = [c for _, _, c in store.model_calls(llm[0].run_id)]
    assert calls and all(c.completion_tokens > 0 for c in calls)
    assert "exp1 llm local/smollm2" in (tmp_path / "d" / "report.md").read_text()
