"""Hostile input: every fault is one line on stderr and exit 2, nothing recorded changes, and
impossible states are described as what they are."""

from __future__ import annotations

import hashlib
import json
import pickle
import time
from pathlib import Path

import pytest

from llmscaffold.core import Action
from llmscaffold.core.base.shapes import parse_object_counts
from llmscaffold.core.base.types import ObjectSpec, Pose, RecordError, SceneState, UserError
from llmscaffold.core.cli.main import main
from llmscaffold.core.config import ExperimentConfig, make_config

FAST = ["--mode", "symbolic", "--sessions", "1", "--steps", "1", "--no-progress", "--db", "s.db"]


def _digest(db: str = "s.db") -> str:
    h = hashlib.sha256()
    for suffix in ("", "-wal"):
        p = Path(db + suffix)
        if p.exists():
            h.update(p.read_bytes())
    return h.hexdigest()


@pytest.fixture
def recorded(capsys):
    """A store with one finished run, and its digest: hostile commands must leave it as it is."""
    assert main(["run", "--objects", "3 cubes", "--policy", "random", *FAST]) == 0
    capsys.readouterr()
    return _digest()


def _one_line_exit_2(capsys, argv, match=None):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    if match is not None:
        assert match in lines[0], lines[0]
    return lines[0]


def _deep(n: int = 100_000) -> str:
    return "[" * n + "]" * n


@pytest.mark.parametrize("argv,match", [
    (["--objects", "99999999999999999999 cubes"], "at most 16 objects"),
    (["--objects", "2000000000 cubes"], "at most 16 objects"),
    (["--objects", "9" * 5000 + " cubes"], "at most 16 objects"),
    (["--seed", str(2**63)], "seed"),
    (["--temperature", "nan"], "finite"),
    (["--temperature", "inf"], "finite"),
    (["--api-base", ""], "--api-base is empty"),
    (["--api-base", "   "], "--api-base is empty"),
    (["--api-base", "ftp://host/v1"], "http"),
    (["--name", ""], "name is empty"),
    (["--name=-x"], "begins with '-'"),
    (["--name", "x" * 5000], "at most"),
    (["--name", "two\nlines"], "control characters"),
    (["--policy", "scripted"], "needs at least one action"),
    (["--policy", "scripted", "--policy-option", "actionz=1"], "unexpected option"),
])
def test_run_refuses_in_one_line_and_records_nothing(capsys, recorded, argv, match):
    start = time.perf_counter()
    line = _one_line_exit_2(capsys, ["run", "--objects", "3 cubes", "--policy", "random", *FAST, *argv], match)
    assert time.perf_counter() - start < 10  # '2000000000 cubes' is refused before a list is built
    assert "__init__" not in line
    assert _digest() == recorded


def test_config_file_nested_deep_is_one_line(capsys, recorded, tmp_path):
    (tmp_path / "deep.json").write_text('{"name": ' + _deep() + "}")
    _one_line_exit_2(capsys, ["run", "--config", str(tmp_path / "deep.json"), *FAST], "nested too deeply")
    assert _digest() == recorded


def test_bench_refuses_an_empty_api_base_before_asking(capsys):
    _one_line_exit_2(capsys, ["bench", "sphere-top-v1", "--models", "openai/x", "--api-base", "",
                              "--db", "b.db", "--no-plot"], "--api-base is empty")
    assert not Path("b.db").exists()


STATE = {"objects": [{"shape": "cube", "color": "red"}, {"shape": "cube", "color": "green"},
                     {"shape": "sphere", "color": "blue"}],
         "poses": [[0.6, 0.0, 0.425], [0.6, 0.3, 0.425], [0.9, 0.0, 0.425]]}


def _state_file(tmp_path, **changes) -> str:
    data = json.loads(json.dumps(STATE))
    for key, value in changes.items():
        kind, index = key.rsplit("_", 1)
        data[kind][int(index)] = value
    path = tmp_path / "state.json"
    path.write_text(json.dumps(data))
    return str(path)


