"""Policies: random, scripted, oracle and llm (against the package's fake backends)."""

from __future__ import annotations

import pytest

from llmscaffold.backends import BackendError, FailingBackend, LLMClient, ScriptedBackend
from llmscaffold.core.base.records import Decision, Observation
from llmscaffold.core.base.types import Action, Pose, SceneState, UserError, make_objects
from llmscaffold.core.runtime.policies import Policy, make_policy, policy_names, register_policy
from llmscaffold.symbolic import EffectModel, tower_height


def _state(n=5) -> SceneState:
    objs = make_objects(["cube"] * n)
    return SceneState(objects=objs, poses=tuple(Pose(position=(0.5 + 0.12 * i, -0.3 + 0.15 * (i % 2), 0.425))
                                              for i in range(n)))


def _obs(seed=0, state=None, history=(), step=0) -> Observation:
    return Observation(state=state or _state(), history=list(history), step=step, seed=seed)


def _llm(replies, backend_kw=None, **opts):
    backend = ScriptedBackend(replies, **(backend_kw or {}))
    policy = make_policy("llm", client=LLMClient("scripted", backend=backend), **opts)
    return policy, backend


def test_registry():
    assert policy_names()[:4] == ["random", "llm", "oracle", "scripted"]
    with pytest.raises(UserError, match="unknown policy 'greedy'.*random"):
        make_policy("greedy")
    with pytest.raises(UserError, match="policy 'random'"):
        make_policy("random", temperature=0.5)

    class Always:
        name = "always"

        def choose(self, obs):
            return Decision(action=Action(source=0, target=1, position="top"))

    register_policy("always", Always)
    p = make_policy("always")
    assert isinstance(p, Policy) and p.choose(_obs()).action.source == 0


def test_random_deterministic_per_seed_and_uses_positions():
    p = make_policy("random", positions=("top", "front"), weights={"top": 1, "front": 1})
    a = [p.choose(_obs(seed=s)).action for s in range(40)]
    assert a == [p.choose(_obs(seed=s)).action for s in range(40)]
    assert len(set(a)) > 10 and {x.position for x in a} == {"top", "front"}
    assert all(d.candidates == [] for d in (p.choose(_obs()),))


def test_scripted_plays_by_step():
    p = make_policy("scripted", actions=[(1, 0, "top"), {"source": 2, "target": 1, "position": "next"}])
    assert p.choose(_obs(step=0)).action == Action(source=1, target=0, position="top")
    assert p.choose(_obs(step=1)).action.position == "next"
    with pytest.raises(UserError, match="none for step 2"):
        p.choose(_obs(step=2))
    assert make_policy("scripted", actions=[(1, 0, "top")], cycle=True).choose(_obs(step=5)).action.source == 1
    with pytest.raises(UserError, match="cannot read scripted action"):
        make_policy("scripted", actions=[(1, 1, "top")])
    with pytest.raises(UserError, match="out of range"):
        make_policy("scripted", actions=[(7, 0, "top")]).choose(_obs())


def test_oracle_builds_the_tallest_tower_then_holds_it():
    model = EffectModel()
    state = _state(4)
    policy = make_policy("oracle", positions=("top", "next"))
    for step in range(3):
        action = policy.choose(_obs(state=state, step=step)).action
        state = model.predict(state, action).state_after
    assert tower_height(state) == 4
    hold = policy.choose(_obs(state=state, step=3)).action
    assert tower_height(model.predict(state, hold).state_after) == 4


def test_llm_picks_the_numbered_candidate_and_records_everything():
    policy, backend = _llm(["<reasoning> a tower </reasoning>\n\nSelected action is : 2"])
    hist = [Action(source=1, target=0, position="top")]
    d = policy.choose(_obs(seed=3, history=hist))
    assert len(d.candidates) == 10 and d.action == d.candidates[1]
    assert d.choice.index == 2 and d.choice.reasoning == "a tower"
    assert [m["role"] for m in d.messages] == ["system", "user"]
    user = d.messages[1]["content"]
    assert "Previously executed actions:\n\nPut the green cube on top of the red cube" in user
    assert f"2 ) {d.candidates[1].sentence(_state().objects)}" in user
    assert d.messages[0]["content"].startswith("There are some objects on the table. Which manipulation")
    assert d.attempts == 1 and len(d.calls) == 1 and d.calls[0].model == "scripted"
    assert d.raw_response.endswith(": 2") and d.parse_error is None and d.failures == []
    msgs, params = backend.calls[0]
    assert msgs == d.messages and params["temperature"] == 0.0 and "json_schema" not in params


def test_llm_same_seed_same_decision():
    a, _ = _llm(["Selected action is : 4"])
    b, _ = _llm(["Selected action is : 4"])
    da, db = a.choose(_obs(seed=9)), b.choose(_obs(seed=9))
    assert da.model_dump(exclude={"policy_s", "calls"}) == db.model_dump(exclude={"policy_s", "calls"})
    c, _ = _llm(["Selected action is : 4"])
    assert c.choose(_obs(seed=10)).candidates != da.candidates


def test_llm_reasks_with_fresh_candidates():
    policy, backend = _llm(["I like cubes.", "Selected action is : 1"], max_reasks=3)
    d = policy.choose(_obs(seed=1))
    assert d.attempts == 2 and len(d.calls) == 2
    assert d.failures[0].raw_response == "I like cubes." and "no 'Selected action is" in d.failures[0].parse_error
    assert d.failures[0].candidates != d.candidates  # fresh draw
    assert d.action == d.candidates[0]


