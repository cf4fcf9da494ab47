"""The new shapes (issue 12) in PyBullet: bodies at rest, planks bridging, cones, lying cylinders,
too-wide grasps; each outcome compared with the symbolic prediction."""

import pytest

from llmscaffold.core.base.types import Action, ObjectSpec, OutcomeStatus, SceneState, WorldConfig, make_objects
from llmscaffold.physics import World
from llmscaffold.symbolic import EffectModel, SceneGraph
from llmscaffold.symbolic.geometry import resting_pose


def _state(shapes, places):
    objs = make_objects(shapes)
    return SceneState(objects=objs, poses=tuple(resting_pose(o, *p) for o, p in zip(objs, places)))


def _both(state, action, mode="kinematic", seed=0, physics="authors"):
    """(physics relations, physics height, outcome) and the prediction for one action."""
    pred = EffectModel().predict(state, action)
    with World.from_state(state, WorldConfig(objects=state.objects, physics=physics)) as world:
        out = world.execute(action, mode, seed=seed)
    graph = SceneGraph.from_state(out.state_after)
    return set(graph.relation_triples()), graph.tower_height(), out, pred


def _rels(pred):
    return {(("on", "next", "front")[c], s, o) for c, s, o in pred.rels}


def test_every_shape_spawns_at_rest_in_its_canonical_pose():
    with World(WorldConfig(objects=make_objects(["cube", "cylinder", "cone", "plank", "tall_box"]))) as world:
        start = world.reset(3)
        after = world.simulate(1.0)
    drift = max(abs(a - b) for p, q in zip(start.poses, after.poses) for a, b in zip(p.position, q.position))
    assert drift < 2e-3
    assert SceneGraph.from_state(after).relation_triples() == ()


@pytest.mark.parametrize("mode", ["kinematic", "arm"])
def test_plank_across_two_cubes_is_on_both_and_stays(mode):
    state = _state(["cube", "cube", "plank"], [(0.7, -0.055), (0.7, 0.055), (0.9, 0.3)])
    rels, height, out, pred = _both(state, Action(source=2, target=0, position="top"), mode)
    assert out.status is OutcomeStatus.ok and {("on", 2, 0), ("on", 2, 1)} <= rels and height == 2
    assert rels == _rels(pred) and height == pred.tower_height


def test_a_cube_on_a_bridge_over_two_stacks_stays_in_physics_and_prediction():
    # A plank across two 2-cube stacks 15 cm apart: each stack carries its share of a cube put on
    # the plank's middle at its contact patch (the model once put the whole load on one stack).
    objs = make_objects(["cube", "cube", "cube", "cube", "plank", "cube"])
    base = [(0.8, -0.075, 0.4), (0.8, -0.075, 0.45), (0.8, 0.075, 0.4), (0.8, 0.075, 0.45),
            (0.8, 0.0, 0.5), (0.6, 0.3, 0.4)]
    state = SceneState(objects=objs, poses=tuple(resting_pose(o, x, y, base_z=z)
                                                 for o, (x, y, z) in zip(objs, base)))
    rels, height, out, pred = _both(state, Action(source=5, target=4, position="top"))
    assert not out.fell and height == 4 and {("on", 5, 4), ("on", 4, 1), ("on", 4, 3)} <= rels
    assert not pred.fell and pred.tower_height == 4 and rels == _rels(pred)


@pytest.mark.parametrize("mode", ["kinematic", "arm"])
def test_a_cube_on_a_cone_apex_falls(mode):
    state = _state(["cone", "cube"], [(0.7, 0.0), (0.8, 0.3)])
    rels, height, out, pred = _both(state, Action(source=1, target=0, position="top"), mode)
    assert out.fell and height == 1 and rels == set()
    assert pred.fell and pred.tower_height == 1 and _rels(pred) == set()


def test_lying_cylinder_rolls_off_a_cone_and_rests_on_a_cube():
    rolled = _state(["cone", "cylinder"], [(0.7, 0.0), (0.8, 0.3, "lying")])
    rels, height, out, pred = _both(rolled, Action(source=1, target=0, position="top"))
    assert height == 1 and ("on", 1, 0) not in rels and pred.fell and pred.tower_height == 1
    stays = _state(["cube", "cylinder"], [(0.7, 0.0), (0.8, 0.3, "lying")])
    rels, height, out, pred = _both(stays, Action(source=1, target=0, position="top"))
    assert rels == {("on", 1, 0)} == _rels(pred) and height == 2  # a flat top holds it


def test_a_cube_on_a_lying_cylinder_falls():
    state = _state(["cylinder", "cube"], [(0.7, 0.0, "lying"), (0.8, 0.3)])
    rels, height, out, pred = _both(state, Action(source=1, target=0, position="top"))
    assert out.fell and height == 1 and pred.fell and pred.tower_height == 1


@pytest.mark.parametrize("physics", [
    pytest.param("authors", marks=pytest.mark.xfail(strict=True, reason=(
        "a known gap (docs/shapes.md): with the authors' friction 0.5 the plank's low end slides out "
        "on the table, 4 cm further and 17 degrees instead of the predicted 22.6"))),
    "tuned-0.6"])
def test_plank_tipping_over_an_edge_leans_as_predicted(physics):
    state = _state(["cube", "cube", "plank"], [(0.7, 0.0), (0.7, 0.12), (0.9, -0.3)])
    rels, height, out, pred = _both(state, Action(source=2, target=0, position="next"), physics=physics)
    assert ("on", 2, 1) in rels and height == 2
    assert rels == _rels(pred) and height == pred.tower_height
    assert out.state_after.poses[2].orientation[0] == pytest.approx(pred.state_after.poses[2].orientation[0], abs=0.03)


def test_too_wide_grasp_is_a_status_in_every_mode():
    big = ObjectSpec(shape="cube", color="green", size=0.1)
    objs = (ObjectSpec(shape="plank", color="red"), big)
    state = SceneState(objects=objs, poses=(resting_pose(objs[0], 0.7, 0.0), resting_pose(big, 0.8, 0.3)))
    with World.from_state(state) as world:
        for mode in ("kinematic", "arm", "symbolic"):
            out = world.execute(Action(source=1, target=0, position="top"), mode)
            assert out.status is OutcomeStatus.too_wide and out.state_after == state, mode
        # the wide cube is still a target: the plank goes on it
        out = world.execute(Action(source=0, target=1, position="top"), "kinematic", seed=1)
        assert out.status is OutcomeStatus.ok
        assert ("on", 0, 1) in SceneGraph.from_state(out.state_after).relation_triples()
