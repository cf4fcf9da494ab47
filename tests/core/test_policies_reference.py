"""Reference policies (first, oracle-no-<belief>) and the effect model's belief switches behind them."""

from __future__ import annotations

import pytest

from llmscaffold.backends import LLMClient, ScriptedBackend
from llmscaffold.core.base.records import Observation
from llmscaffold.core.base.types import Action, Pose, SceneState, UserError, make_objects
from llmscaffold.core.runtime.policies import make_policy, policy_names
from llmscaffold.symbolic import ABLATIONS, DEFAULT_BELIEFS, Beliefs, EffectModel, tower_height
from llmscaffold.symbolic.affordance import affordance_violation, predicted_utility

Z = 0.425  # a 5 cm object's centre on the table top


def _scene(shapes: list[str]) -> SceneState:
    objs = make_objects(shapes)
    return SceneState(objects=objs, poses=tuple(Pose(position=(0.55 + 0.12 * i, -0.25 + 0.14 * (i % 2), Z))
                                              for i in range(len(objs))))


def _stacked(n: int, extra: list[str]) -> SceneState:
    """A tower of n cubes at (0.6, 0), the other objects loose on the table."""
    objs = make_objects(["cube"] * n + extra)
    poses = [Pose(position=(0.6, 0.0, Z + 0.05 * i)) for i in range(n)]
    poses += [Pose(position=(0.8, -0.3 + 0.2 * j, Z)) for j in range(len(extra))]
    return SceneState(objects=objs, poses=tuple(poses))


def _summary(pred) -> tuple:
    return (pred.tower_height, pred.fell, pred.noop, pred.moved, pred.rels)


def test_default_model_is_untouched_and_beliefs_are_checked():
    assert EffectModel().beliefs == DEFAULT_BELIEFS and "predict" not in vars(EffectModel())
    state = _scene(["cube", "sphere", "cube"])
    for a in (Action(source=0, target=1, position="top"), Action(source=1, target=2, position="top")):
        assert _summary(EffectModel(beliefs=Beliefs()).predict(state, a)) == _summary(EffectModel().predict(state, a))
    with pytest.raises(UserError, match="beliefs"):
        EffectModel(beliefs={"sphere_carries": True})


def test_no_sphere_believes_a_sphere_carries():
    state = _scene(["cube", "sphere"])
    on_sphere = Action(source=0, target=1, position="top")
    full, ablated = EffectModel(), EffectModel(beliefs=ABLATIONS["sphere"])
    assert _summary(full.predict(state, on_sphere))[:2] == (1, True)
    pred = ablated.predict(state, on_sphere)
    assert (pred.tower_height, pred.fell) == (2, False)
    assert affordance_violation(state, on_sphere, pred.state_after) == "on_sphere"
    assert affordance_violation(state, on_sphere, pred.state_after, ablated.beliefs) is None
    assert predicted_utility(full, state, on_sphere) < 0 < predicted_utility(ablated, state, on_sphere)


def test_no_order_never_builds_on_the_tallest_stack():
    state = _stacked(2, ["cube", "cube"])
    onto_tower = Action(source=2, target=0, position="top")
    onto_loose = Action(source=2, target=3, position="top")
    ablated = EffectModel(beliefs=ABLATIONS["order"])
    assert EffectModel().predict(state, onto_tower).tower_height == 3
    assert (ablated.predict(state, onto_tower).tower_height, ablated.predict(state, onto_tower).fell) == (2, True)
    assert ablated.predict(state, onto_loose).tower_height == 2 and not ablated.predict(state, onto_loose).fell


def test_no_topple_believes_an_offset_stack_stands():
    # offset-topple's staircase (1.2 then 2.2 cm overhangs): one more cube on top carries it over the edge
    objs = make_objects(["cube"] * 4)
    state = SceneState(objects=objs, poses=(Pose(position=(0.6, 0.0, Z)), Pose(position=(0.6, 0.012, Z + 0.05)),
                                            Pose(position=(0.6, 0.034, Z + 0.1)), Pose(position=(0.8, 0.2, Z))))
    a = Action(source=3, target=2, position="top")
    full, ablated = EffectModel().predict(state, a), EffectModel(beliefs=ABLATIONS["topple"]).predict(state, a)
    assert full.fell and full.tower_height < 4
    assert not ablated.fell and ablated.tower_height == 4


def test_ablated_and_full_models_share_no_predictions():
    """Asking an ablated model between two questions to the full one changes none of its answers."""
    state = _scene(["cube", "sphere", "cube", "cube"])
    actions = [Action(source=s, target=t, position=p) for s in range(4) for t in range(4) if s != t
               for p in ("top", "next")]
    full = EffectModel()
    before = [_summary(full.predict(state, a)) for a in actions]
    for beliefs in ABLATIONS.values():
        [EffectModel(beliefs=beliefs).predict(state, a).state_after for a in actions]
    assert [_summary(full.predict(state, a)) for a in actions] == before
    assert [_summary(EffectModel().predict(state, a)) for a in actions] == before


def test_reference_policies_are_registered():
    names = policy_names()
    assert {"first", *(f"oracle-no-{b}" for b in ABLATIONS)} <= set(names)
    with pytest.raises(UserError, match="unknown option 'temperature'"):
        make_policy("first", temperature=0.5)


@pytest.mark.parametrize("options", [{}, {"positions": ("top", "next", "front"), "k": 6, "candidate_mode": "unique"}])
def test_first_sees_the_candidates_the_llm_would(options):
    state = _scene(["cube", "cube", "sphere", "cube"])
    llm = make_policy("llm", client=LLMClient("scripted", backend=ScriptedBackend(["Selected action is : 1"], cycle=True)),
                      **options)
    first = make_policy("first", **options)
    for seed in range(8):
        obs = Observation(state=state, history=[], step=0, seed=seed)
        asked, chosen = llm.choose(obs), first.choose(obs)
        assert chosen.candidates == asked.candidates and chosen.action == asked.action == asked.candidates[0]
        assert chosen.raw_response == "reference:first chose 1" and chosen.calls == []


def test_ablated_oracle_chooses_by_its_own_beliefs():
    state = _stacked(1, ["cube", "sphere"])  # cube 0 on the table, cube 1 and the sphere loose
    obs_seeds = range(30)
    full = make_policy("oracle-no-cone", k=10)  # no cone here: the full oracle's choices
    ablated = make_policy("oracle-no-sphere", k=10)
    model = EffectModel()
    for seed in obs_seeds:
        obs = Observation(state=state, history=[], step=0, seed=seed)
        d_full, d_abl = full.choose(obs), ablated.choose(obs)
        assert d_full.candidates == d_abl.candidates
        best = max(predicted_utility(model, state, a) for a in d_full.candidates)
        assert predicted_utility(model, state, d_full.action) == best
        assert d_full.action.target != 2 or d_full.action.position != "top"  # never onto the sphere
    # somewhere the ablation's belief makes the sphere as good a base as a cube, and it takes it
    onto_sphere = [ablated.choose(Observation(state=state, history=[], step=0, seed=s)).action for s in obs_seeds]
    assert any(a.target == 2 and a.position == "top" and a.source != 2 for a in onto_sphere)
    assert tower_height(state) == 1
