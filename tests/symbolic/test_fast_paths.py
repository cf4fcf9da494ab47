"""The effect model's fast paths give what the general path gives, and the state cache is sound."""

from __future__ import annotations

import gc

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from llmscaffold.core.base.types import POSITIONS, Action, OutcomeStatus, Pose, SceneState, make_objects
from llmscaffold.symbolic import EffectModel
from llmscaffold.symbolic import scene as _scene
from llmscaffold.symbolic.effect import _POSITION_CODE, transition
from llmscaffold.symbolic.scene import analyse, layout_of, read

from symbolic_helpers import spread

MODEL = EffectModel()
SETTINGS = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def played_scenes(draw):
    """Random spread scenes (some with spheres, some close together) after random predicted
    actions: towers, offsets, fallen objects, next/front rows."""
    n = draw(st.integers(2, 6))
    shapes = [draw(st.sampled_from(["cube", "cube", "sphere"])) for _ in range(n)]
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    while True:
        xy = np.column_stack([rng.uniform(0.45, 1.05, n), rng.uniform(-0.55, 0.55, n)])
        d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
        if (d + np.eye(n)).min() > 0.075:
            break
    state = SceneState(objects=make_objects(shapes),
                       poses=tuple(Pose(position=(float(x), float(y), 0.425)) for x, y in xy))
    for _ in range(draw(st.integers(0, 8))):
        state = MODEL.predict(state, draw(actions(n))).state_after
    return state


def actions(n):
    return st.tuples(st.integers(0, n - 1), st.integers(1, n - 1), st.sampled_from(POSITIONS)).map(
        lambda t: Action(source=t[0], target=(t[0] + t[1]) % n, position=t[2]))


def general(state: SceneState, action: Action):
    """The prediction by the general path: transition() with a full analysis, from a fresh read."""
    lay = layout_of(state)
    ana = analyse(lay)
    step = transition(lay, ana, action.source, action.target, _POSITION_CODE[action.position], 0.15)
    if step.__class__ is int:
        return step, None
    new_lay, new_ana, moved, fell, grasped = step
    return (moved, fell, grasped, [p.position for p in new_lay.poses], [p.orientation for p in new_lay.poses]), new_ana


@SETTINGS
@given(played_scenes(), st.data())
def test_predict_equals_the_general_path(state, data):
    action = data.draw(actions(len(state.objects)))
    p = MODEL.predict(state, action)
    want, want_ana = general(state, action)
    if want_ana is None:
        assert p.status is (OutcomeStatus.off_table if want == 1 else OutcomeStatus.unreachable)
        assert p.state_after is state and p.moved == () and not p.fell
        return
    assert p.status is OutcomeStatus.ok
    assert (p.moved, p.fell, p.grasped, [q.position for q in p.state_after.poses],
            [q.orientation for q in p.state_after.poses]) == want
    # the incremental analysis equals both the general path's and one read afresh from the state
    fresh = analyse(layout_of(SceneState.from_minimal(p.state_after.to_minimal())))
    for ana in (want_ana, fresh):
        assert p.rels == ana.rels and p.levels == tuple(ana.level) and p.tower_height == ana.height
    assert p.noop == (fresh.rels == analyse(layout_of(state)).rels)
    assert p.state_after == SceneState.from_minimal(p.state_after.to_minimal())


@SETTINGS
@given(played_scenes(), st.data())
def test_chained_predictions_read_the_cached_analysis_right(state, data):
    # predictions on a predicted state use its cached (pending) analysis; a fresh copy of the
    # same state, read from scratch, must give the same prediction
    n = len(state.objects)
    a, b = data.draw(actions(n)), data.draw(actions(n))
    mid = MODEL.predict(state, a).state_after
    copy = SceneState.from_minimal(mid.to_minimal())
    p, q = MODEL.predict(mid, b), MODEL.predict(copy, b)
    assert (p.moved, p.fell, p.rels, p.levels, p.noop) == (q.moved, q.fell, q.rels, q.levels, q.noop)
    assert p.state_after == q.state_after


def test_cache_holds_states_weakly():
    _scene._CACHE.clear()
    s = spread(["cube", "cube", "cube"])
    read(s)
    p = MODEL.predict(s, Action(source=1, target=0, position="top"))
    after = p.state_after
    assert id(s) in _scene._CACHE and id(after) in _scene._CACHE
    del p, after
    gc.collect()
    assert len(_scene._CACHE) == 1  # the predicted state is gone, and its entry with it
    # an entry is only used for its own object, even where a dead state's id is reused
    key = id(s)
    del s
    gc.collect()
    assert key not in _scene._CACHE
