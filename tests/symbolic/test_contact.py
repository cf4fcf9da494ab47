"""'On' needs contact: a tilted plank is not on a plank beside it that it does not touch, and (hypothesis)
whatever the shapes and tilts, an object read as on another is within ON_CONTACT_TOL of it, as PyBullet's
own closest points say (symbolic/contact.py; its distances are checked against PyBullet's too)."""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from llmscaffold.core.base.shapes import quat_mul
from llmscaffold.core.base.types import TABLE_TOP_Z, Pose, SceneState, UserError, make_objects
from llmscaffold.symbolic import SceneGraph
from llmscaffold.symbolic.contact import ON_CONTACT_TOL, Solid, distance
from llmscaffold.symbolic.geometry import extents

SHAPES = ["cube", "sphere", "cylinder", "cone", "plank", "tall_box"]
# PyBullet rounds box and cylinder edges (its collision margin): its distance between two corners or
# edges reads up to 1.5 mm more than the solids' (a 1 cm corner-to-corner gap: 18.8 mm for 17.3 mm)
PYBULLET_ROUNDING = 0.002
# and it grows a convex mesh (a cone) by its margin: its distance to a cone reads up to 1 mm less
PYBULLET_MESH_MARGIN = 0.001


def _q_axis(axis, deg: float) -> tuple[float, float, float, float]:
    s = math.sin(math.radians(deg) / 2)
    return (axis[0] * s, axis[1] * s, axis[2] * s, math.cos(math.radians(deg) / 2))


def test_the_tolerance_is_pinned():
    assert ON_CONTACT_TOL == 0.003


@pytest.fixture(scope="module")
def bullet():
    """A bare PyBullet client: bodies made as the world makes them, never stepped (geometry only)."""
    import pybullet as p

    cid = p.connect(p.DIRECT)
    yield p, cid
    p.disconnect(physicsClientId=cid)


def _bullet_distance(bullet, objects, poses, i: int, j: int) -> float:
    """PyBullet's distance between bodies i and j at the poses (negative when they overlap)."""
    from llmscaffold.physics.scene import create_object

    p, cid = bullet
    p.resetSimulation(physicsClientId=cid)
    bodies = [create_object(p, cid, o, pose) for o, pose in zip(objects, poses)]
    pts = p.getClosestPoints(bodies[i], bodies[j], 1.0, physicsClientId=cid)
    return min(c[8] for c in pts)


def test_a_tilted_plank_is_on_the_cube_it_leans_on_not_on_the_flat_plank_beside_it():
    # issue 24's case, as PyBullet settled it (authors' physics): plank 1 leans from the table onto
    # cube 0, turned 15 degrees; plank 2 lies flat beside it, turned 19 degrees, 3 cm from it. The
    # face plane of plank 1 passes over plank 2's top where their footprint boxes overlap.
    objects = make_objects(["cube", "plank", "plank"])
    state = SceneState(objects=objects, poses=(
        Pose(position=(0.7501, 0.0005, 0.425), orientation=(0.00032, -9e-05, 0.0062, 0.99998)),
        Pose(position=(0.7498, -0.0964, 0.4568), orientation=(0.1282, -0.01525, 0.1289, 0.98322)),
        Pose(position=(0.8272, -0.0495, 0.425), orientation=(-0.0001, 0.00027, 0.1658, 0.98616))))
    poses = state.poses
    apart = distance(Solid(objects[1], poses[1].orientation), poses[1].position,
                     Solid(objects[2], poses[2].orientation), poses[2].position)
    assert apart > 0.03
    assert SceneGraph.from_state(state).relation_triples() == (("on", 1, 0),)


