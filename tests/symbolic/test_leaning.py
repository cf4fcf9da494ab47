"""Planks in bench/symbolic.py's plank sessions (symbolic/leaning.py, general_effect): what leans
on the grasped object drops flat, a leaning plank with its low end on the table carries a load,
and what is let go on one meets its tilted top; a cube let go tilted lands on its low edge and
pivots flat about it; a plank let go over the corners of two cubes tips off next to them; a plank
tipping over an edge leans down onto the top under its far end. Each scene is a state the
kinematic physics left in those sessions (3 cubes + 2 planks, seeds 7-9), where every release
jitter gave the same outcome; the prediction is checked against a real PyBullet run from a
rebuild of the state."""

from __future__ import annotations

from llmscaffold.core.base.types import Action, SceneState, make_objects
from llmscaffold.symbolic import EffectModel
from llmscaffold.symbolic.geometry import rotation

from symbolic_helpers import outcome_key, posed, world_fixture

OBJECTS = make_objects(["cube"] * 3 + ["plank"] * 2)
CUBE_Q = (1.6e-05, -0.000117, -7.8e-05, 1.0)

# plank 3 leans on plank 4 (the same tilt), plank 4 on cube 0, their low ends on the table
TWO_LEANING = (((0.7608176, 0.0104643, 0.4249866), CUBE_Q), ((0.8959990, 0.2027544, 0.4249853), CUBE_Q),
               ((0.8379867, -0.3588255, 0.4249853), CUBE_Q),
               ((0.7668713, 0.1796221, 0.4711384), (-0.1961315, 1.92e-05, -0.000338, 0.9805775)),
               ((0.7667773, 0.0265957, 0.4807495), (-0.1961336, 9.04e-05, -3.6e-05, 0.9805772)))
# plank 3 leans on plank 4 (flat on the table)
ONE_LEANING = (((0.5772599, 0.4561461, 0.4249849), CUBE_Q), ((0.5797842, -0.3486010, 0.4249849), CUBE_Q),
               ((0.7618706, -0.0643068, 0.4249849), CUBE_Q),
               ((0.9173883, -0.0595929, 0.4593438), (-0.1433080, 6.08e-05, -0.000391, 0.9896781)),
               ((0.9027037, -0.2410386, 0.4249853), (-5.6e-06, 7.94e-05, -0.000167, 1.0)))
# plank 3 leans on cube 0
ON_A_CUBE = (((0.7368569, 0.0845191, 0.4249821), CUBE_Q), ((0.8183241, -0.2456453, 0.4249850), CUBE_Q),
             ((0.5879204, 0.2345848, 0.4249850), CUBE_Q),
             ((0.7360879, 0.2297652, 0.4501530), (-0.1037544, -0.000122, 0.000379, 0.9946029)),
             ((0.9241957, -0.4858231, 0.4249840), (2.3e-07, -0.000149, -1.0e-05, 1.0)))

# cube 0 lies tilted on plank 4, which leans on cube 2
TILTED_CUBE = (((0.6426461, -0.0663051, 0.5032127), (-0.2296181, 0.000594, 0.001235, 0.9732798)),
               ((0.7885097, -0.1373046, 0.4249853), CUBE_Q), ((0.6343946, -0.1524211, 0.4249744), CUBE_Q),
               ((0.6277372, 0.0808791, 0.4567675), (-0.1318085, 0.00022, 0.001377, 0.9912742)),
               ((0.6352949, -0.1281149, 0.4782530), (-0.2296794, 2.1e-05, 0.001153, 0.9732657)))

# plank 3 leans on cube 2; cubes 0 and 1 side by side, 15 cm apart
TWO_CORNERS = (((0.8664139, -0.4488228, 0.4249853), CUBE_Q), ((0.8688528, -0.2936194, 0.4249853), CUBE_Q),
               ((0.6710219, -0.2537430, 0.4249889), CUBE_Q),
               ((0.6713002, -0.3020328, 0.4678552), (0.1810700, -6.37e-05, 0.000151, 0.9834702)),
               ((0.5236294, -0.2598683, 0.4249842), (2.4e-07, -0.000144, 4.8e-05, 1.0)))

