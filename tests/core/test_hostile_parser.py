"""Hostile answers to the parser: an answer naming two different numbers as its selection is no choice."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from llmscaffold.core.parsing import ParseError, parse_answer, parse_choice

# every way seen (or likely) of listing two actions after the key phrase
SEPARATORS = [", ", ",", " , ", "; ", " or ", ", or ", " and ", ", and ", "/", " / ", " & ", " + ", " | ",
              " then ", ", then ", " - ", "-", " to ", " ", "  ", ", action ", " or action ", " and #"]


@pytest.mark.parametrize("sep", SEPARATORS)
def test_two_numbers_as_the_selection_are_refused(sep):
    with pytest.raises(ParseError):  # "two actions", or for "2,3" (one number to Python) no number
        parse_choice(f"Selected action is : 2{sep}3", 5)


@given(a=st.integers(1, 9), b=st.integers(1, 9), sep=st.sampled_from(SEPARATORS),
       lead=st.sampled_from(["Selected action is : ", "Selected action is ", "I choose action ", "My choice: "]))
def test_any_two_different_numbers_are_no_choice_and_one_repeated_is(a, b, sep, lead):
    text = f"{lead}{a}{sep}{b}"
    if a == b:  # the same action twice is that action ("1,1" reads as a thousands number: refused)
        if sep != ",":
            assert parse_choice(text, 9).index == a
    else:
        with pytest.raises(ParseError):
            parse_choice(text, 9)
        with pytest.raises(ParseError):
            parse_answer(text, 9, structured=True)  # the free-text fallback of a JSON answer too


@pytest.mark.parametrize("text,index", [
    ("Selected action is : 2, because it keeps 3 objects standing", 2),
    ("Selected action is : 2. 3 would topple the tower", 2),
    ("Selected action is : 2 (3 objects stay on the table)", 2),
    ("Selected action is : 2\n3 objects remain", 2),
    ("Selected action is: 4, as 1 and 2 fall", 4),
])
def test_a_number_that_is_not_a_second_selection_is_kept(text, index):
    assert parse_choice(text, 5).index == index
