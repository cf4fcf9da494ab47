"""The world behaves as the paper's: towers stand, spheres sit on cubes, cubes slide off spheres."""

from __future__ import annotations

import numpy as np
import pytest

from llmscaffold.core.base.types import Action, OutcomeStatus, WorldConfig, make_objects
from llmscaffold.physics import World
from llmscaffold.symbolic import relations, tower_height
from physics_helpers import scene, tower


def _on(state, a: int, b: int) -> bool:
    return any(r.kind == "on" and (r.subject, r.object) == (a, b) for r in relations(state))


def test_a_five_cube_tower_stands_still():
    st = tower(5)
    with World.from_state(st) as world:
        after = world.simulate(2.0)
    drift = max(np.linalg.norm(np.subtract(a.position, b.position)) for a, b in zip(st.poses, after.poses))
    assert drift < 1e-3
    assert tower_height(after) == 5


@pytest.mark.parametrize("seed", [0, 1])
def test_kinematic_actions_build_a_five_tower_that_stays(seed):
    with World() as world:
        world.reset(seed)
        for src in (1, 2, 3, 4):
            out = world.execute(Action(source=src, target=0, position="top"))
            assert out.status == OutcomeStatus.ok and not out.fell
        assert tower_height(out.state_after) == 5
        assert tower_height(world.simulate(2.0)) == 5


@pytest.mark.parametrize("seed", range(4))
def test_a_sphere_placed_on_a_cube_stays_on_top(seed):
    st = scene(["cube", "sphere"], [(0.7, 0.0, 0.425), (0.75, 0.3, 0.425)])
    with World.from_state(st, seed=seed) as world:
        out = world.execute(Action(source=1, target=0, position="top"))
        assert out.status == OutcomeStatus.ok and not out.fell
        assert _on(out.state_after, 1, 0)
        assert _on(world.simulate(2.0), 1, 0)


@pytest.mark.parametrize("seed", range(4))
def test_a_cube_placed_on_a_sphere_falls_off(seed):
    st = scene(["cube", "sphere"], [(0.7, 0.0, 0.425), (0.75, 0.3, 0.425)])
    with World.from_state(st, seed=seed) as world:
        out = world.execute(Action(source=0, target=1, position="top"))
    assert out.status in (OutcomeStatus.ok, OutcomeStatus.off_table)
    assert out.fell and not _on(out.state_after, 0, 1)
    assert tower_height(out.state_after) == 1


def test_the_arm_stacks_a_sphere_on_a_cube():
    st = scene(["cube", "sphere"], [(0.7, 0.0, 0.425), (0.75, 0.3, 0.425)])
    with World.from_state(st) as world:
        out = world.execute(Action(source=1, target=0, position="top"), "arm")
        assert out.status == OutcomeStatus.ok and out.mode == "arm" and not out.fell
        assert _on(out.state_after, 1, 0)
        assert _on(world.simulate(1.0), 1, 0)


def test_a_cube_placed_by_the_arm_on_a_sphere_falls_off():
    st = scene(["cube", "sphere"], [(0.7, 0.0, 0.425), (0.75, 0.3, 0.425)])
    with World.from_state(st) as world:
        out = world.execute(Action(source=0, target=1, position="top"), "arm")
    assert out.status in (OutcomeStatus.ok, OutcomeStatus.off_table)
    assert out.fell and not _on(out.state_after, 0, 1)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3))
def test_the_arm_builds_a_five_tower(seed):
    with World() as world:
        world.reset(seed)
        for src in (1, 2, 3, 4):
            out = world.execute(Action(source=src, target=0, position="top"), "arm")
            assert out.status == OutcomeStatus.ok, out.detail
        assert tower_height(out.state_after) == 5
        assert tower_height(world.simulate(2.0)) == 5


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(4))
def test_arm_sphere_and_cube_semantics_over_seeds(seed):
    config = WorldConfig(objects=make_objects(["cube", "cube", "sphere"]))
    with World(config) as world:
        world.reset(seed)
        out = world.execute(Action(source=2, target=0, position="top"), "arm")
        assert out.status == OutcomeStatus.ok and _on(out.state_after, 2, 0)
        # Grasping the bottom cube takes the sphere on top of it.
        out = world.execute(Action(source=0, target=1, position="top"), "arm")
        assert out.status == OutcomeStatus.ok and _on(out.state_after, 2, 1)
        out = world.execute(Action(source=0, target=2, position="top"), "arm")
        assert not _on(out.state_after, 0, 2)


@pytest.mark.slow
def test_a_ten_cube_tower_stands_with_the_default_solver():
    config = WorldConfig(objects=make_objects(["cube"] * 10))
    st = tower(10)
    with World.from_state(st, config) as world:
        after = world.simulate(3.0)
    assert tower_height(after) == 10
    assert max(np.linalg.norm(np.subtract(a.position, b.position))
               for a, b in zip(st.poses, after.poses)) < 5e-3


def test_resting_objects_do_not_creep():
    with World() as world:
        world.reset(0)
        for src in (1, 2):
            world.execute(Action(source=src, target=0, position="top"))
        before = world.state()
        after = world.simulate(3.0)
    assert max(np.linalg.norm(np.subtract(a.position, b.position))
               for a, b in zip(before.poses, after.poses)) < 1e-3
