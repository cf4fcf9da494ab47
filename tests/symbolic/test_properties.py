"""Invariants of relations and predictions, checked by hypothesis on generated scenes."""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from llmscaffold.core.base.types import Action, Pose, SceneState, make_objects
from llmscaffold.symbolic import EffectModel, SceneGraph, tallest_possible

from symbolic_helpers import level

CELL = 0.15  # grid step: neighbours are exactly next/front, diagonals and gaps are nothing
SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def grid_scenes(draw):
    """Stacks on grid cells (spheres only on top); returns (state, column of each object, level)."""
    n = draw(st.integers(2, 6))
    cells = draw(st.lists(st.tuples(st.integers(0, 3), st.integers(0, 4)), min_size=1, max_size=n, unique=True))
    columns = [draw(st.integers(0, len(cells) - 1)) for _ in range(n)]
    shapes, xyz, where = [], [], []
    fill = [0] * len(cells)
    for i, c in enumerate(columns):
        fill[c] += 1
        where.append((c, fill[c]))
    tops = {c: max(k for cc, k in where if cc == c) for c in set(columns)}
    for c, k in where:
        shapes.append("sphere" if k == tops[c] and draw(st.booleans()) and draw(st.booleans()) else "cube")
        gx, gy = cells[c]
        xyz.append((0.55 + CELL * gx, -0.3 + CELL * gy, level(k)))
    state = SceneState(objects=make_objects(shapes), poses=tuple(Pose(position=p) for p in xyz))
    return state, where


def moved(state, dx=0.0, dy=0.0, noise=None):
    poses = []
    for i, p in enumerate(state.poses):
        e = noise[i] if noise else (0.0, 0.0, 0.0, 0.0)
        half = e[3] / 2
        poses.append(Pose(position=(p.position[0] + dx + e[0], p.position[1] + dy + e[1], p.position[2] + e[2]),
                          orientation=(0.0, 0.0, math.sin(half), math.cos(half))))
    return SceneState(objects=state.objects, poses=tuple(poses))


@SETTINGS
@given(grid_scenes(), st.floats(-0.25, 0.25), st.floats(-0.25, 0.25))
def test_translation_invariance(scene_where, dx, dy):
    state, _ = scene_where
    a, b = SceneGraph.from_state(state), SceneGraph.from_state(moved(state, dx, dy))
    assert a.relation_triples() == b.relation_triples()
    assert a.heights() == b.heights() and a.stacks() == b.stacks()


@SETTINGS
@given(grid_scenes())
def test_a_k_stack_has_height_k(scene_where):
    state, where = scene_where
    g = SceneGraph.from_state(state)
    assert g.heights() == {i: k for i, (_, k) in enumerate(where)}
    assert g.tower_height() == max(k for _, k in where)
    for stack in g.stacks():
        assert len({where[i][0] for i in stack}) == 1  # one column each
        assert [where[i][1] for i in stack] == list(range(1, len(stack) + 1))


@SETTINGS
@given(grid_scenes(), st.lists(st.tuples(st.floats(-1e-3, 1e-3), st.floats(-1e-3, 1e-3),
                                         st.floats(-1e-3, 1e-3), st.floats(-0.05, 0.05)), min_size=6, max_size=6))
def test_relations_stable_under_tiny_noise(scene_where, noise):
    state, _ = scene_where
    a, b = SceneGraph.from_state(state), SceneGraph.from_state(moved(state, noise=noise))
    assert a.relation_triples() == b.relation_triples()


@st.composite
def sessions(draw):
    """A scene reached by random predicted actions from a grid scene, plus one more action."""
    state, _ = draw(grid_scenes())
    n = len(state.objects)
    model = EffectModel()
    for _ in range(draw(st.integers(0, 6))):
        s = draw(st.integers(0, n - 1))
        t = draw(st.integers(0, n - 2))
        t = t + 1 if t >= s else t
        state = model.predict(state, Action(source=s, target=t, position=draw(st.sampled_from(["top", "next", "front"])))).state_after
    return state


@SETTINGS
@given(sessions())
def test_no_object_rests_on_two_supports(state):
    g = SceneGraph.from_state(state)  # also: predicted states are valid (no interpenetration)
    subjects = [r.subject for r in g.relations() if r.kind == "on"]
    assert len(subjects) == len(set(subjects))
    assert sorted(i for stack in g.stacks() for i in stack) == list(range(len(state.objects)))
    assert all(state.objects[r.object].shape == "cube" for r in g.relations() if r.kind == "on")


@SETTINGS
@given(sessions(), st.data())
def test_one_action_raises_the_tower_by_at_most_one(state, data):
    n = len(state.objects)
    s = data.draw(st.integers(0, n - 1))
    t = data.draw(st.sampled_from([i for i in range(n) if i != s]))
    before = SceneGraph.from_state(state).tower_height()
    p = EffectModel().predict(state, Action(source=s, target=t, position=data.draw(st.sampled_from(["top", "next", "front"]))))
    assert p.tower_height <= min(before + 1, tallest_possible(state.objects))
    # the incrementally computed relations equal those read afresh from a rebuilt state
    rebuilt = SceneState.from_minimal(p.state_after.to_minimal())
    assert SceneGraph.from_state(rebuilt).relation_triples() == tuple(
        (("on", "next", "front")[c], a, b) for c, a, b in p.rels)
