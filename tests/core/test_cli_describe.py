"""`llmscaffold describe`: the prompt for a state file, its JSON form, and bad files."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from llmscaffold.core.cli.main import main

STATE = {
    "objects": [
        {"shape": "cube", "color": "red", "size": 0.05},
        {"shape": "cube", "color": "green", "size": 0.05},
        {"shape": "cube", "color": "blue", "size": 0.05},
        {"shape": "sphere", "color": "purple", "size": 0.05},
    ],
    # green on red; blue 15 cm in +y of red; purple alone
    "poses": [[0.6, 0.0, 0.425, 0, 0, 0, 1], [0.6, 0.0, 0.475, 0, 0, 0, 1],
              [0.6, 0.15, 0.425, 0, 0, 0, 1], [0.9, -0.3, 0.425, 0, 0, 0, 1]],
}


@pytest.fixture
def state_file(tmp_path):
    path = tmp_path / "state.json"
    path.write_text(json.dumps(STATE))
    return path


def test_prints_user_prompt(state_file, capsys):
    assert main(["describe", str(state_file), "--candidates", "3", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    blocks = out.strip().split("\n\n")
    assert blocks[0] == "There is a red cube, a green cube, a blue cube, and a purple sphere in the current scene."
    assert "the green cube is stacked on the red cube." in blocks
    assert "the blue cube is next to the red cube." in blocks
    assert blocks[-4] == "Possible actions:"
    assert [b.split(" ) ")[0] for b in blocks[-3:]] == ["1", "2", "3"]
    assert "Previously executed actions" not in out


def test_variant_prints_system_prompt_first(state_file, capsys):
    assert main(["describe", str(state_file), "--variant", "tower", "--note", "sphere", "--candidates", "0"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("There are some objects on the table. For building the highest possible tower")
    assert "Note that a cube cannot be stacked on top of a sphere." in out
    assert out.rstrip().endswith("the green cube is stacked on the red cube.")  # next, front, then on


def test_object_order(state_file, capsys):
    assert main(["describe", str(state_file), "--candidates", "0", "--object-order", "3,2,1,0"]) == 0
    assert capsys.readouterr().out.startswith("There is a purple sphere, a blue cube, a green cube, and a red cube")


def test_json(state_file, capsys):
    assert main(["describe", str(state_file), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["tower_height"] == 2 and data["tallest_possible"] == 4
    assert {"kind": "on", "subject": "green", "object": "red"} in data["relations"]
    assert {"kind": "next", "subject": "blue", "object": "red"} in data["relations"]
    assert len(data["relations"]) == 2
    assert sorted(data["stacks"]) == [["blue"], ["purple"], ["red", "green"]]
    assert [o["color"] for o in data["objects"]] == ["red", "green", "blue", "purple"]


@pytest.mark.parametrize("content,match", [
    (None, "not found"),
    ("{", "not valid JSON"),
    ("[1, 2]", 'JSON object with "objects" and "poses"'),
    (json.dumps({"objects": 3, "poses": []}), "invalid state"),
    (json.dumps({**STATE, "poses": STATE["poses"][:3]}), "3 poses"),
    (json.dumps({**STATE, "poses": [[0, 0]] * 4}), "a pose is"),
    (json.dumps({"objects": [{"shape": "pyramid", "color": "red"}, {"shape": "cube", "color": "blue"}], "poses": [[0.6, 0, 0.425], [0.8, 0, 0.425]]}), "invalid state"),
    (json.dumps({**STATE, "poses": [[0.6, 0.0, 0.425, 0, 0, 0, 1]] * 4}), ""),  # all in one place
    (json.dumps({**STATE, "poses": [[0.6, 0.0, 0.2, 0, 0, 0, 1]] + STATE["poses"][1:]}), ""),  # under the table
    ("\xff\xfe", ""),
])
def test_bad_files_exit_2_with_one_line(tmp_path, capsys, content, match):
    path = tmp_path / "s.json"
    if content is not None:
        path.write_text(content)
    assert main(["describe", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("llmscaffold describe: error:") and match in err and "\n" not in err


def test_bad_options_exit_2(state_file, capsys):
    assert main(["describe", str(state_file), "--object-order", "0,1"]) == 2
    assert "permutation" in capsys.readouterr().err
    assert main(["describe", str(state_file), "--positions", "top,up"]) == 2
    assert main(["describe", str(state_file), "--candidate-mode", "best"]) == 2
    assert main(["describe", str(state_file), "--variant", "boring"]) == 2
    assert main(["describe", str(state_file), "--variants-file", "v.txt"]) == 2
    assert "needs --variant" in capsys.readouterr().err


def test_user_variant_file_and_stdin(state_file, tmp_path, capsys, monkeypatch):
    import io

    (tmp_path / "curious.txt").write_text("Which action surprises you most?")
    assert main(["describe", str(state_file), "--variants-file", str(tmp_path / "curious.txt"),
                 "--variant", "curious", "--candidates", "0"]) == 0
    assert capsys.readouterr().out.startswith("Which action surprises you most?\n\nYour output should be")
    monkeypatch.setattr("sys.stdin", io.StringIO(json.dumps(STATE)))
    assert main(["describe", "-", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["tower_height"] == 2


def test_subprocess(state_file):
    proc = subprocess.run([sys.executable, "-m", "llmscaffold.core.cli.main", "describe", str(state_file), "--json"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["tower_height"] == 2
    bad = subprocess.run([sys.executable, "-m", "llmscaffold.core.cli.main", "describe", "missing.json"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and "not found" in bad.stderr


@pytest.mark.parametrize("flags", [["--seed", "-1"], ["--candidates", "100000000"]])
def test_out_of_range_flags_are_one_line(tmp_path, capsys, flags):
    import json as _json

    from llmscaffold.core.cli.main import main as _main

    state = {"objects": [{"shape": "cube", "color": "red"}, {"shape": "cube", "color": "green"}],
             "poses": [[0.6, 0.0, 0.425], [0.8, 0.0, 0.425]]}
    (tmp_path / "s.json").write_text(_json.dumps(state))
    assert _main(["describe", str(tmp_path / "s.json"), *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "must be" in err


def test_bridge_and_off_table_states_from_the_authors_environment(tmp_path, capsys):
    # blue bridges red and green; purple was pushed off the table and lies on the floor
    state = {"objects": [{"shape": "cube", "color": c} for c in ("red", "green", "blue", "purple")],
             "poses": [[0.70, 0.0, 0.425, 0, 0, 0, 1], [0.75, 0.0, 0.425, 0, 0, 0, 1],
                       [0.725, 0.0, 0.475, 0, 0, 0, 1], [1.65, 0.2, 0.025, 0, 0, 0, 1]]}
    path = tmp_path / "authors.json"
    path.write_text(json.dumps(state))
    assert main(["describe", str(path), "--candidates", "5", "--positions", "top,next,front"]) == 0
    out = capsys.readouterr().out
    assert "the blue cube is stacked on the red cube." in out
    assert "the blue cube is stacked on the green cube." in out
    assert "Off the table: the purple cube lies on the floor" in out
    assert "a purple cube in the current scene" in out
    candidates = out.split("Possible actions:")[1]
    assert "purple" not in candidates
    assert main(["describe", str(path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["off_table"] == ["purple"] and data["tower_height"] == 2
    assert {(r["subject"], r["object"]) for r in data["relations"]} == {("blue", "red"), ("blue", "green")}