def test_llm_reask_same_candidates_bumps_sample_index():
    policy, backend = _llm(["nothing", "Selected action is : 99", "Selected action is : 3"],
                           reask="same", max_reasks=5)
    d = policy.choose(_obs(seed=1))
    assert d.attempts == 3 and all(f.candidates == d.candidates for f in d.failures)
    assert "outside 1..10" in d.failures[1].parse_error
    assert [p["sample_index"] for _, p in backend.calls] == [0, 1, 2]


def test_llm_gives_up_then_fallback():
    policy, _ = _llm(["no", "no", "no"], max_reasks=2)
    d = policy.choose(_obs())
    assert d.action is None and d.attempts == 3 and len(d.failures) == 3 and d.parse_error
    assert d.fallback is None
    policy, _ = _llm(["no"], max_reasks=0, fallback="random")
    d = policy.choose(_obs())
    assert d.action in d.candidates and d.fallback == "random" and d.attempts == 1


def test_llm_reasks_twenty_times_by_default_as_the_released_code():
    policy, _ = _llm(["no"] * 20 + ["Selected action is : 2"])
    d = policy.choose(_obs())
    assert d.action is not None and d.attempts == 21 and len(d.failures) == 20 and len(d.calls) == 21
    policy, _ = _llm(["no"] * 21)
    d = policy.choose(_obs())
    assert d.action is None and len(d.failures) == 21 and len(d.calls) == 21  # every attempt recorded


def test_presets_pass_their_reasks_to_the_policy():
    from llmscaffold.core.config import make_config
    from llmscaffold.core.presets import get_preset
    from llmscaffold.core.runtime.stepping import policy_options

    assert policy_options(get_preset("exp5").config)["max_reasks"] == 20
    assert policy_options(make_config(get_preset("exp5").config, max_reasks=4))["max_reasks"] == 4


def test_llm_structured_auto_when_backend_prefers_it():
    policy, backend = _llm(['{"reasoning": "stack", "selected_action": 5}'],
                           backend_kw={"prefers_structured": True})
    d = policy.choose(_obs())
    assert d.action == d.candidates[4] and d.choice.reasoning == "stack"
    params = backend.calls[0][1]
    assert params["json_schema"]["properties"]["selected_action"]["maximum"] == 10
    assert "selected_action" in d.messages[0]["content"]
    # forced off: free text even for a backend that prefers JSON
    policy, backend = _llm(["Selected action is : 1"], backend_kw={"prefers_structured": True}, structured=False)
    assert policy.choose(_obs()).action is not None and "json_schema" not in backend.calls[0][1]


def test_llm_backend_error_propagates():
    client = LLMClient("failing", backend=FailingBackend(kind="auth"), retries=0)
    policy = make_policy("llm", client=client)
    with pytest.raises(BackendError, match="credentials"):
        policy.choose(_obs())


def test_llm_orders_and_modes():
    policy, _ = _llm(["Selected action is : 1"], object_order="reversed", candidate_mode="unique",
                     candidate_order="sorted", k=6, variant="tower", notes=["colors"])
    d = policy.choose(_obs())
    assert d.messages[1]["content"].startswith("There is a black cube, a purple cube,")
    assert len(d.candidates) == 6 == len(set(d.candidates))
    assert d.candidates == sorted(d.candidates, key=lambda a: (a.source, a.target, a.position != "top"))
    assert d.messages[0]["content"].endswith("Do not put colors into consideration when making your choice.")
    policy, _ = _llm(["Selected action is : 1"], candidate_mode="all", positions=("top", "next", "front"))
    assert len(policy.choose(_obs()).candidates) == 60


@pytest.mark.parametrize("opts,match", [
    ({"variant": "boring"}, "unknown prompt variant"),
    ({"k": 0}, "option k"),
    ({"temprature": 0.3}, "temprature"),
    ({"object_order": [0, 0, 1]}, None),
    ({"weights": {"front": 1}}, "not in use"),
])
def test_llm_bad_options(opts, match):
    if match is None:
        policy, _ = _llm(["Selected action is : 1"], **opts)
        with pytest.raises(UserError, match="permutation"):
            policy.choose(_obs())
        return
    with pytest.raises(UserError, match=match):
        _llm([], **opts)


def test_llm_by_model_name_with_echo_backend():
    # echo repeats the prompt, which selects nothing: every answer is a recorded failure
    policy = make_policy("llm", model="echo", max_reasks=1)
    d = policy.choose(_obs())
    assert d.action is None and d.attempts == 2 and d.failures[0].raw_response.startswith("There is a red cube")


@pytest.mark.slow
@pytest.mark.local_model
def test_llm_with_embedded_local_model_uses_structured_output():
    policy = make_policy("llm", model="local/smollm2", k=5)  # the default max_tokens
    assert policy.structured()
    d = policy.choose(_obs(seed=1, state=_state(4)))
    assert d.action in d.candidates and d.attempts >= 1
    assert d.calls[0].model == "local/smollm2" and d.calls[0].completion_tokens > 0


def test_llm_same_then_fresh_and_decision_roundtrip():
    policy, backend = _llm(["?", "??", "Selected action is : 2"], reask="same_then_fresh", max_reasks=3)
    d = policy.choose(_obs(seed=4))
    assert d.failures[0].candidates == d.failures[1].candidates != d.candidates
    assert [p["sample_index"] for _, p in backend.calls] == [0, 1, 0]
    # the store keeps decisions as JSON: everything survives a round trip
    assert Decision.model_validate_json(d.model_dump_json()) == d
