"""Asking for a different set of actions: the prompt, the parser's reading and the llm policy's draws."""

from __future__ import annotations

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from llmscaffold.backends import LLMClient, ScriptedBackend
from llmscaffold.core import prompts
from llmscaffold.core.base.records import Decision, Observation
from llmscaffold.core.base.types import Pose, SceneState, make_objects
from llmscaffold.core.parsing import NewSet, ParseError, choice_schema, new_set_request, parse_answer
from llmscaffold.core.runtime.policies import make_policy

# the authors' system_prompt_tower_ask_new_set.md up to the output format, byte for byte
AUTHORS_TASK = (
    "There are some objects on the table. For building the highest possible tower with the objects given "
    "below, select the most appropriate manipulation action.\nYou can ask for a different set of actions if "
    "you want. \nChoose one and explain.\nYour output should be in the following format:\n\n"
)


def test_prompt_is_the_authors_with_the_paper_format():
    text = prompts.system_prompt("tower_ask_new_set")
    assert text.startswith(AUTHORS_TASK)
    assert text == AUTHORS_TASK[: -len("Your output should be in the following format:\n\n")] + prompts.OUTPUT_FORMAT
    tower = prompts.system_prompt("tower")
    assert text.replace("\nYou can ask for a different set of actions if you want. \n", " ") == tower
    assert prompts.invites_new_set("tower_ask_new_set") and not prompts.invites_new_set("tower")
    js = prompts.system_prompt("tower_ask_new_set", structured=True, new_set=True)
    assert '"new_set"' in js and js.endswith(prompts.OUTPUT_FORMAT_JSON_NEW_SET)


def test_schema_field_comes_before_the_number():
    schema = choice_schema(10, new_set=True)
    assert list(schema["properties"]) == ["reasoning", "new_set", "selected_action"]
    assert schema["required"] == ["reasoning", "new_set", "selected_action"]
    assert "new_set" not in choice_schema(10)["properties"]


@pytest.mark.parametrize("text", [
    "<reasoning>none helps the tower</reasoning>\n\nSelected action is : new set",
    "Selected action is : a different set of actions",
    "**Selected action is**: ask for another set",
    "Selected action is: none, I ask for a different set of actions",
    "None of these build the tower. I would like to ask for a different set of actions.",
    "Please give me a new list of options.",
    "I request a fresh set.",
])
def test_requests_are_read(text):
    asked = parse_answer(text, 10, new_set=True)
    assert isinstance(asked, NewSet) and asked.phrase


@pytest.mark.parametrize("text,index", [
    ("There is no need to ask for a different set. Selected action is : 3", 3),
    ("Selected action is : 3\nI would like a different set next time.", 3),
    ("I would like a new set, but action 4 helps. Selected action is : 4", 4),
    ("Selected action is : 10", 10),
])
def test_a_valid_choice_always_wins(text, index):
    assert parse_answer(text, 10, new_set=True).index == index


@pytest.mark.parametrize("text", [
    "I don't want a new set of actions.",
    "Selected action is : not a new set",
    "The other actions are worse.",
    "No need to request a different set.",
    "Selected action is : the tallest one",
])
def test_no_request_without_asking(text):
    with pytest.raises(ParseError):
        parse_answer(text, 10, new_set=True)


def test_requests_only_where_invited():
    with pytest.raises(ParseError):
        parse_answer("Selected action is : new set", 10)


def test_json_field():
    ask = json.dumps({"reasoning": "nothing stacks", "new_set": True, "selected_action": 2})
    got = parse_answer(ask, 10, structured=True, new_set=True)
    assert got == NewSet(phrase="new_set: true", reasoning="nothing stacks")
    keep = json.dumps({"reasoning": "r", "new_set": False, "selected_action": 2})
    assert parse_answer(keep, 10, structured=True, new_set=True).index == 2
    assert parse_answer(ask, 10, structured=True).index == 2  # not invited: the number is read
    # "true" as a string is no JSON true
    weak = json.dumps({"reasoning": "r", "new_set": "true", "selected_action": 2})
    assert parse_answer(weak, 10, structured=True, new_set=True).index == 2
    # a model that ignores the schema may still ask in words
    assert isinstance(parse_answer("Selected action is : a new set", 10, structured=True, new_set=True), NewSet)


