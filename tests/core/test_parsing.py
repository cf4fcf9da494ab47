"""Parsing answers: the paper's free-text format, its variations, failures, and JSON mode."""

from __future__ import annotations

import json
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from llmscaffold.core import ParseError, parse_choice
from llmscaffold.core.parsing import CHOICE_SCHEMA, choice_schema, parse_structured


def test_ten_is_ten_not_one():
    # the released code read the first digit only
    assert parse_choice("<reasoning> x </reasoning>\n\nSelected action is : 10", 10).index == 10


@pytest.mark.parametrize("text,expected", [
    ("Selected action is : 3", 3),
    ("selected action is: 3", 3),
    ("**Selected action is: 3**", 3),
    ("**Selected action is:** 3", 3),
    ("## Selected action is : 4", 4),
    ("Selected action is : `5`", 5),
    ("Selected action is : <7>", 7),
    ("Selected action is : [2]", 2),
    ("Selected action is: Action 6", 6),
    ("Selected action is : 3) Put the red cube on top of the blue cube", 3),
    ("Selected action is #8.", 8),
    ("Selected action: 9", 9),
    ("Selected action is three.", 3),
    ("Action 3", 3),
    ("I think action 3 is the most interesting, since action 3 builds a tower.", 3),
    ("I would choose action 2 because action 5 does nothing.", 2),
    ("4", 4),
    ("```\nSelected action is : 2\n```", 2),
])
def test_formats(text, expected):
    assert parse_choice(text, 10).index == expected


def test_final_selected_mention_wins():
    text = "Selected action is : 2\nOn second thought...\nSelected action is : 7\nThat is my answer."
    assert parse_choice(text, 10).index == 7


def test_reasoning_from_tags_or_other_text():
    c = parse_choice("<reasoning> Stacking **builds** a tower. </reasoning>\n\nSelected action is : 4", 5)
    assert c.reasoning == "Stacking **builds** a tower."
    c = parse_choice("Stacking builds a tower.\nSelected action is : 4\n", 5)
    assert c.reasoning == "Stacking builds a tower."
    c = parse_choice("<reasoning> unclosed tag\nSelected action is : 1", 5)
    assert c.reasoning == "unclosed tag"


@pytest.mark.parametrize("text,match", [
    ("", "empty"),
    ("   \n", "empty"),
    ("Selected action is : 11", "outside 1..10"),
    ("Selected action is : 0", "outside 1..10"),
    ("Selected action is : none of them", "not followed by a number"),
    ("Selected action is : 3\nSelected action is : N/A", "not followed by a number"),
    ("Selected action is: 2.5", "not followed by a number"),
    ("I'm sorry, but I cannot choose among these actions.", "refuses"),
    ("None of these actions is interesting.", "refuses"),
    ("Action 3 or action 5, hard to say.", "several actions"),
    ("The cubes look nice.", "no 'Selected action is"),
    ("Action 12 looks best", "outside"),
])
def test_failures(text, match):
    with pytest.raises(ParseError, match=match):
        parse_choice(text, 10)


@pytest.mark.parametrize("text", [
    "Selected action " + "is   " * 2000 + "x",  # once took minutes (nested quantifiers)
    "Selected action" + " " * 20000 + "x",
    "Selected action is : " + "9" * 5000,
    "<reasoning>" * 3000,
    "action " * 5000,
])
def test_pathological_answers_fail_fast(text):
    import time

    t0 = time.perf_counter()
    with pytest.raises(ParseError):
        parse_choice(text, 10)
    assert time.perf_counter() - t0 < 2.0


def test_parse_error_is_value_error():
    assert issubclass(ParseError, ValueError)


def test_answer_naming_the_action_sentence():
    sentences = ["Put the red cube on top of the blue cube", "Put the blue cube next to the red cube"]
    c = parse_choice("Selected action is : Put the blue cube next to the red cube.", 2, sentences)
    assert c.index == 2
    with pytest.raises(ParseError):
        parse_choice("Selected action is : Put the blue cube next to the red cube.", 2)


