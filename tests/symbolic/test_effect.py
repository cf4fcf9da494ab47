"""Each rule of the symbolic effect model."""

from __future__ import annotations

import pytest

from llmscaffold.core.base.types import Action, OutcomeStatus, TABLE_TOP_Z, UserError
from llmscaffold.symbolic import EffectModel, SceneGraph
from llmscaffold.symbolic.scene import analyse, layout_of

from symbolic_helpers import Z1, level, scene, spread

MODEL = EffectModel()


def act(s, t, p="top"):
    return Action(source=s, target=t, position=p)


def test_top_stacks_on_the_target():
    s = spread(["cube", "cube", "cube"])
    p = MODEL.predict(s, act(1, 0))
    assert p.status is OutcomeStatus.ok and not p.fell and not p.noop
    assert p.moved == (1,) and p.grasped == 1
    assert p.tower_height == 2 == p.heights
    assert p.state_after.poses[1].position == pytest.approx((0.55, -0.40, level(2)))
    assert SceneGraph.from_state(p.state_after).relation_triples() == (("on", 1, 0),)


def test_grasp_takes_the_top_of_the_source_stack():
    s = scene(["cube"] * 3, [(0.7, 0.0, Z1), (0.7, 0.0, level(2)), (0.95, 0.3, Z1)])
    p = MODEL.predict(s, act(0, 2))  # aim at the bottom cube: the gripper meets the top one
    assert p.grasped == 1 and p.moved == (1,)
    assert p.state_after.poses[0] == s.poses[0]
    assert [t for t in p.rels if t[0] == 0] == [(0, 1, 2)]


def test_release_lands_on_top_of_the_target_stack():
    s = scene(["cube"] * 3, [(0.7, 0.0, Z1), (0.7, 0.0, level(2)), (0.95, 0.3, Z1)])
    p = MODEL.predict(s, act(2, 0))
    assert p.tower_height == 3 and p.levels == (1, 2, 3)
    assert p.state_after.poses[2].position[2] == pytest.approx(level(3))


def test_next_and_front_displace_the_release():
    s = spread(["cube", "cube", "cube"])
    p = MODEL.predict(s, act(1, 0, "next"))
    assert p.state_after.poses[1].position == pytest.approx((0.55, -0.25, Z1))
    assert (1, 1, 0) in p.rels
    q = MODEL.predict(s, act(1, 0, "front"))
    assert q.state_after.poses[1].position == pytest.approx((0.70, -0.40, Z1))
    assert (2, 1, 0) in q.rels


def test_next_onto_an_occupied_spot_lands_on_what_is_there():
    s = scene(["cube"] * 3, [(0.7, 0.0, Z1), (0.7, 0.15, Z1), (0.95, 0.3, Z1)])
    p = MODEL.predict(s, act(2, 0, "next"))
    assert p.tower_height == 2 and (0, 2, 1) in p.rels


def test_nothing_rests_on_a_sphere():
    s = spread(["sphere", "cube", "cube"])
    p = MODEL.predict(s, act(1, 0))
    assert p.fell and p.status is OutcomeStatus.ok
    assert p.tower_height == 1
    x, y, z = p.state_after.poses[1].position
    assert z == pytest.approx(TABLE_TOP_Z + 0.025)
    assert 0.05 < ((x - 0.55) ** 2 + (y + 0.40) ** 2) ** 0.5 < 0.15  # beside the sphere
    # it falls off the stack and into no new relation
    assert all(1 not in (r[1], r[2]) for r in p.rels)
    # ... and so a cube dropped on a sphere crowning a tower falls to the table, the tower stays
    t = scene(["cube", "sphere", "cube"], [(0.7, 0.0, Z1), (0.7, 0.0, level(2)), (0.95, 0.3, Z1)])
    q = MODEL.predict(t, act(2, 1))
    assert q.fell and q.tower_height == 2 and q.state_after.poses[2].position[2] == pytest.approx(Z1)


def test_sphere_on_a_cube_stays():
    s = spread(["cube", "sphere"])
    p = MODEL.predict(s, act(1, 0))
    assert not p.fell and p.tower_height == 2 and p.rels == ((0, 1, 0),)


def test_far_offset_release_topples():
    # the next-spot of cube 2 overlaps cube 0's edge by 1 cm: the released cube tips off
    s = scene(["cube"] * 3, [(0.7, 0.19, Z1), (0.95, 0.3, Z1), (0.7, 0.0, Z1)])
    p = MODEL.predict(s, act(1, 2, "next"))
    assert p.fell and p.tower_height == 1