@settings(max_examples=200, deadline=None)
@given(n=st.integers(1, 20), prefix=st.text(max_size=60))
def test_paper_answers_are_never_requests(n, prefix):
    # whatever reasoning precedes it, a valid "Selected action is : n" is a choice
    text = f"<reasoning>{prefix} a different set of actions</reasoning>\nSelected action is : {n}"
    assert parse_answer(text, 20, new_set=True).index == n


def test_request_on_empty():
    assert new_set_request("") is None and new_set_request(None) is None


def _obs() -> Observation:
    objs = make_objects(["cube"] * 5)
    poses = tuple(Pose(position=(0.5 + 0.12 * i, -0.3 + 0.15 * (i % 2), 0.425)) for i in range(5))
    return Observation(state=SceneState(objects=objs, poses=poses), seed=7)


def _policy(replies, **opts):
    backend = ScriptedBackend(replies)
    policy = make_policy("llm", client=LLMClient("scripted", backend=backend), variant="tower_ask_new_set",
                         positions=("top", "next", "front"), **opts)
    return policy, backend


def test_policy_draws_fresh_sets_and_records_each_request():
    policy, backend = _policy(["Selected action is : new set", "I would like another set of actions.",
                               "Selected action is : 2"])
    d: Decision = policy.choose(_obs())
    assert d.action is not None and d.choice.index == 2 and d.attempts == 3
    assert [r.granted for r in d.new_sets] == [True, True] and not d.failures
    offered = [r.candidates for r in d.new_sets] + [d.candidates]
    assert offered[0] != offered[1] != offered[2]
    assert "ask for a different set" in backend.calls[0][0][0]["content"]
    assert len(d.calls) == 3


def test_requests_beyond_the_limit_are_reasks():
    policy, _ = _policy(["Selected action is : new set"] * 3 + ["Selected action is : 1"], max_new_sets=1,
                        max_reasks=5)
    d = policy.choose(_obs())
    assert [r.granted for r in d.new_sets] == [True, False, False]
    assert len(d.failures) == 2 and "new sets allowed" in d.failures[0].parse_error
    assert d.choice.index == 1 and d.attempts == 4


def test_endless_requests_end_the_step():
    policy, _ = _policy(["Selected action is : new set"] * 10, max_new_sets=2, max_reasks=2)
    d = policy.choose(_obs())
    assert d.action is None and len(d.new_sets) == 5 and len(d.failures) == 3 and d.attempts == 5


def test_other_variants_read_no_requests_unless_asked():
    backend = ScriptedBackend(["Selected action is : new set", "Selected action is : 1"])
    policy = make_policy("llm", client=LLMClient("scripted", backend=backend), variant="tower")
    d = policy.choose(_obs())
    assert not d.new_sets and len(d.failures) == 1
    backend = ScriptedBackend(["Selected action is : new set", "Selected action is : 1"])
    policy = make_policy("llm", client=LLMClient("scripted", backend=backend), variant="tower", new_set=True)
    assert len(policy.choose(_obs()).new_sets) == 1


def test_structured_request():
    backend = ScriptedBackend([json.dumps({"reasoning": "r", "new_set": True, "selected_action": 1}),
                               json.dumps({"reasoning": "r", "new_set": False, "selected_action": 3})])
    policy = make_policy("llm", client=LLMClient("scripted", backend=backend), variant="tower_ask_new_set",
                         structured=True)
    d = policy.choose(_obs())
    assert len(d.new_sets) == 1 and d.choice.index == 3
    schema = backend.calls[0][1].get("json_schema")
    assert schema is not None and "new_set" in schema["properties"]


def test_json_requests_beyond_the_limit_take_the_number():
    ask = json.dumps({"reasoning": "r", "new_set": True, "selected_action": 4})
    backend = ScriptedBackend([ask, ask, ask])
    policy = make_policy("llm", client=LLMClient("scripted", backend=backend), variant="tower_ask_new_set",
                         structured=True, max_new_sets=2)
    d = policy.choose(_obs())
    assert [r.granted for r in d.new_sets] == [True, True, False] and not d.failures
    assert d.choice.index == 4 and d.attempts == 3 and d.action == d.candidates[3]
