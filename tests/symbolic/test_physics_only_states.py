"""States only physics produces (a bridge, a cube pushed off the table) are read, never refused."""

from __future__ import annotations

import numpy as np
import pytest

from llmscaffold.core import prompts
from llmscaffold.core.base.records import Observation
from llmscaffold.core.base.types import Action, OutcomeStatus, UserError
from llmscaffold.core.candidates import ActionSampler, make_candidates
from llmscaffold.core.runtime.policies import make_policy
from llmscaffold.symbolic import EffectModel, SceneGraph, off_table, relations, tower_height

from symbolic_helpers import Z1, level, scene

FLOOR = 0.025  # a default cube lying on the floor beside the table


def _floor_scene():
    # as in the authors' environment: one cube pushed off the table edge (x beyond 1.6 m)
    return scene(["cube"] * 4, [(0.70, 0.0, Z1), (0.70, 0.0, level(2)), (0.9, 0.3, Z1), (1.65, 0.2, FLOOR)])


def test_a_cube_on_the_floor_is_part_of_the_scene_in_no_relation():
    s = _floor_scene()
    g = SceneGraph.from_state(s)
    assert off_table(s) == [3]
    assert [(r.kind, r.subject, r.object) for r in relations(s)] == [("on", 1, 0)]
    assert g.tower_height() == 2 and tower_height(s) == 2


def test_the_effect_model_answers_off_table_for_the_floor_and_predicts_the_rest():
    s, model = _floor_scene(), EffectModel()
    for action in (Action(source=3, target=0, position="top"), Action(source=2, target=3, position="next")):
        pred = model.predict(s, action)
        assert pred.status is OutcomeStatus.off_table and pred.state_after == s and not pred.moved
    pred = model.predict(s, Action(source=2, target=0, position="top"))
    assert pred.status is OutcomeStatus.ok and pred.tower_height == 3


def test_the_floor_cube_is_named_in_the_prompt_and_in_no_candidate():
    s = _floor_scene()
    sampler = ActionSampler(positions=("top", "next", "front"))
    for mode in ("paper", "unique", "no_noop", "all"):
        cands = make_candidates(np.random.default_rng(0), s, sampler, k=30, mode=mode)
        assert cands and all(3 not in (a.source, a.target) for a in cands)
    text = prompts.user_prompt(s, [], cands[:3])
    assert "a purple cube in the current scene" in text  # listed, as the authors' prompt does
    policy = make_policy("random", positions=("top", "next", "front"))
    for seed in range(50):
        a = policy.choose(Observation(state=s, history=[], step=0, seed=seed)).action
        assert 3 not in (a.source, a.target)


def test_without_floor_objects_the_draws_are_unchanged():
    s = scene(["cube"] * 4, [(0.55, -0.4, Z1), (0.9, -0.1, Z1), (0.62, 0.22, Z1), (0.95, 0.42, Z1)])
    sampler = ActionSampler()
    a = make_candidates(np.random.default_rng(5), s, sampler, k=10)
    rng = np.random.default_rng(5)
    assert a == [sampler.sample(rng, 4) for _ in range(10)]


@pytest.mark.parametrize("xyz, match", [
    ((0.9, 0.3, 0.2), "below the table top"),      # inside the table
    ((1.7, 0.3, 0.01), "below the floor"),          # beside it, under the floor
])
def test_inside_the_table_or_under_the_floor_is_still_refused(xyz, match):
    with pytest.raises(UserError, match=match):
        SceneGraph.from_state(scene(["cube"] * 2, [(0.7, 0.0, Z1), xyz]))


def test_a_bridge_on_two_cubes_moves_off_both():
    s = scene(["cube"] * 4, [(0.70, 0.0, Z1), (0.75, 0.0, Z1), (0.725, 0.0, level(2)), (0.9, 0.3, Z1)])
    assert [(r.subject, r.object) for r in relations(s) if r.kind == "on"] == [(2, 0), (2, 1)]
    pred = EffectModel().predict(s, Action(source=2, target=3, position="top"))
    assert [(r.kind, r.subject, r.object) for r in pred.relations()] == [("on", 2, 3)]
    assert pred.tower_height == 2
