"""The shared types: validation, sentences, content hashes."""

import json
import math

import pytest

from llmscaffold.core.base.shapes import parse_object_counts, rest_orientation
from llmscaffold.core.base.types import Action, ObjectSpec, Pose, SceneState, UserError, make_objects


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
        ObjectSpec(shape="pyramid", color="red")


def test_orientation_must_be_a_rotation_and_is_normalised():
    with pytest.raises(UserError, match="non-zero norm"):
        SceneState.from_minimal({"objects": [{"shape": "cube", "color": "red"}], "poses": [[0.6, 0, 0.425, 0, 0, 0, 0]]})
    p = Pose(position=(0.6, 0.0, 0.425), orientation=(0.0, 0.0, 0.0, 2.0))
    assert p.orientation == (0.0, 0.0, 0.0, 1.0)


def test_cube_and_sphere_json_and_hash_unchanged_by_new_shapes():
    # content hashes of stored states, suites and records depend on these bytes
    objs = make_objects(["cube"] * 4 + ["sphere"])
    poses = tuple(Pose(position=(0.6 + 0.07 * i, -0.1 * i, 0.425), orientation=(0, 0, 0.1 * i, 1)) for i in range(5))
    state = SceneState(objects=objs, poses=poses)
    assert state.state_id == "f89e9f43eec0621c"  # as computed before the new shapes existed
    assert json.dumps(objs[4].model_dump()) == '{"shape": "sphere", "color": "black", "size": 0.05, "mass": 0.1}'
    assert SceneState.from_minimal(json.loads(json.dumps(state.to_minimal()))) == state


def test_new_shapes_names_sizes_and_parsing():
    objs = parse_object_counts("3 cubes + 1 cone + 1 plank")
    assert [o.shape for o in objs] == ["cube"] * 3 + ["cone", "plank"]
    assert [o.name for o in make_objects(["cylinder", "cone", "plank", "tall_box"])] == [
        "red cylinder", "green cone", "blue plank", "purple tall box"]
    assert [o.shape for o in parse_object_counts("2 tall boxes, cylinder, 1 tall_box")] == ["tall_box"] * 2 + [
        "cylinder", "tall_box"]
    plank, tall = make_objects(["plank", "tall_box"])
    assert plank.half_extents == pytest.approx((0.025, 0.125, 0.025))  # the authors' long box
    assert tall.half_extents == pytest.approx((0.025, 0.025, 0.05))
    assert all(o.mass == 0.1 for o in objs)
    with pytest.raises(UserError, match="unknown shape 'pyramid'.*tall box"):
        parse_object_counts("1 cube + 1 pyramid")


def test_objects_text_names_plurals():
    from llmscaffold.core.config import ExperimentConfig

    cfg = ExperimentConfig(objects="3 cubes + 2 tall boxes + 1 cone")
    assert cfg.objects_text() == "3 cubes + 2 tall boxes + 1 cone"


def test_rest_orientations():
    # a plank flat at a quarter turn is the authors' rotated long box; a lying cylinder's axis is horizontal
    q = rest_orientation("plank", "flat", math.pi / 2)
    assert q == pytest.approx((0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)))
    x, y, z, w = rest_orientation("cylinder", "lying")
    axis_z = 1 - 2 * (x * x + y * y)  # world z of the body's z axis
    assert abs(axis_z) < 1e-12
    assert rest_orientation("cube") == (0.0, 0.0, 0.0, 1.0)
    with pytest.raises(UserError, match="rests as upright, lying"):
        rest_orientation("cylinder", "on_end")