# cube 0 (on its side) stands on plank 4 at one end; plank 3 flat on the table elsewhere
CUBE_ON_A_PLANK = (((0.9443035, 0.0696044, 0.4749530), (-0.7071191, 0.000123, -0.000575, 0.7070942)),
                   ((0.7347235, 0.3973802, 0.4249853), CUBE_Q), ((0.8882452, 0.5474147, 0.4249831), CUBE_Q),
                   ((0.7416584, 0.5502493, 0.4249843), (2.3e-07, -0.000143, -1.1e-05, 1.0)),
                   ((0.9498787, 0.0080035, 0.4249717), (-9.5e-07, -0.000444, 0.000172, 1.0)))


def _state(poses) -> SceneState:
    return posed(OBJECTS, poses)


_key = outcome_key
world = world_fixture(OBJECTS)
# TWO_LEANING and ONE_LEANING were left by sessions under the earlier constants (friction 0.6), and
# hold only there: under the authors' 0.5 plank 3 slides down plank 4 by itself (TWO_LEANING is not
# at rest), and a cube let go on a plank leaning 16.5 degrees slides off it, which the model does not
# follow (docs/shapes.md, known gaps). Their rules are checked in the physics they came from.
tuned_world = world_fixture(OBJECTS, physics="tuned-0.6")


def _check(world, poses, action: Action):
    """The prediction and the physics (two release jitters) agree; returns the prediction."""
    state = _state(poses)
    pred = EffectModel().predict(state, action)
    for seed in (1, 2):
        world.load(state, seed=0)
        assert _key(world.execute(action, "kinematic", seed=seed).state_after) == _key(pred.state_after)
    return pred


def _tilt(q) -> float:
    """|cos| of the angle between the plank's thin (vertical when flat) axis and the vertical."""
    return abs(rotation(q)[2][2])


def test_a_plank_leaning_on_the_grasped_one_drops_flat_and_carries_it(tuned_world):
    # plank 4 (under plank 3) goes next to cube 0: plank 3 falls flat to the table, plank 4 lands on it
    pred = _check(tuned_world, TWO_LEANING, Action(source=4, target=0, position="next"))
    after = pred.state_after.poses
    assert _tilt(after[3].orientation) > 0.9999 and 3 in pred.moved and pred.fell
    assert ("on", 4, 3) in _key(pred.state_after)[0]


def test_a_load_on_a_leaning_plank_whose_low_end_is_on_the_table_stays(tuned_world):
    # cube 2 put on plank 3, which leans on plank 4: the table holds its low end, nothing falls
    pred = _check(tuned_world, ONE_LEANING, Action(source=2, target=3, position="top"))
    assert not pred.fell and _key(pred.state_after) == ((("on", 2, 3), ("on", 3, 4)), 3)


def test_what_is_let_go_over_a_leaning_plank_meets_its_tilted_top(world):
    # plank 4 put next to plank 3 lands on plank 3's top where it is, not at its highest point
    pred = _check(world, ON_A_CUBE, Action(source=4, target=3, position="next"))
    assert ("on", 4, 3) in _key(pred.state_after)[0]


def test_a_cube_let_go_tilted_pivots_flat_about_its_low_edge_and_off_an_edge(world):
    # cube 0 (tilted 27 degrees) let go 15 mm off cube 1's centre: flat, its centre 14 mm further out,
    # over the edge: it falls off (upright it would have stayed)
    pred = _check(world, TILTED_CUBE, Action(source=0, target=2, position="front"))
    assert pred.fell and ("on", 0, 1) not in _key(pred.state_after)[0]


def test_a_plank_let_go_over_the_corners_of_two_cubes_tips_off_next_to_them(world):
    # plank 4 put in front of plank 3 overlaps cubes 0 and 1 by millimetres: it tips off them and
    # lands just clear, in front of plank 3 (not beside a column, out of every relation)
    pred = _check(world, TWO_CORNERS, Action(source=4, target=3, position="front"))
    assert pred.fell and ("front", 4, 3) in _key(pred.state_after)[0]


def test_a_plank_tipping_over_an_edge_leans_down_onto_a_lower_top_under_its_far_end(world):
    # plank 3 put on plank 4 meets cube 0 first and tips over its edge: its far end comes down on
    # plank 4 (5 cm under the cube's top, about 18 degrees), not on the table (38)
    pred = _check(world, CUBE_ON_A_PLANK, Action(source=3, target=4, position="top"))
    assert 0.94 < _tilt(pred.state_after.poses[3].orientation) < 0.96  # cos 18 degrees: 0.951