# --- properties ---------------------------------------------------------------------------

_filler = st.text(alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="<>"),
                  max_size=80).filter(lambda t: "select" not in t.lower() and "action" not in t.lower())
_wrap = st.sampled_from(["{}", "**{}**", "`{}`", "*{}*", "__{}__"])
_sep = st.sampled_from([" : ", ": ", " :", " ", ":", " = ", " is "])


@settings(max_examples=200, deadline=None)
@given(n=st.integers(1, 40), data=st.data(), before=_filler, after=_filler, wrap=_wrap, sep=_sep,
       key=st.sampled_from(["Selected action is", "selected action is", "SELECTED ACTION IS", "Selected action"]))
def test_property_reads_the_number(n, data, before, after, wrap, sep, key):
    i = data.draw(st.integers(1, n))
    line = wrap.format(f"{key}{sep}{i}")
    text = f"<reasoning> {before} </reasoning>\n\n{line}\n{after}"
    choice = parse_choice(text, n)
    assert choice.index == i
    assert choice.reasoning == before.strip()


@settings(max_examples=150, deadline=None)
@given(nums=st.lists(st.integers(1, 30), min_size=1, max_size=5), filler=_filler)
def test_property_final_mention_wins(nums, filler):
    text = "\n".join(f"{filler}\nSelected action is : {k}" for k in nums)
    assert parse_choice(text, 30).index == nums[-1]


@settings(max_examples=150, deadline=None)
@given(n=st.integers(1, 20), extra=st.integers(1, 10_000), filler=_filler)
def test_property_rejects_out_of_range(n, extra, filler):
    with pytest.raises(ParseError, match="outside"):
        parse_choice(f"{filler}\nSelected action is : {n + extra}", n)


@settings(max_examples=300, deadline=None)
@given(text=st.text(max_size=300), n=st.integers(1, 20))
def test_property_never_crashes_never_out_of_range(text, n):
    try:
        choice = parse_choice(text, n)
    except ParseError:
        return
    assert 1 <= choice.index <= n


# --- structured mode ----------------------------------------------------------------------

def test_structured_roundtrip_and_fences():
    assert parse_structured('{"reasoning": "tall", "selected_action": 3}', 5).model_dump() == {
        "index": 3, "reasoning": "tall"}
    assert parse_structured('```json\n{"reasoning": "r", "selected_action": "2"}\n```', 5).index == 2
    assert parse_structured({"reasoning": "r", "selected_action": 4.0}, 5).index == 4
    assert parse_structured('Sure! {"selected_action": 1}', 5).index == 1


@pytest.mark.parametrize("text,match", [
    ("", "empty"),
    ("no json here", "no JSON object"),
    ('{"reasoning": "r", "selected_action": }', "not valid JSON"),
    ('{"reasoning": "r"}', "no 'selected_action'"),
    ('{"selected_action": 9}', "outside 1..5"),
    ('{"selected_action": "three"}', "not a whole number"),
    ('{"selected_action": true}', "not a whole number"),
    ('{"selected_action": 2.5}', "not a whole number"),
])
def test_structured_failures(text, match):
    with pytest.raises(ParseError, match=match):
        parse_structured(text, 5)


@settings(max_examples=100, deadline=None)
@given(reasoning=st.text(max_size=100), n=st.integers(1, 30), data=st.data())
def test_property_structured_roundtrip(reasoning, n, data):
    i = data.draw(st.integers(1, n))
    c = parse_structured(json.dumps({"reasoning": reasoning, "selected_action": i}), n)
    assert c.index == i and c.reasoning == reasoning.strip()


def test_schema():
    assert CHOICE_SCHEMA["required"] == ["reasoning", "selected_action"]
    assert CHOICE_SCHEMA["properties"]["selected_action"]["type"] == "integer"
    assert choice_schema(10)["properties"]["selected_action"]["maximum"] == 10
    assert CHOICE_SCHEMA["additionalProperties"] is False


