"""World building, determinism (also across processes), rebuilding, bad input, snapshots."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from llmscaffold.core.base.types import (
    Action, OutcomeStatus, Pose, SceneState, UserError, WorldConfig, make_objects,
)
from llmscaffold.physics import World
from llmscaffold.physics import placement as pl
from llmscaffold.symbolic import relations, tower_height
from physics_helpers import on_table_z, scene

ACTIONS = [Action(source=1, target=0, position="top"), Action(source=2, target=3, position="next"),
           Action(source=3, target=0, position="top"), Action(source=4, target=2, position="front")]


def test_reset_places_objects_apart_on_the_table_without_relations():
    config = WorldConfig(objects=make_objects(["cube", "cube", "sphere", "cube"]))
    with World(config) as world:
        for seed in range(8):
            state = world.reset(seed)
            assert [o.shape for o in state.objects] == ["cube", "cube", "sphere", "cube"]
            xy = np.array([p.position[:2] for p in state.poses])
            for i in range(len(xy)):
                assert 0.5 <= xy[i, 0] <= 1.0 and -0.5 <= xy[i, 1] <= 0.5
                assert state.poses[i].position[2] == pytest.approx(on_table_z(state.objects[i]))
                for j in range(i):
                    assert np.hypot(*(xy[i] - xy[j])) >= config.min_spacing
            assert relations(state) == []


def test_same_seed_and_actions_give_identical_states():
    def run() -> list[str]:
        with World() as world:
            ids = [world.reset(11).state_id]
            for a in ACTIONS:
                ids.append(world.execute(a).state_after.state_id)
            return ids

    first = run()
    assert first == run()
    assert len(set(first)) > 3  # the actions really changed the scene
    with World() as world:
        assert world.reset(12).state_id != first[0]


def test_identical_across_processes():
    code = textwrap.dedent("""
        import json
        from llmscaffold.core.base.types import Action
        from llmscaffold.physics import World
        with World() as w:
            w.reset(11)
            for a in [(1, 0, "top"), (2, 3, "next"), (3, 0, "top")]:
                out = w.execute(Action(source=a[0], target=a[1], position=a[2]))
            print(json.dumps(out.state_after.to_minimal()))
    """)
    outs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True, timeout=120).stdout for _ in range(2)]
    assert outs[0] == outs[1]
    with World() as w:
        w.reset(11)
        for a in ACTIONS[:3]:
            state = w.execute(a).state_after
    assert SceneState.from_minimal(json.loads(outs[0])).to_minimal() == state.to_minimal()


def test_two_worlds_in_one_process_do_not_interfere():
    with World() as a, World() as b:
        a.reset(3)
        b.reset(3)
        a.execute(ACTIONS[0])
        out_b = b.execute(ACTIONS[1])
        out_a = a.execute(ACTIONS[1])
        with World() as c:
            c.reset(3)
            c.execute(ACTIONS[0])
            assert c.execute(ACTIONS[1]).state_after == out_a.state_after
        assert out_b.state_after != out_a.state_after


def test_from_state_rebuilds_the_recorded_poses_exactly():
    with World() as world:
        world.reset(5)
        state = world.execute(ACTIONS[0]).state_after
    rebuilt = World.from_state(state)
    assert rebuilt.state().state_id == state.state_id
    for a, b in zip(rebuilt.state().poses, state.poses):
        assert np.allclose(a.to_list(), b.to_list(), atol=1e-9)  # float noise only
    again = World.from_state(state)
    assert rebuilt.execute(ACTIONS[1]).state_after == again.execute(ACTIONS[1]).state_after
    rebuilt.close()
    again.close()


def test_a_seeded_action_depends_on_the_scene_and_seed_only():
    with World() as world:
        state = world.reset(3)
        world.execute(ACTIONS[1])  # history that the seeded action must not see
        world.load(state)
        after_history = world.execute(ACTIONS[0], seed=7)
        world.load(state)
        fresh = world.execute(ACTIONS[0], seed=7)
        world.load(state)
        other = world.execute(ACTIONS[0], seed=8)
        world.load(state)
        rng_before = world.rng.bit_generator.state
        world.execute(ACTIONS[0], seed=7)
        assert world.rng.bit_generator.state == rng_before  # the world's own stream is untouched
        with pytest.raises(UserError, match="non-negative integer"):
            world.execute(ACTIONS[0], seed=-1)
    assert after_history.state_after == fresh.state_after
    # the seed draws the release jitter: another seed releases the cube elsewhere
    assert other.state_after.poses[1].position != fresh.state_after.poses[1].position
    assert {r.kind for r in relations(other.state_after)} == {r.kind for r in relations(fresh.state_after)}


def test_unseeded_actions_draw_from_the_worlds_generator():
    with World() as a, World() as b:
        state = a.reset(3)
        b.load(state)
        a.load(state)
        first, second = a.execute(ACTIONS[0]), b.execute(ACTIONS[0])
        assert first.state_after == second.state_after  # same state, same stream
        a.load(state, seed=5)
        b.load(state, seed=6)
        assert a.execute(ACTIONS[0]).state_after != b.execute(ACTIONS[0]).state_after


def test_kinematic_top_stacks_and_reports_moves():
    with World() as world:
        state = world.reset(2)
        out = world.execute(Action(source=1, target=0, position="top"))
    assert out.status == OutcomeStatus.ok and out.mode == "kinematic"
    assert out.moved == (1,) and not out.fell and out.sim_steps > 0
    assert any(r.kind == "on" and (r.subject, r.object) == (1, 0) for r in relations(out.state_after))
    # the target bears the placed cube without being shoved (settling nudges it by far less than a mm)
    assert np.allclose(out.state_after.poses[0].position, state.poses[0].position, atol=5e-4)


def test_next_and_front_displace_along_y_and_x():
    with World() as world:
        state = world.reset(4)
        t = np.array(state.poses[0].position)
        nxt = np.array(world.execute(Action(source=1, target=0, position="next")).state_after.poses[1].position)
        front = np.array(world.execute(Action(source=2, target=0, position="front")).state_after.poses[2].position)
    assert np.allclose(nxt[:2] - t[:2], (0.0, 0.15), atol=0.01)
    assert np.allclose(front[:2] - t[:2], (0.15, 0.0), atol=0.01)


def test_grasp_takes_the_top_of_the_source_stack():
    st = scene(["cube", "cube", "cube"], [(0.7, 0.0, 0.425), (0.7, 0.0, 0.475), (0.7, 0.35, 0.425)])
    with World.from_state(st) as world:
        out = world.execute(Action(source=0, target=2, position="top"))
    assert out.status == OutcomeStatus.ok and out.moved == (1,)
    assert {(r.kind, r.subject, r.object) for r in relations(out.state_after)} == {("on", 1, 2)}


def test_bad_input_is_an_error_or_a_status():
    with World() as world:
        with pytest.raises(UserError):
            world.state()
        world.reset(0)
        before = world.state()
        out = world.execute(Action(source=0, target=9, position="top"))
        assert out.status == OutcomeStatus.invalid and "range" in out.detail
        assert out.state_after == before
        with pytest.raises(UserError):
            world.execute(ACTIONS[0], mode="teleport")  # type: ignore[arg-type]
        with pytest.raises(UserError):
            world.execute("put red on green")  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        Action(source=1, target=1, position="top")
    with pytest.raises(UserError):
        make_objects(["cube", "pyramid"])
    with pytest.raises(ValueError):
        WorldConfig(objects=make_objects(["cube"]))
    with pytest.raises(UserError):
        World(WorldConfig(min_spacing=0.6)).reset(0)  # 5 objects cannot be 60 cm apart
    st = scene(["cube", "cube"], [(0.7, 0.0, 0.425), (0.7, 0.3, 0.425)])
    with pytest.raises(UserError):
        World.from_state(st, WorldConfig(objects=make_objects(["cube", "sphere"])))


def test_unreachable_and_off_table_come_back_as_statuses():
    st = scene(["cube", "cube", "cube"], [(0.7, 0.0, 0.425), (1.5, 0.9, 0.425), (0.7, 0.3, 0.025)])
    with World.from_state(st) as world:
        for mode in ("kinematic", "arm"):
            out = world.execute(Action(source=0, target=1, position="top"), mode)
            assert out.status == OutcomeStatus.unreachable and out.state_after == st
            out = world.execute(Action(source=2, target=0, position="top"), mode)
            assert out.status == OutcomeStatus.off_table and "blue cube" in out.detail


def test_no_release_beyond_the_table_edge():
    # Next to an object at the table's side edge: the spot is beyond the edge, within reach.
    st = scene(["cube", "cube"], [(0.6, 0.0, 0.425), (0.5, 0.92, 0.425)])
    with World.from_state(st) as world:
        for mode in ("kinematic", "arm"):
            out = world.execute(Action(source=0, target=1, position="next"), mode)
            assert out.status == OutcomeStatus.off_table and "beyond the table" in out.detail
            assert out.state_after == st


def test_judge_reports_objects_newly_off_the_table():
    before = scene(["cube", "cube", "cube"], [(0.7, 0.0, 0.425), (1.59, 0.0, 0.425), (0.7, 0.3, 0.025)])
    after = scene(["cube", "cube", "cube"], [(0.7, 0.0, 0.475), (1.7, 0.0, 0.025), (0.7, 0.3, 0.025)])
    moved, fell, off = pl.judge(before, after, placed=0, release=(0.7, 0.0, 0.476))
    assert off == [1] and moved == (0, 1) and fell  # the floor cube 2 was already there


def test_snapshot_is_a_png():
    with World() as world:
        world.reset(0)
        data = world.snapshot_png("scene.png", width=80, height=60)
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert int.from_bytes(data[16:20], "big") == 80 and int.from_bytes(data[20:24], "big") == 60
    assert open("scene.png", "rb").read() == data
    with World() as world:
        world.reset(0)
        with pytest.raises(UserError):
            world.snapshot_png(width=0)


def test_symbolic_mode_delegates_to_the_effect_model_and_moves_the_world():
    from llmscaffold.symbolic import EffectModel

    with World() as world:
        state = world.reset(6)
        action = Action(source=2, target=1, position="top")
        out = world.execute(action, "symbolic")
        pred = EffectModel().predict(state, action)
        assert out.mode == "symbolic" and out.sim_steps == 0 and out.status == pred.status
        assert out.state_after == pred.state_after and out.moved == pred.moved
        assert world.state().state_id == pred.state_after.state_id
        # Physics continues from the predicted scene.
        nxt = world.execute(Action(source=3, target=1, position="top"))
        assert nxt.status == OutcomeStatus.ok and tower_height(nxt.state_after) == 3


def test_arm_mode_is_deterministic():
    def run() -> str:
        with World() as world:
            world.reset(9)
            world.execute(Action(source=1, target=0, position="top"), "arm")
            return world.execute(Action(source=2, target=3, position="next"), "arm").state_after.state_id

    assert run() == run()


def test_object_sizes_are_configurable_within_the_grippers_range():
    from llmscaffold.core.base.types import ObjectSpec

    objs = (ObjectSpec(shape="cube", color="red", size=0.07), ObjectSpec(shape="cube", color="green", size=0.03),
            ObjectSpec(shape="sphere", color="blue", size=0.06))
    with World(WorldConfig(objects=objs)) as world:
        state = world.reset(1)
        assert state.poses[1].position[2] == pytest.approx(0.415)
        out = world.execute(Action(source=1, target=0, position="top"), "arm")
        assert out.status == OutcomeStatus.ok
        assert out.state_after.poses[1].position[2] == pytest.approx(0.4 + 0.07 + 0.015, abs=3e-3)
    with pytest.raises(UserError):
        World(WorldConfig(objects=(objs[0], ObjectSpec(shape="cube", color="green", size=0.2))))


def test_modes_can_be_mixed_in_one_world():
    with World() as world:
        world.reset(8)
        assert world.execute(Action(source=1, target=0, position="top"), "arm").status == OutcomeStatus.ok
        # The arm hovers over the new stack; a kinematic placement there must not hit it.
        out = world.execute(Action(source=2, target=0, position="top"), "kinematic")
        assert out.status == OutcomeStatus.ok and not out.fell
        assert tower_height(out.state_after) == 3


def test_from_state_refuses_poses_inside_things():
    for xyz, what in ([(0.7, 0.0, 0.425), (0.72, 0.0, 0.425)], "overlap"), \
                     ([(0.7, 0.0, 0.30), (0.7, 0.3, 0.425)], "inside the table"):
        with pytest.raises(UserError, match=what):
            World.from_state(scene(["cube", "cube"], xyz))
    # Resting contact (a hair of penetration) and objects on the floor are fine.
    World.from_state(scene(["cube", "cube"], [(0.7, 0.0, 0.425), (0.7, 0.0, 0.4749)])).close()
    World.from_state(scene(["cube", "cube"], [(0.7, 0.0, 0.425), (1.8, 0.0, 0.025)])).close()


def test_kinematic_settling_stops_early_once_at_rest():
    with World() as world:
        world.reset(2)
        quick = world.execute(Action(source=1, target=0, position="top"))
    assert 0 < quick.sim_steps < 120 and quick.wall_s > 0  # a cube on a cube settles at once
    st = scene(["cube", "sphere"], [(0.7, 0.0, 0.425), (0.75, 0.3, 0.425)])
    with World.from_state(st) as world:
        falling = world.execute(Action(source=0, target=1, position="top"))
    assert falling.sim_steps > quick.sim_steps  # a cube sliding off a sphere takes longer


def test_random_object_order_draws_the_sphere_index_per_seed_colours_by_index():
    given = make_objects(["cube"] * 4 + ["sphere"])
    colours = [o.color for o in given]
    with World(WorldConfig(objects=given, object_order="random")) as world:
        states = [world.reset(seed) for seed in range(40)]
        again = world.reset(7)
    index = [[o.shape for o in s.objects].index("sphere") for s in states]
    assert set(index) == {0, 1, 2, 3, 4}  # 40 draws miss an index with probability < 1e-3
    assert all([o.color for o in s.objects] == colours for s in states)  # red sphere when first
    assert again == states[7]
    with World(WorldConfig(objects=given)) as world:  # fixed: as given
        assert world.reset(3).objects == given
    # a session's state rebuilds with the config that drew it
    config = WorldConfig(objects=given, object_order="random")
    shuffled = next(s for s, i in zip(states, index) if i == 0)
    with World.from_state(shuffled, config) as world:
        assert world.state().objects[0].shape == "sphere"
    with pytest.raises(UserError, match="differ"):
        World.from_state(shuffled, WorldConfig(objects=given))


def test_a_cube_on_the_floor_is_loaded_and_out_of_reach():
    state = SceneState(objects=make_objects(["cube"] * 3), poses=(
        Pose(position=(0.7, 0.0, 0.425)), Pose(position=(0.9, 0.3, 0.425)), Pose(position=(1.65, 0.2, 0.025))))
    with World.from_state(state) as world:
        out = world.execute(Action(source=2, target=0, position="top"), "kinematic", seed=1)
        assert out.status == OutcomeStatus.off_table
        out = world.execute(Action(source=1, target=0, position="top"), "kinematic", seed=1)
        assert out.status == OutcomeStatus.ok and tower_height(out.state_after) == 2
        assert relations(out.state_after)[0].kind == "on"