def test_a_settled_floating_plank_scene_has_no_contact_and_no_on():
    # the same scene built and settled by PyBullet: its contact points decide
    from llmscaffold.core.base.types import WorldConfig
    from llmscaffold.physics import World

    objects = make_objects(["cube", "plank", "plank"])
    lean = math.degrees(math.asin(0.05 / 0.25))
    start = SceneState(objects=objects, poses=(
        Pose(position=(0.75, 0.0, TABLE_TOP_Z + 0.025)),
        Pose(position=(0.75, -0.095, TABLE_TOP_Z + 0.055),
             orientation=quat_mul(_q_axis((0, 0, 1), 15), _q_axis((1, 0, 0), lean))),
        Pose(position=(0.825, -0.05, TABLE_TOP_Z + 0.025), orientation=_q_axis((0, 0, 1), 20))))
    with World(WorldConfig(objects=objects)) as w:
        w.load(start, seed=0)
        after = w.simulate(1.5)
        p, cid, b = w._p, w._cid, w._bodies
        assert p.getContactPoints(b[1], b[0], physicsClientId=cid)  # it leans on the cube
        assert not p.getContactPoints(b[1], b[2], physicsClientId=cid)  # and does not touch the plank
    rels = SceneGraph.from_state(after).relation_triples()
    assert ("on", 1, 0) in rels and ("on", 1, 2) not in rels


def _orientation(draw, shape: str):
    """A resting pose, or an arbitrary tilt, with a yaw."""
    yaw = draw(st.floats(-math.pi, math.pi))
    if draw(st.booleans()):
        from llmscaffold.core.base.shapes import REST_POSES, rest_orientation

        return rest_orientation(shape, draw(st.sampled_from(sorted(REST_POSES[shape]))), yaw)
    tilt = draw(st.floats(0.0, 60.0))
    axis_angle = draw(st.floats(0.0, math.pi))
    axis = (math.cos(axis_angle), math.sin(axis_angle), 0.0)
    return quat_mul(_q_axis((0, 0, 1), math.degrees(yaw)), _q_axis(axis, tilt))


@st.composite
def near_pairs(draw):
    """Object 1 resting on the table, object 0 let down over it to about its top (a far plank 2 makes
    the scene a general one, read by footprints and tilts)."""
    upper, lower = draw(st.sampled_from(SHAPES)), draw(st.sampled_from(SHAPES))
    objects = make_objects([upper, lower, "plank"])
    ql, qu = _orientation(draw, lower), _orientation(draw, upper)
    el, eu = extents(objects[1], ql), extents(objects[0], qu)
    lx, ly = 0.75, 0.0
    lz = TABLE_TOP_Z + el[4]
    ux = lx + draw(st.floats(-1.0, 1.0)) * (el[1] + eu[0])
    uy = ly + draw(st.floats(-1.0, 1.0)) * (el[3] + eu[2])
    # its lowest point at the lower one's highest, give or take: touching, sunk in, or hovering
    dz = draw(st.one_of(st.floats(-0.002, 0.002), st.floats(-0.01, 0.04)))
    uz = lz + el[5] + eu[4] + dz
    poses = (Pose(position=(ux, uy, uz), orientation=qu), Pose(position=(lx, ly, lz), orientation=ql),
             Pose(position=(0.6, -0.4, TABLE_TOP_Z + 0.025)))
    return SceneState(objects=objects, poses=poses)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(near_pairs())
def test_on_implies_contact_for_every_pair_of_shapes_and_tilts(bullet, state):
    try:
        rels = SceneGraph.from_state(state).relation_triples()
    except UserError:  # the draw put them inside each other
        return
    objects, poses = state.objects, state.poses
    gjk = distance(Solid(objects[0], poses[0].orientation), poses[0].position,
                   Solid(objects[1], poses[1].orientation), poses[1].position)
    real = _bullet_distance(bullet, objects, poses, 0, 1)
    # the solids' distance is PyBullet's, less its rounded edges, more its cones' margin
    grown = PYBULLET_MESH_MARGIN * sum(o.shape == "cone" for o in objects[:2])
    assert max(real, 0.0) - PYBULLET_ROUNDING - 1e-4 <= gjk <= max(real, 0.0) + grown + 1e-4
    event("on" if any(r[0] == "on" for r in rels) else "not on")
    for kind, a, b in rels:
        if kind == "on":
            assert {a, b} == {0, 1}
            assert real <= ON_CONTACT_TOL + PYBULLET_ROUNDING, (rels, real)
