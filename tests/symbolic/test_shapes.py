"""The new shapes (issue 12) in the symbolic layer: geometry tables, footprints, supports, stability."""

import math

import numpy as np
import pytest

from llmscaffold.core.base.shapes import rest_orientation
from llmscaffold.core.base.types import (
    Action, ObjectSpec, OutcomeStatus, Pose, SceneState, UserError, make_objects,
)
from llmscaffold.symbolic import EffectModel, SceneGraph, tallest_possible, unsupported
from llmscaffold.symbolic.geometry import extents, resting_pose, settled, shape_table, too_wide

MODEL = EffectModel()


def _state(shapes, places):
    """Objects resting as places say: (x, y) or (x, y, rest) or (x, y, rest, base_z)."""
    objs = make_objects(shapes)
    poses = []
    for o, p in zip(objs, places):
        x, y, rest, base = (*p, None, None, None)[:4] if len(p) < 4 else p
        poses.append(resting_pose(o, x, y, rest=rest) if base is None else resting_pose(o, x, y, rest=rest, base_z=base))
    return SceneState(objects=objs, poses=tuple(poses))


def _rels(pred):
    return {(("on", "next", "front")[c], s, o) for c, s, o in pred.rels}


@pytest.mark.parametrize("shape, names", [
    ("cube", {"upright"}), ("cylinder", {"upright", "lying"}), ("cone", {"upright", "side"}),
    ("plank", {"flat", "on_end"}), ("tall_box", {"upright", "lying"}),
])
def test_stable_poses_from_trimesh_are_the_named_rests(shape, names):
    table = shape_table(shape)
    assert {p.name for p in table.stable} == names  # every stable pose trimesh finds is a named rest
    assert sum(p.probability for p in table.stable) == pytest.approx(1.0)
    assert table.mesh.center_mass == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)  # the pose is the centre of mass
    if shape in ("plank", "tall_box"):  # a long box falls on its long side far more often than on its end
        assert table.stable[0].name in ("flat", "lying")


def test_mass_properties_and_closed_form_extents_match_trimesh():
    plank = shape_table("plank")
    # a 5 x 25 x 5 cm box of 0.1 kg: I_x = m (b^2 + c^2) / 12 about its long-side axis
    assert plank.inertia[0] == pytest.approx(0.1 * (0.25 ** 2 + 0.05 ** 2) / 12)
    from scipy.spatial.transform import Rotation

    for shape in ("cylinder", "cone", "plank", "tall_box"):
        spec = ObjectSpec(shape=shape, color="red")
        hull = shape_table(shape).hull
        for rest in ("upright", "lying", "side", "flat", "on_end"):
            try:
                q = rest_orientation(shape, rest, 0.4)
            except UserError:
                continue
            v = Rotation.from_quat(q).apply(hull)
            ref = (-v[:, 0].min(), v[:, 0].max(), -v[:, 1].min(), v[:, 1].max(), -v[:, 2].min(), v[:, 2].max())
            assert extents(spec, q) == pytest.approx(ref, abs=6e-4)  # 48-facet meshes vs exact circles
    cone = ObjectSpec(shape="cone", color="red")
    assert extents(cone, (0, 0, 0, 1))[4:] == pytest.approx((0.0125, 0.0375))  # centre of mass h/4 up


def test_plank_across_two_cubes_is_on_both_and_stable():
    state = _state(["cube", "cube", "plank"], [(0.7, -0.055), (0.7, 0.055), (0.9, 0.3)])
    pred = MODEL.predict(state, Action(source=2, target=0, position="top"))
    assert pred.status is OutcomeStatus.ok and not pred.fell
    assert {("on", 2, 0), ("on", 2, 1)} <= _rels(pred)
    assert pred.tower_height == 2
    graph = SceneGraph.from_state(pred.state_after)
    assert graph.support_of(2) == 0 and unsupported(pred.state_after) == []


def test_a_cube_on_a_cone_apex_falls_and_nothing_rests_on_a_cone():
    state = _state(["cone", "cube"], [(0.7, 0.0), (0.8, 0.3)])
    pred = MODEL.predict(state, Action(source=1, target=0, position="top"))
    assert pred.fell and pred.tower_height == 1 and _rels(pred) == set()
    assert pred.state_after.poses[1].position[2] == pytest.approx(0.425)  # on the table beside it
    perched = _state(["cone", "cube"], [(0.7, 0.0), (0.7, 0.0, None, 0.45)])
    assert [k for _, k, _ in unsupported(perched)] == ["falls"]
    # the cone itself stands on a cube (its flat base down)
    on_cube = MODEL.predict(_state(["cube", "cone"], [(0.7, 0.0), (0.8, 0.3)]), Action(source=1, target=0, position="top"))
    assert _rels(on_cube) == {("on", 1, 0)} and on_cube.tower_height == 2


def test_lying_cylinder_rolls_off_what_is_not_flat_and_rests_on_a_flat_top():
    # on a cone's apex or on another lying cylinder it rolls off; on a cube's flat top it stays
    for under, rest in (("cone", None), ("cylinder", "lying")):
        state = _state([under, "cylinder"], [(0.7, 0.0, rest), (0.8, 0.3, "lying")])
        pred = MODEL.predict(state, Action(source=1, target=0, position="top"))
        assert pred.fell and pred.tower_height == 1, under
    flat = MODEL.predict(_state(["cube", "cylinder"], [(0.7, 0.0), (0.8, 0.3, "lying")]),
                         Action(source=1, target=0, position="top"))
    assert not flat.fell and _rels(flat) == {("on", 1, 0)}
    # a cube let go on a lying cylinder falls (and the cylinder keeps lying)
    pred = MODEL.predict(_state(["cylinder", "cube"], [(0.7, 0.0, "lying"), (0.8, 0.3)]),
                         Action(source=1, target=0, position="top"))
    assert pred.fell and pred.tower_height == 1
    assert pred.state_after.poses[0].orientation == pytest.approx(rest_orientation("cylinder", "lying"))


