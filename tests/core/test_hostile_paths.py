"""Hostile paths and numbers: a name too long, a symlink loop, a file as a folder, overflowing values.

Each is one line on stderr and exit 2, before anything is created; nothing is a traceback.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from llmscaffold.core.cli.main import main

LONG = "x" * 256  # one component past NAME_MAX (255 bytes on Linux filesystems)
FAST = ["--objects", "3 cubes", "--policy", "random", "--mode", "symbolic", "--sessions", "1", "--steps", "1",
        "--no-progress"]


def _one_line_exit_2(capsys, argv, *words):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """A store with one run, for the commands that read one."""
    db = tmp_path_factory.mktemp("paths") / "s.db"
    assert main(["run", *FAST, "--db", str(db)]) == 0
    return str(db)


def _commands(store: str, db: str | None = None, out: str | None = None) -> list[list[str]]:
    d, o = db or store, out or "out"
    return [
        ["run", *FAST, "--db", d],
        ["report", "--db", d, "--out", o],
        ["export", "--db", d, "--out", o + ".jsonl"],
        ["view", "--db", d, "--out", o],
        ["replay", "--db", d, "--out", o + ".gif"],
        ["bench", "sphere-top-v1", "--models", "scripted", "--db", d, "--out", o, "--no-plot"],
        ["learn", "--db", d, "--out", o],
        ["demo", "--out", o],
        ["reproduce", "--db", d, "--out", o, "--model", "scripted", "--sessions", "1", "--steps", "1"],
    ]


@pytest.mark.parametrize("which", ["db", "out"])
def test_a_path_component_longer_than_the_filesystem_allows_is_one_line(store, capsys, tmp_path, which):
    long = str(tmp_path / LONG / "f")
    for argv in _commands(store, db=long if which == "db" else None, out=long if which == "out" else None):
        if (which, argv[0]) in (("db", "demo"), ("out", "run")):  # the options they do not have
            continue
        _one_line_exit_2(capsys, argv, "too long")
    assert not any(tmp_path.iterdir())


def test_an_out_that_is_a_symlink_loop_is_one_line(store, capsys, tmp_path):
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    for cmd in ("view", "export", "report"):
        out = str(loop) if cmd != "export" else str(loop / "x.jsonl")
        _one_line_exit_2(capsys, [cmd, "--db", store, "--out", out], "symbolic links", str(loop))


def test_an_out_below_a_file_is_one_line(store, capsys, tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("keep me")
    _one_line_exit_2(capsys, ["report", "--db", store, "--out", str(afile / "r")], "is a file, not a folder")
    _one_line_exit_2(capsys, ["run", *FAST, "--db", str(afile / "s.db")], "is a file, not a folder")
    assert afile.read_text() == "keep me"


def test_huge_position_weights_are_drawn_as_their_ratio(capsys, tmp_path):
    assert main(["run", *FAST, "--positions", "top,next", "--position-weights", "top=1e308,next=1e308",
                 "--db", "w.db", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["sessions_done"] == 1
    Path("c.json").write_text(json.dumps({"objects": "3 cubes", "positions": ["top", "next"],
                                          "position_weights": {"top": 1.7e308, "next": 1.7e308}}))
    assert main(["run", "--config", "c.json", "--policy", "random", "--mode", "symbolic", "--sessions", "1",
                 "--steps", "1", "--no-progress", "--db", "w.db"]) == 0
    from llmscaffold.core.candidates import ActionSampler

    probs = ActionSampler(positions=("top", "next"), weights={"top": 1.7e308, "next": 0.85e308}).position_probs()
    assert probs == pytest.approx({"top": 2 / 3, "next": 1 / 3})


@pytest.mark.parametrize("value", ["1" + "0" * 400, "1e400", "-1e400"])
def test_a_pose_value_too_large_for_a_float_is_one_line(capsys, value):
    Path("s.json").write_text('{"objects": [{"shape": "cube", "color": "red", "size": 0.05}, '
                              '{"shape": "cube", "color": "blue", "size": 0.05}], '
                              f'"poses": [[{value}, 0, 0.425, 0, 0, 0, 1], [0.6, 0.1, 0.425, 0, 0, 0, 1]]}}')
    _one_line_exit_2(capsys, ["describe", "s.json"], "pose")


def test_learn_test_on_a_binary_file_is_one_line(store, capsys):
    Path("t.jsonl").write_bytes(b"\x00\xff\xfe\x89PNG binary\n")
    _one_line_exit_2(capsys, ["learn", "--db", store, "--test", "t.jsonl", "--out", "l"], "t.jsonl", "not a text")


@pytest.mark.parametrize("bad", ["0", "-3", "inf", "nan"])
def test_a_bad_timeout_is_one_line_before_anything_runs(capsys, bad):
    for cmd in (["run", *FAST, "--db", "t.db"], ["bench", "sphere-top-v1", "--models", "scripted", "--db", "t.db"],
                ["reproduce", "--dry-run"]):
        _one_line_exit_2(capsys, [*cmd, "--timeout", bad], "--timeout must be a number of seconds > 0")
    assert not Path("t.db").exists()


def test_timeout_is_refused_for_a_model_that_runs_in_this_process(capsys):
    _one_line_exit_2(capsys, ["run", *FAST, "--policy", "llm", "--model", "scripted", "--db", "t.db",
                              "--timeout", "5"], "--timeout", "scripted")
    assert not Path("t.db").exists()


def test_timeout_is_documented_on_run_bench_and_reproduce(capsys):
    from llmscaffold.backends.litellm_backend import DEFAULT_TIMEOUT_S

    for cmd in ("run", "bench", "reproduce"):
        with pytest.raises(SystemExit):
            main([cmd, "--help"])
        assert f"(default {DEFAULT_TIMEOUT_S:g})" in " ".join(capsys.readouterr().out.split())