def test_small_offset_stays():
    s = scene(["cube"] * 3, [(0.7, 0.16, Z1), (0.95, 0.3, Z1), (0.7, 0.0, Z1)])
    p = MODEL.predict(s, act(1, 2, "next"))
    assert not p.fell and p.tower_height == 2 and (0, 1, 0) in p.rels


def test_centre_of_mass_over_the_support_decides_lower_levels():
    # a cube hangs 1.9 cm off the bottom one; another placed 1.9 cm further out on it
    # would leave the pair's centre of mass 2.85 cm out: beyond the bottom cube's face
    s = scene(["cube"] * 4, [(0.7, 0.0, Z1), (0.7, 0.019, level(2)), (0.95, 0.3, Z1), (0.7, 0.188, Z1)])
    ok = MODEL.predict(s, act(2, 1))  # on top of the hanging cube, centred on it: stays
    assert not ok.fell and ok.tower_height == 3


def test_same_stack_actions_put_the_top_back():
    s = scene(["cube"] * 3, [(0.7, 0.0, Z1), (0.7, 0.0, level(2)), (0.7, 0.0, level(3))])
    for a in (act(0, 2), act(2, 0), act(1, 0), act(0, 1)):
        p = MODEL.predict(s, a)
        assert p.noop and p.grasped == 2 and p.moved == () and p.tower_height == 3, a
    p = MODEL.predict(s, act(0, 2, "next"))  # the top goes beside its own old place
    assert p.grasped == 2 and p.tower_height == 2 and (1, 2, 0) in p.rels  # beside the base, at its level


def test_out_of_reach_and_off_table_leave_the_scene():
    s = scene(["cube"] * 2, [(1.25, 0.0, Z1), (0.7, 0.0, Z1)])
    p = MODEL.predict(s, act(1, 0, "front"))  # release at x = 1.40: beyond the arm's reach
    assert p.status is OutcomeStatus.unreachable and p.state_after is s and p.noop
    t = scene(["cube"] * 2, [(0.5, 0.95, Z1), (0.6, 0.0, Z1)])
    q = MODEL.predict(t, act(1, 0, "next"))  # release at y = 1.10: off the table
    assert q.status is OutcomeStatus.off_table and q.state_after is t


def test_incremental_analysis_equals_full_one():
    s = scene(["cube", "cube", "sphere", "cube"], [(0.7, 0.0, Z1), (0.7, 0.15, Z1), (0.85, 0.0, Z1), (0.6, -0.3, Z1)])
    cur = s
    for a in (act(3, 0), act(1, 3, "front"), act(2, 1, "next"), act(0, 1), act(1, 2), act(3, 2, "front")):
        p = MODEL.predict(cur, a)
        full = analyse(layout_of(p.state_after))
        assert full.rels == p.rels and tuple(full.level) == p.levels
        cur = p.state_after


def test_prediction_as_outcome():
    p = MODEL.predict(spread(["cube", "cube"]), act(1, 0))
    out = p.to_outcome(wall_s=0.001)
    assert out.mode == "symbolic" and out.moved == (1,) and out.state_after == p.state_after


def test_bad_input_is_a_user_error():
    s = spread(["cube", "cube"])
    with pytest.raises(UserError, match="out of range"):
        MODEL.predict(s, act(0, 4))
    with pytest.raises(UserError, match="expected an Action"):
        MODEL.predict(s, "put red on green")  # type: ignore[arg-type]
    with pytest.raises(UserError, match="displacement"):
        EffectModel(displacement=float("nan"))


def test_a_sphere_beside_the_target_does_not_catch_the_cube():
    # the sphere's round top is 7 mm lower under the released cube's corner than the target's face
    s = scene(["cube", "sphere", "cube"], [(0.7, 0.0, Z1), (0.734, 0.04, Z1), (0.95, 0.3, Z1)])
    p = MODEL.predict(s, act(2, 0))
    assert not p.fell and p.tower_height == 2 and (0, 2, 0) in p.rels


def test_sphere_rests_near_the_edge_of_a_face():
    t = scene(["cube", "sphere", "cube"], [(0.7, 0.044, Z1), (0.95, 0.3, Z1), (0.7, -0.128, Z1)])
    q = MODEL.predict(t, act(1, 2, "next"))  # released 2.2 cm from cube 0's centre: stays
    assert not q.fell and (0, 1, 0) in q.rels
    # a cube released as far off centre tips off, and lands just clear, beside the release point
    u = scene(["cube", "cube", "cube"], [(0.7, 0.046, Z1), (0.95, 0.3, Z1), (0.7, -0.128, Z1)])
    r = MODEL.predict(u, act(1, 2, "next"))
    assert r.fell and r.state_after.poses[1].position == pytest.approx((0.7, 0.046 - 0.06, Z1))
