"""Relations, stacks and tower heights read from poses."""

from __future__ import annotations

import math

import networkx as nx
import pytest

from llmscaffold.core.base.types import ObjectSpec, Pose, SceneState, UserError
from llmscaffold.symbolic import SceneGraph, relations, tower_height, validate_state

from symbolic_helpers import Z1, level, scene, spread


def triples(state):
    return SceneGraph.from_state(state).relation_triples()


def test_lone_objects_have_height_one_and_no_relations():
    g = SceneGraph.from_state(spread(["cube", "cube", "sphere"]))
    assert g.tower_height() == 1
    assert g.relations() == []
    assert g.stacks() == [[0], [1], [2]]
    assert g.heights() == {0: 1, 1: 1, 2: 1}


def test_three_stack_reads_bottom_to_top():
    s = scene(["cube"] * 4, [(0.7, 0.0, level(2)), (0.7, 0.0, Z1), (0.9, 0.3, Z1), (0.7, 0.0, level(3))])
    g = SceneGraph.from_state(s)
    assert g.stacks() == [[1, 0, 3], [2]]
    assert g.tower_height() == 3
    assert g.heights() == {0: 2, 1: 1, 2: 1, 3: 3}
    assert g.top_of(1) == 3 and g.top_of(0) == 3 and g.top_of(2) == 2
    assert g.base_of(3) == 1 and g.support_of(1) is None and g.support_of(0) == 1
    assert triples(s) == (("on", 0, 1), ("on", 3, 0))


def test_next_and_front_directions():
    s = scene(["cube"] * 3, [(0.7, 0.0, Z1), (0.7, 0.15, Z1), (0.85, 0.0, Z1)])
    assert triples(s) == (("next", 1, 0), ("front", 2, 0))
    # the same positions seen from the other side are not relations of the other kind
    assert ("next", 0, 1) not in triples(s)


def test_next_needs_same_level():
    s = scene(["cube"] * 3, [(0.7, 0.0, Z1), (0.7, 0.15, level(2)), (0.7, 0.15, Z1)])
    assert triples(s) == (("on", 1, 2), ("next", 2, 0))


def test_far_or_oblique_objects_are_not_next():
    for dx, dy in ((0.0, 0.25), (0.0, 0.08), (0.06, 0.15)):
        s = scene(["cube"] * 2, [(0.7, 0.0, Z1), (0.7 + dx, dy, Z1)])
        assert triples(s) == (), (dx, dy)


def test_offset_and_tilted_objects_still_read_as_on():
    tilt = (math.sin(0.05), 0.0, 0.0, math.cos(0.05))  # 0.1 rad about x
    s = scene(["cube"] * 2, [(0.7, 0.0, Z1), (0.715, -0.01, level(2) + 0.003)], [(0, 0, 0, 1), tilt])
    assert triples(s) == (("on", 1, 0),)


def test_sphere_on_cube_is_on():
    s = scene(["cube", "sphere"], [(0.7, 0.0, Z1), (0.7, 0.0, level(2))])
    assert tower_height(s) == 2
    assert [r.sentence(s.objects) for r in relations(s)] == ["the green sphere is stacked on the red cube."]


def test_a_bridge_is_on_both_supports_and_stacks_on_the_nearer():
    # a cube bridging two lower cubes touches both (the authors' relations say so); its stack
    # and level follow the primary support, the nearer one
    s = scene(["cube"] * 3, [(0.70, 0.0, Z1), (0.75, 0.0, Z1), (0.735, 0.0, level(2))])
    on = [t for t in triples(s) if t[0] == "on"]
    assert on == [("on", 2, 0), ("on", 2, 1)]
    g = SceneGraph.from_state(s)
    assert g.support_of(2) == 1 and g.stacks() == [[0], [1, 2]] and g.tower_height() == 2
    assert [r.sentence(s.objects) for r in relations(s)] == [
        "the blue cube is stacked on the red cube.", "the blue cube is stacked on the green cube."]


def test_graph_is_networkx_with_kinds():
    s = scene(["cube"] * 3, [(0.7, 0.0, Z1), (0.7, 0.0, level(2)), (0.7, 0.15, Z1)])
    g = SceneGraph.from_state(s).graph
    assert isinstance(g, nx.DiGraph)
    assert g.nodes[1]["color"] == "green" and g.nodes[1]["shape"] == "cube"
    assert g.edges[1, 0]["kind"] == "on" and g.edges[2, 0]["kind"] == "next"
    assert g.number_of_edges() == 2


@pytest.mark.parametrize(
    "xyz, message",
    [
        ([(0.7, 0.0, Z1), (0.72, 0.0, Z1)], "interpenetrate"),
        ([(0.7, 0.0, 0.30), (0.9, 0.0, Z1)], "below the table"),
    ],
)
def test_impossible_scenes_are_refused(xyz, message):
    with pytest.raises(UserError, match=message):
        validate_state(scene(["cube", "cube"], xyz))


def test_nan_pose_and_unknown_shape_are_refused():
    good = scene(["cube", "cube"], [(0.7, 0.0, Z1), (0.9, 0.0, Z1)])
    nan = Pose.model_construct(position=(float("nan"), 0.0, Z1), orientation=(0.0, 0.0, 0.0, 1.0))
    with pytest.raises(UserError, match="non-finite"):
        SceneGraph.from_state(SceneState.model_construct(objects=good.objects, poses=(nan, good.poses[1])))
    blob = ObjectSpec.model_construct(shape="pyramid", color="red", size=0.05, mass=0.1)
    with pytest.raises(UserError, match="unknown shape 'pyramid'"):
        SceneGraph.from_state(SceneState.model_construct(objects=(blob, good.objects[1]), poses=good.poses))


def test_bad_index_is_a_user_error():
    g = SceneGraph.from_state(spread(["cube", "cube"]))
    with pytest.raises(UserError, match="out of range"):
        g.top_of(5)
