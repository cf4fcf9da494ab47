"""The shared types: validation, sentences, content hashes."""

import pytest

from llmscaffold.core.types import (
    Action, ObjectSpec, Pose, SceneState, UserError, make_objects, parse_object_counts,
)


def _state(dx: float = 0.0) -> SceneState:
    objs = make_objects(["cube", "cube", "sphere"])
    poses = tuple(Pose(position=(0.6 + 0.2 * i + dx, 0.0, 0.425)) for i in range(3))
    return SceneState(objects=objs, poses=poses)


def test_colours_follow_creation_order():
    objs = make_objects(["cube"] * 4 + ["sphere"])
    assert [o.name for o in objs] == ["red cube", "green cube", "blue cube", "purple cube", "black sphere"]


def test_parse_object_counts():
    assert [o.shape for o in parse_object_counts("4 cubes + 1 sphere")] == ["cube"] * 4 + ["sphere"]
    with pytest.raises(UserError, match="unknown shape 'pyramid'"):
        parse_object_counts("2 pyramids")


def test_action_sentence_and_validation():
    objs = make_objects(["cube", "cube", "sphere"])
    assert Action(source=1, target=0, position="top").sentence(objs) == "Put the green cube on top of the red cube"
    assert Action(source=2, target=0, position="front").sentence(objs) == "Put the blue sphere in front of the red cube"
    with pytest.raises(ValueError, match="different"):
        Action(source=1, target=1, position="top")
    with pytest.raises(UserError, match="out of range"):
        Action(source=5, target=0, position="top").check(3)


def test_state_hash_stable_and_content_sensitive():
    assert _state().state_id == _state().state_id
    assert _state().state_id == _state(1e-7).state_id  # float noise below resolution
    assert _state().state_id != _state(0.01).state_id


def test_state_minimal_round_trip_and_errors():
    s = _state()
    assert SceneState.from_minimal(s.to_minimal()) == s
    with pytest.raises(UserError, match="unknown colour"):
        SceneState.from_minimal({"objects": [{"shape": "cube", "color": "mauve"}], "poses": [[0, 0, 0]]})
    with pytest.raises(UserError):
        SceneState.from_minimal({"objects": [], "poses": [[0, 0]]})
    with pytest.raises(UserError, match="finite"):
        SceneState.from_minimal({"objects": [{"shape": "cube", "color": "red"}], "poses": [[float("nan"), 0, 0]]})


def test_unknown_shape_rejected():
    with pytest.raises(ValueError):
        ObjectSpec(shape="cone", color="red")


def test_orientation_must_be_a_rotation_and_is_normalised():
    with pytest.raises(UserError, match="non-zero norm"):
        SceneState.from_minimal({"objects": [{"shape": "cube", "color": "red"}], "poses": [[0.6, 0, 0.425, 0, 0, 0, 0]]})
    p = Pose(position=(0.6, 0.0, 0.425), orientation=(0.0, 0.0, 0.0, 2.0))
    assert p.orientation == (0.0, 0.0, 0.0, 1.0)
