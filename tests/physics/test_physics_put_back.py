"""World.put_back: the objects moved back to a state's poses give, step for step, what a fresh load gives."""

from __future__ import annotations

import pytest

from llmscaffold.core.base.types import Action
from llmscaffold.evals.suites.generated import load_generated
from llmscaffold.physics import World

from physics_helpers import tower

ACTIONS = [Action(source=s, target=t, position=p) for s, t, p in
           ((3, 0, "top"), (4, 2, "top"), (0, 4, "next"), (3, 4, "top"), (4, 0, "front"), (2, 3, "top"))]


def _fresh(state, action, seed):
    with World.from_state(state) as world:
        return world.execute(action, "kinematic", seed=seed).state_after


@pytest.mark.parametrize("sid", ["gen-plank-bridge-v1", "gen-lying-cylinder-v1", "gen-offset-topple-v1"])
def test_put_back_is_bit_for_bit_a_fresh_load(sid):
    items = load_generated(sid).items[:3]
    world = World.from_state(items[0].state)
    try:
        for item in items:
            for k, action in enumerate(item.candidates):
                world.put_back(item.state)  # after an earlier action, and after another item's scene
                got = world.execute(action, "kinematic", seed=k).state_after
                assert got.poses == _fresh(item.state, action, k).poses, (item.id, action)
    finally:
        world.close()


def test_put_back_after_a_fall_forgets_the_contacts():
    # the plain move (no filter reset) keeps contact caches: a tower knocked over and put back
    # then stands differently from a fresh load; put_back must not
    state = tower(3, extra=[("sphere", (0.75, 0.2, 0.425)), ("cube", (0.6, -0.2, 0.425))])
    world = World.from_state(state)
    try:
        for seed, action in enumerate(ACTIONS):
            world.put_back(state)
            assert world.state().poses == state.poses
            assert world.execute(action, "kinematic", seed=seed).state_after.poses == \
                _fresh(state, action, seed).poses, action
    finally:
        world.close()


def test_put_back_loads_where_it_cannot_move():
    state = tower(2, extra=[("sphere", (0.75, 0.2, 0.425))])
    other = tower(3)
    with World.from_state(state) as world:
        world.put_back(other)  # other objects: a load
        assert world.state().objects == other.objects and world.state().poses == other.poses
        world.show_arm()
        world.put_back(other)  # with the arm loaded: a load, which drops the arm
        assert world._robot is None and world.state().poses == other.poses
        world.put_back(other)
        assert world.seed == int(other.state_id, 16)  # the world's Generator reseeded as load does


def test_put_back_of_rolled_poses_loads_and_still_matches():
    # a session's states: a cylinder that rolled has an arbitrary quaternion, which PyBullet can
    # store a bit differently when moved than when made; put_back then loads
    import numpy as np

    from llmscaffold.core.base.types import SceneState, WorldConfig, make_objects
    from llmscaffold.physics.world import _resets_as_created
    from llmscaffold.symbolic.geometry import resting_pose

    objects = make_objects(["cube"] * 3 + ["cylinder"] * 2)
    rng = np.random.default_rng(8)
    rolled = 0
    with World(WorldConfig(objects=objects)) as session, World(WorldConfig(objects=objects)) as probe:
        spawn = session.reset(80_001)
        state = session.load(SceneState(objects=objects, poses=tuple(
            resting_pose(o, *p.position[:2], rest="lying") if o.shape == "cylinder" else p
            for o, p in zip(objects, spawn.poses))))
        for step in range(12):
            src = int(rng.integers(5))
            action = Action(source=src, target=int(rng.choice([i for i in range(5) if i != src])),
                            position=("top", "next", "front")[int(rng.integers(3))])
            rolled += not all(_resets_as_created(p.orientation) for p in state.poses)
            probe.put_back(state)
            got = probe.execute(action, "kinematic", seed=step).state_after
            assert got.poses == _fresh(state, action, step).poses, (step, action)
            state = session.execute(action, "kinematic").state_after
    assert rolled >= 6  # most of the states put back had moved, rolled objects


def test_put_back_of_quarter_turned_rests_moves_bit_for_bit():
    # the authors' rotated long box (a plank turned 90 degrees) and a lying cylinder turned 90
    # degrees: put_back moves them (no load) and goes on as a fresh load does
    import math

    from llmscaffold.core.base.types import SceneState, make_objects
    from llmscaffold.physics.world import _resets_as_created
    from llmscaffold.symbolic.geometry import resting_pose

    objects = make_objects(["cube", "cube", "plank", "cylinder", "sphere"])
    poses = (resting_pose(objects[0], 0.7, -0.2), resting_pose(objects[1], 0.7, 0.2),
             resting_pose(objects[2], 0.9, 0.0, rest="flat", yaw=math.pi / 2),
             resting_pose(objects[3], 0.55, 0.3, rest="lying", yaw=math.pi / 2), resting_pose(objects[4], 0.55, -0.3))
    state = SceneState(objects=objects, poses=poses)
    assert all(_resets_as_created(p.orientation) for p in poses) and poses[2].orientation != (0.0, 0.0, 0.0, 1.0)
    with World.from_state(state) as world:
        world.load = lambda *a, **k: pytest.fail("put_back loaded")  # moved, not made again
        for seed, action in enumerate([Action(source=2, target=0, position="top"), Action(source=0, target=3, position="top"),
                                       Action(source=4, target=2, position="top"), Action(source=3, target=1, position="next")]):
            world.put_back(state)
            got = world.execute(action, "kinematic", seed=seed).state_after
            assert got.poses == _fresh(state, action, seed).poses, action