def test_centre_of_mass_over_the_support_polygon():
    # a plank let go 15 cm beside a cube lands on the edge of the cube beyond it, its centre of mass
    # past that cube's edge: it tips over the edge and leans, far end on the table (tilted)
    state = _state(["cube", "cube", "plank"], [(0.7, 0.0), (0.7, 0.12), (0.9, -0.3)])
    pred = MODEL.predict(state, Action(source=2, target=0, position="next"))
    assert pred.fell and ("on", 2, 1) in _rels(pred) and pred.tower_height == 2
    x, y, z, w = pred.state_after.poses[2].orientation
    assert abs(x) == pytest.approx(math.sin(0.5 * math.asin(0.05 / 0.13)), abs=0.01)  # tipped about x
    # a cube put on the end of a plank that bridges two cubes: the load stays over the support polygon
    bridge = _state(["cube", "cube", "plank", "cube"], [(0.7, -0.055), (0.7, 0.055), (0.7, 0.0, None, 0.45), (0.5, 0.3)])
    pred = MODEL.predict(bridge, Action(source=3, target=0, position="top"))
    assert not pred.fell and _rels(pred) == {("on", 3, 2), ("on", 2, 0), ("on", 2, 1)} and pred.tower_height == 3


def test_too_wide_objects_come_back_as_a_status():
    big = ObjectSpec(shape="cube", color="green", size=0.1)
    objs = (ObjectSpec(shape="plank", color="red"), big)
    state = SceneState(objects=objs, poses=(resting_pose(objs[0], 0.7, 0.0), resting_pose(big, 0.9, 0.3)))
    pred = MODEL.predict(state, Action(source=1, target=0, position="top"))
    assert pred.status is OutcomeStatus.too_wide and pred.state_after is state and pred.moved == ()
    assert pred.to_outcome().detail == "too wide for the gripper"
    # a plank is 25 cm long but 5 cm across: the gripper closes across it, turned or not
    assert not too_wide(objs[0], rest_orientation("plank", "flat", 0.3))


def test_tilted_objects_settle_flat_and_keep_yaw():
    spec = ObjectSpec(shape="plank", color="red")
    tilt = (math.sin(0.15), 0.0, 0.0, math.cos(0.15))  # 17 degrees about x
    q = settled(spec, tilt)
    assert extents(spec, q) == pytest.approx(extents(spec, (0, 0, 0, 1)), abs=1e-9)
    yawed = rest_orientation("plank", "flat", 0.5)
    assert settled(spec, yawed) is yawed


def test_relations_generalise_and_heights_count_objects():
    # a tall box on a cylinder on a plank: a 3-tower, whatever its metric height
    state = _state(["plank", "cylinder", "tall_box", "cone"],
                   [(0.7, 0.0), (0.7, 0.0, None, 0.45), (0.7, 0.0, None, 0.5), (0.7, 0.3)])
    graph = SceneGraph.from_state(state)
    assert graph.tower_height() == 3 and graph.stacks()[0] == [0, 1, 2]
    assert graph.metric_height() == pytest.approx(0.05 + 0.05 + 0.10)
    assert graph.top_of(0) == 2
    # next / front between different shapes, 15 cm apart at the same level
    side = _state(["plank", "cone", "tall_box"], [(0.7, 0.0), (0.7, 0.15), (0.85, 0.0)])
    assert set(SceneGraph.from_state(side).relation_triples()) == {("next", 1, 0), ("front", 2, 0)}


def test_bad_new_shape_scenes_are_refused():
    objs = make_objects(["cone", "cube"])
    sunk = SceneState(objects=objs, poses=(Pose(position=(0.7, 0.0, 0.405)), Pose(position=(0.9, 0.0, 0.425))))
    with pytest.raises(UserError, match="below the table top"):
        SceneGraph.from_state(sunk)
    inside = SceneState(objects=objs, poses=(resting_pose(objs[0], 0.7, 0.0), Pose(position=(0.7, 0.0, 0.43))))
    with pytest.raises(UserError, match="interpenetrate"):
        SceneGraph.from_state(inside)


def test_tallest_possible_counts_carriers_and_one_crown():
    assert tallest_possible(make_objects(["cube"] * 3 + ["cone", "sphere"])) == 4
    assert tallest_possible(make_objects(["plank", "tall_box", "cylinder"])) == 3


def test_new_shape_predictions_are_deterministic_and_same_as_a_fresh_read():
    rng = np.random.default_rng(3)
    from llmscaffold.physics.scene import spawn_poses

    objs = make_objects(["cube", "cylinder", "cone", "plank", "tall_box"])
    state = SceneState(objects=objs, poses=spawn_poses(rng, objs, 0.15))
    for _ in range(30):
        src = int(rng.integers(5))
        tgt = int(rng.choice([i for i in range(5) if i != src]))
        a = Action(source=src, target=tgt, position=("top", "next", "front")[int(rng.integers(3))])
        p1, p2 = MODEL.predict(state, a), EffectModel().predict(state, a)
        assert p1.state_after == p2.state_after
        fresh = SceneState.from_minimal(p1.state_after.to_minimal())  # read anew: the same relations
        assert SceneGraph.from_state(fresh).relation_triples() == tuple(
            (("on", "next", "front")[c], s, o) for c, s, o in p1.rels)
        state = p1.state_after
