"""Something let go over the edge of a cone lying on the table, its centre off the cone's
footprint, slips down beside the cone near where it was let go (general_falls._slip_beside), not
beside the column as a fallen object. The state is one the kinematic physics left in
bench/symbolic.py's cone sessions (seed 7), where every release jitter gave the same outcome; the
prediction is checked against a real PyBullet run from a rebuild of the state."""

from __future__ import annotations

import math

from llmscaffold.core.base.types import Action, make_objects
from llmscaffold.symbolic import EffectModel

from symbolic_helpers import outcome_key, posed, world_fixture

OBJECTS = make_objects(["cube"] * 3 + ["cone"] * 2)
CUBE_Q = (1.6e-05, -0.000117, -0.000104, 1.0)
# cone 3 upright on cube 2; cone 4 lies on its side on the table, 19 cm from cube 2 in y
CONE_ON_ITS_SIDE = (((0.5169863, 0.6268845, 0.4249853), CUBE_Q), ((0.5123742, 0.4755355, 0.4249853), CUBE_Q),
                    ((0.8711347, 0.1619677, 0.4249803), (0.00021, -6.9e-06, -9.6e-05, 1.0)),
                    ((0.8757526, 0.1557563, 0.4634648), (0.000127, 2.7e-05, 0.001275, 0.9999992)),
                    ((0.8497422, 0.3535038, 0.4177576), (-0.7591223, -0.3838405, 0.0340023, 0.5246367)))


_key = outcome_key
world = world_fixture(OBJECTS)


def test_a_cube_let_go_over_a_lying_cones_edge_slips_down_beside_it(world):
    state = posed(OBJECTS, CONE_ON_ITS_SIDE)
    action = Action(source=0, target=3, position="next")  # next to cone 3: over cone 4's edge
    pred = EffectModel().predict(state, action)
    for seed in (1, 2):
        world.load(state, seed=0)
        assert _key(world.execute(action, "kinematic", seed=seed).state_after) == _key(pred.state_after)
    x, y, z = pred.state_after.poses[0].position
    assert ("next", 0, 2) in _key(pred.state_after)[0] and math.hypot(x - 0.8758, y - 0.3058) < 0.01  # the release point