@pytest.mark.parametrize("change,match", [
    ({"poses_0": [True, 0.0, 0.425]}, "expected a number"),
    ({"poses_0": ["0.6", 0.0, 0.425]}, "expected a number"),
    ({"objects_0": {"shape": "cube", "color": "red", "size": 1e308}}, "at most 1 m"),
    ({"objects_0": {"shape": "cube", "color": "red", "size": True}}, "expected a number"),
])
def test_describe_names_the_real_fault(capsys, tmp_path, change, match):
    line = _one_line_exit_2(capsys, ["describe", _state_file(tmp_path, **change)], match)
    assert "non-finite" not in line


def test_describe_deep_json_folder_and_huge_integer_are_one_line(capsys, tmp_path):
    (tmp_path / "deep.json").write_text(_deep())
    _one_line_exit_2(capsys, ["describe", str(tmp_path / "deep.json")], "nested too deeply")
    _one_line_exit_2(capsys, ["describe", str(tmp_path)], "is a folder")
    (tmp_path / "big.json").write_text('{"objects": [], "poses": [' + "9" * 5000 + "]}")
    _one_line_exit_2(capsys, ["describe", str(tmp_path / "big.json")])


def test_describe_says_a_cube_on_a_sphere_falls(capsys, tmp_path):
    path = _state_file(tmp_path, poses_1=[0.9, 0.0, 0.475])  # green cube on the blue sphere
    assert main(["describe", path, "--candidates", "0"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("Not a resting state:") and "green cube rests on the blue sphere" in out
    assert "falls" in out
    assert main(["describe", path, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["resting"] is False and data["unsupported"][0]["state"] == "falls"


def test_describe_says_a_floating_cube_floats(capsys, tmp_path):
    assert main(["describe", _state_file(tmp_path, poses_1=[0.6, 0.3, 5.0]), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["resting"] is False
    assert data["unsupported"] == [{"object": "green", "state": "floating", "why": data["unsupported"][0]["why"]}]


def test_describe_keeps_normal_stacks_and_bridges_normal(capsys, tmp_path):
    stacked = _state_file(tmp_path, poses_1=[0.6, 0.0, 0.475])
    assert main(["describe", stacked, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["resting"] is True
    bridge = {"objects": [{"shape": "cube", "color": c} for c in ("red", "green", "blue")],
              "poses": [[0.6, 0.0, 0.425], [0.6, 0.1, 0.425], [0.6, 0.05, 0.475]]}  # blue across red and green
    path = tmp_path / "bridge.json"
    path.write_text(json.dumps(bridge))
    assert main(["describe", str(path), "--candidates", "0"]) == 0
    assert "Not a resting state" not in capsys.readouterr().out


@pytest.mark.parametrize("build", [
    lambda: Action(source=1, target=1, position="top"),
    lambda: Action(source="a", target=0, position="top"),
    lambda: Action(source=1, target=0, position="under"),
    lambda: ObjectSpec(shape="cube", color="red", size=True),
    lambda: Pose(position=(True, 0.0, 0.4)),
    lambda: SceneState(objects=(), poses=(Pose(position=(0, 0, 0.4)),)),
    lambda: ExperimentConfig(steps=0),
])
def test_record_constructors_raise_a_user_error(build):
    with pytest.raises(UserError) as err:
        build()
    assert isinstance(err.value, ValueError) and isinstance(err.value, RecordError)
    assert err.value.errors() and "\n" not in str(err.value)
    assert str(pickle.loads(pickle.dumps(err.value))) == str(err.value)  # crosses worker processes


def test_object_counts_are_checked_before_a_list_is_built():
    start = time.perf_counter()
    for text in ("2000000000 cubes", "99999999999999999999 cubes", "1" + "0" * 10000 + " spheres"):
        with pytest.raises(UserError, match="at most 16"):
            parse_object_counts(text)
    assert time.perf_counter() - start < 1
    assert len(parse_object_counts("016 cubes")) == 16


def test_seed_bounds_and_stored_api_base_is_redacted():
    assert make_config(seed=2**63 - 1).seed == 2**63 - 1
    with pytest.raises(UserError, match="seed"):
        make_config(seed=2**63)
    cfg = make_config(policy_options={"client_options": {"api_base": "http://u:VERYSECRET9@h:1/v1"}})
    assert cfg.policy_options["client_options"]["api_base"] == "http://u:***@h:1/v1"
    assert "VERYSECRET9" not in cfg.model_dump_json()
