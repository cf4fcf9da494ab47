"""Lying cylinders let go on things: on a lying cylinder up on a cube one rolls off and leaves it
there (general_effect's knock-off is for what is not round); on a tilted top it rolls off, even
with its centre over the top. The states are ones the kinematic physics left in
bench/symbolic.py's lying-cylinder sessions (seed 8), where every release jitter gave the same
outcome; the prediction is checked against a real PyBullet run from a rebuild of the state."""

from __future__ import annotations

import math

from llmscaffold.core.base.types import Action, SceneState, make_objects
from llmscaffold.symbolic import EffectModel

from symbolic_helpers import outcome_key, posed, world_fixture

OBJECTS = make_objects(["cube"] * 3 + ["cylinder"] * 2)
CUBE_Q = (1.6e-05, -0.000117, -0.000131, 1.0)
# cylinder 4 lies on cube 2; cylinder 3 lies on the table, turned
ON_A_CUBE = (((1.2198128, 0.2692938, 0.4249890), (-0.0102799, 0.7070484, 0.0102808, 0.7070156)),
             ((0.8251197, 0.2659260, 0.4249853), CUBE_Q), ((0.9766633, 0.2717320, 0.4249866), CUBE_Q),
             ((1.1695495, 0.2648736, 0.4249813), (0.4613010, 0.5358847, -0.5299418, 0.4681780)),
             ((0.9694107, 0.2685677, 0.4749758), (0.7071533, 0.000389, -6.55e-05, 0.7070602)))

# cube 0 lies tilted (38 degrees) across lying cylinder 3 and cube 2
TILTED_TOP = (((0.7182221, 0.3965720, 0.4723582), (0.000106, -0.3287145, -0.000400, 0.9444293)),
              ((0.5112703, 0.0312020, 0.4249853), CUBE_Q),
              ((0.6790768, 0.4035199, 0.4249878), (-0.000222, -0.7071525, -0.000214, 0.7070610)),
              ((0.7388883, 0.3974799, 0.4249844), (0.5648505, -0.4252474, 0.4252459, 0.5650439)),
              ((0.5711370, -0.4474686, 0.4249887), (0.7071550, -4.9e-08, 8.2e-08, 0.7070586)))


def _state(poses) -> SceneState:
    return posed(OBJECTS, poses)


_key = outcome_key
world = world_fixture(OBJECTS)
# TILTED_TOP was left by a session under the earlier constants (friction 0.6) and stands only there:
# under the authors' 0.5 cube 0 slides off cylinder 3 by itself within a second. The rule is checked
# in the physics the scene came from.
tuned_world = world_fixture(OBJECTS, physics="tuned-0.6")


def test_a_lying_cylinder_let_go_on_one_up_on_a_cube_rolls_off_and_leaves_it(world):
    state = _state(ON_A_CUBE)
    action = Action(source=3, target=4, position="top")
    pred = EffectModel().predict(state, action)
    for seed in (1, 2):
        world.load(state, seed=0)
        out = world.execute(action, "kinematic", seed=seed)
        assert math.dist(out.state_after.poses[4].position, state.poses[4].position) < 0.02
        assert _key(out.state_after) == _key(pred.state_after)
    assert 4 not in pred.moved and ("on", 4, 2) in _key(pred.state_after)[0] and 3 in pred.moved


def test_a_lying_cylinder_let_go_on_a_tilted_top_rolls_off(tuned_world):
    state = _state(TILTED_TOP)
    action = Action(source=4, target=3, position="top")  # onto cube 0, which lies on cylinder 3
    pred = EffectModel().predict(state, action)
    for seed in (1, 2):
        tuned_world.load(state, seed=0)
        assert _key(tuned_world.execute(action, "kinematic", seed=seed).state_after) == _key(pred.state_after)
    assert pred.fell and ("on", 4, 0) not in _key(pred.state_after)[0]
