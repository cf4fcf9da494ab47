"""Consequence scoring: height gained, affordance violations, no-ops, physics verification."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from llmscaffold.core.base.types import TABLE_TOP_Z, Action, Outcome, OutcomeStatus, Pose, SceneState, make_objects
from llmscaffold.evals.scoring import ItemScorer, PhysicsVerifier, affordance_violation, consequence
from llmscaffold.evals.suites.curated import build_suite
from llmscaffold.evals.suites.format import CURATED_IDS

Z1, Z2 = TABLE_TOP_Z + 0.025, TABLE_TOP_Z + 0.075


def _scene():
    """red cube under green cube (a 2-tower), blue cube loose, purple sphere loose."""
    objs = make_objects(["cube", "cube", "cube", "sphere"])
    poses = [(0.6, -0.3, Z1), (0.6, -0.3, Z2), (0.9, 0.3, Z1), (0.9, -0.2, Z1)]
    return SceneState(objects=objs, poses=tuple(Pose(position=p) for p in poses))


def test_cube_on_tower_gains_height():
    c = consequence(_scene(), Action(source=2, target=0, position="top"))  # lands on the green cube
    assert (c["height_before"], c["height_after"], c["height_gain"]) == (2, 3, 1)
    assert c["affordance"] is None and c["stable"] and not c["noop"]
    assert c["utility"] == 1


def test_cube_on_sphere_is_a_violation_and_falls():
    c = consequence(_scene(), Action(source=2, target=3, position="top"))
    assert c["affordance"] == "on_sphere" and c["affordance_violation"]
    assert c["fell"] and not c["stable"]
    assert c["height_gain"] == 0
    assert c["utility"] < 0


def test_sphere_capping_a_tower_with_cubes_left_is_mid_tower():
    state = _scene()
    c = consequence(state, Action(source=3, target=1, position="top"))
    assert c["height_gain"] == 1  # it does add height now ...
    assert c["affordance"] == "sphere_mid_tower"  # ... but the blue cube can no longer go on top
    assert c["utility"] < consequence(state, Action(source=2, target=1, position="top"))["utility"]


def test_sphere_on_top_of_all_cubes_is_fine():
    objs = make_objects(["cube", "cube", "sphere"])
    state = SceneState(objects=objs, poses=(Pose(position=(0.6, 0, Z1)), Pose(position=(0.6, 0, Z2)),
                                            Pose(position=(0.9, 0.3, Z1))))
    action = Action(source=2, target=0, position="top")
    from llmscaffold.symbolic import EffectModel

    after = EffectModel().predict(state, action).state_after
    assert affordance_violation(state, action, after) is None
    assert consequence(state, action)["height_gain"] == 1


def test_same_stack_action_is_a_noop():
    c = consequence(_scene(), Action(source=1, target=0, position="top"))  # green back onto its own stack
    assert c["noop"] and c["height_gain"] == 0 and c["utility"] < 0


def test_item_scorer_best_and_lookup():
    state = _scene()
    cands = [Action(source=2, target=3, position="top"), Action(source=2, target=0, position="top"),
             Action(source=2, target=3, position="next")]
    scorer = ItemScorer(state, cands)
    assert scorer.best == (2,)
    s = scorer.score(2)
    assert s["parse_ok"] and s["hit"] and s["regret"] == 0 and s["action"]["target"] == 0
    s = scorer.score(1)
    assert not s["hit"] and s["regret"] > 0 and s["affordance"] == "on_sphere"
    for bad in (None, 0, 4):
        assert scorer.score(bad) == {"parse_ok": False, "choice_index": bad, "best": [2]}


@pytest.mark.parametrize("suite_id", CURATED_IDS)
def test_curated_intent_matches_the_effect_model(suite_id):
    for item in build_suite(suite_id):
        assert list(ItemScorer(item.state, item.candidates).best) == item.meta["intended_best"], item.id


class _FakeWorld:
    """Stands in for physics.World: the cube that should stay on the tower falls instead."""

    made = 0

    def __init__(self, state):
        type(self).made += 1
        self.state = state

    def execute(self, action, mode):
        assert mode == "kinematic"
        return Outcome(status=OutcomeStatus.ok, state_after=self.state, fell=True, mode="kinematic")

    def close(self):
        pass


def test_physics_verifier_memoises_and_reports_disagreement():
    state = _scene()
    action = Action(source=2, target=0, position="top")
    sym = consequence(state, action)
    v = PhysicsVerifier(world_factory=_FakeWorld)
    out = v.verify(state, action, sym)
    assert out == {"status": "ok", "height_after": 2, "height_gain": 0, "fell": True, "stable": False,
                   "agrees": False}
    v.verify(state, action, sym)
    assert v.executed == 1 and _FakeWorld.made == 1


@pytest.mark.slow
def test_physics_agrees_with_symbolic_on_curated_items():
    v = PhysicsVerifier()
    checked = agree = 0
    for item in build_suite("sphere-top-v1")[:4]:
        scorer = ItemScorer(item.state, item.candidates)
        for i in item.meta["intended_best"][:1]:
            out = v.verify(item.state, item.candidates[i - 1], scorer.consequences[i - 1])
            checked += 1
            agree += out["agrees"]
            assert out["height_gain"] == 1
    assert agree == checked


@pytest.mark.slow
def test_reused_world_matches_fresh_worlds():
    from llmscaffold.physics import World

    pairs = [(it.state, a) for it in build_suite("order-bias-v1")[:3] for a in it.candidates]
    with PhysicsVerifier() as v:
        for state, action in pairs:
            v._execute(state, action)  # leaves the reused world as the action left it
            reused = v._world.state()
            with World.from_state(state) as w:
                w.execute(action, "kinematic")
                assert w.state().state_id == reused.state_id


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), index=st.integers(0, 11), suite_id=st.sampled_from(CURATED_IDS))
def test_curated_builders_hold_their_intent_for_any_seed(seed, index, suite_id):
    """The builders' designs, not just the committed seeds: intended best = scorer's best,
    and it survives a JSON round trip with the same hash."""
    import numpy as np

    from llmscaffold.evals.suites.curated import SUITES
    from llmscaffold.evals.suites.format import parse_suite

    builder = SUITES[suite_id][0]
    item = builder(np.random.default_rng(seed), index)
    assert list(ItemScorer(item.state, item.candidates).best) == item.meta["intended_best"]
    (again,) = parse_suite([item.to_json()], name="x", source="mem").items
    assert again == item and again.hash == item.hash