# --- leniency that read a wrong action ------------------------------------------------------

@pytest.mark.parametrize("text,match", [
    ("Selected action is : -3", "selects action -3"),
    ("Selected action is : 1e1", "not followed by a number"),
    ("Selected action is : 3 or 4", "two actions (3 and 4)"),
    ("Selected action is : 3/4", "two actions"),
    ("I choose action 2 or action 5.", "two actions"),
    ("Selected action is : " + "1" + "0" * 25, "a number of 26 digits"),
    ("-2", "selects action -2"),
])
def test_wrong_readings_are_refused(text, match):
    with pytest.raises(ParseError, match=re.escape(match)):
        parse_choice(text, 10)


def test_a_huge_number_is_reported_as_given():
    with pytest.raises(ParseError) as err:
        parse_choice("Selected action is : 12345678901234567890123456", 10)
    assert "1000000000" not in str(err.value)


@pytest.mark.parametrize("text,expected", [
    ("Selected action is : 10", 10),
    ("Selected action is - 3", 3),  # a dash as a separator, not a sign
    ("Selected action is : 3 or 3", 3),
    ("Selected action is : 3\nor 4 would also do, but no.", 3),
    ("Selected action is : 3, because it stacks.", 3),
])
def test_forms_still_read(text, expected):
    assert parse_choice(text, 10).index == expected


@settings(max_examples=150, deadline=None)
@given(k=st.integers(1, 10), filler=_filler)
def test_property_a_negative_number_is_never_its_absolute_value(k, filler):
    with pytest.raises(ParseError):
        parse_choice(f"{filler}\nSelected action is : -{k}", 10)


@settings(max_examples=150, deadline=None)
@given(a=st.integers(1, 10), b=st.integers(1, 10), joiner=st.sampled_from([" or ", " / ", " and ", ", or "]))
def test_property_two_different_actions_are_no_choice(a, b, joiner):
    text = f"Selected action is : {a}{joiner}{b}"
    if a == b:
        assert parse_choice(text, 10).index == a
    else:
        with pytest.raises(ParseError, match="two actions"):
            parse_choice(text, 10)


@settings(max_examples=100, deadline=None)
@given(m=st.integers(1, 9), e=st.integers(0, 5))
def test_property_scientific_notation_is_not_its_mantissa(m, e):
    with pytest.raises(ParseError):
        parse_choice(f"Selected action is : {m}e{e}", 10)


SENTENCES = ["Put the red cube on top of the blue cube", "Put the green cube next to the red cube",
             "Put the blue cube on top of the green cube"]


@pytest.mark.parametrize("text", [
    "The correct answer is 1 ) Put the green cube next to the red cube.",   # 1 with 2's words
    "Selected action is : 3 ) Put the red cube on top of the green cube",  # 3 with no candidate's words
    "The answer is 2).\n\nThe action was 2) Put the blue cube on top of the green cube.",
])
def test_a_number_with_another_actions_words_is_no_choice(text):
    with pytest.raises(ParseError, match="another action's words"):
        parse_choice(text, 3, SENTENCES)


@pytest.mark.parametrize("text,index", [
    ("Selected action is : 2 ) Put the green cube next to the red cube", 2),   # number and words agree
    ("2) Put the green cube next to the red cube\n\nIt spreads the cubes out.", 2),  # the line echoed
    ("(3) put the blue cube on top of the green cube. A taller tower.", 3),
])
def test_a_number_with_its_own_words_is_read(text, index):
    assert parse_choice(text, 3, SENTENCES).index == index


def test_an_echoed_line_needs_the_candidates_words():
    with pytest.raises(ParseError):
        parse_choice("2) Put the blue cube next to the red cube\n\nnice", 3, SENTENCES)  # not candidate 2
    with pytest.raises(ParseError):
        parse_choice("2) Put the green cube next to the red cube\n\nnice", 3)  # no sentences to check
