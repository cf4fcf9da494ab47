"""GBNF grammars for structured answers: bounded strings without deep nesting, checked before decoding."""

from __future__ import annotations

import re

import pytest

from llmscaffold.backends import BackendError
from llmscaffold.backends.grammar import UnsupportedSchema, schema_to_gbnf, string_bound
from llmscaffold.core.parsing import choice_schema


def _max_paren_depth(text: str) -> int:
    depth = best = 0
    for ch in re.sub(r'"(\\.|[^"\\])*"|\[(\\.|[^\]\\])*\]', "", text):  # literals and classes hold no groups
        depth += ch == "("
        best = max(best, depth)
        depth -= ch == ")"
    return best


@pytest.mark.parametrize("max_tokens", [16, 512, 2048, 100_000])
def test_choice_grammar_nesting_does_not_grow_with_the_bound(max_tokens):
    text = schema_to_gbnf(choice_schema(10), max_tokens)
    assert _max_paren_depth(text) <= 2
    bound = string_bound(choice_schema(10), max_tokens)
    assert f"char{{0,{bound}}}" in text and bound <= 1000
    assert '"\\"selected_action\\""' in text and '"10"' in text and '"11"' not in text


def test_default_bound_leaves_room_to_close_the_json():
    assert string_bound(choice_schema(10), 512) == 488  # 512 tokens less 24 for keys, number, braces
    two = {"type": "object", "properties": {"a": {"type": "string"}, "b": {"type": "string"}}}
    assert string_bound(two, 512) == 244
    assert string_bound(two, 10) == 8  # never below 8 characters


def test_enums_booleans_and_open_integers():
    schema = {"type": "object", "properties": {
        "pos": {"enum": ["top", "next"]}, "ok": {"type": "boolean"},
        "n": {"type": "integer", "minimum": 1}, "z": {"type": "integer"}}}
    text = schema_to_gbnf(schema, 64)
    assert '"\\"top\\"" | "\\"next\\""' in text and '"true" | "false"' in text
    assert "[1-9] [0-9]{0,17}" in text and '"-"?' in text


@pytest.mark.parametrize("schema", [
    {"type": "array"}, {"type": "object"}, {"type": "object", "properties": {"a": {"type": "object"}}},
    {"type": "object", "properties": {"a": {"type": "number"}}},
    {"type": "object", "properties": {"a": {"type": "integer", "minimum": 5, "maximum": 1}}},
])
def test_other_shapes_are_left_to_the_fallback(schema):
    with pytest.raises(UnsupportedSchema):
        schema_to_gbnf(schema, 64)


@pytest.mark.local_model
@pytest.mark.parametrize("max_tokens", [64, 512, 4096])
def test_llama_cpp_builds_the_choice_grammar_at_every_budget(max_tokens):
    from llmscaffold.backends.local import LocalLlamaBackend, _load, grammar_problem

    b = LocalLlamaBackend("local/smollm2")
    llm, _ = _load(b.model, b.path, b.n_ctx, b.n_threads)
    assert grammar_problem(llm, schema_to_gbnf(choice_schema(10), max_tokens)) is None


@pytest.mark.local_model
def test_a_grammar_llama_cpp_refuses_is_an_error_not_a_crash(monkeypatch):
    from llmscaffold.backends import LLMClient, local

    b = local.LocalLlamaBackend("local/smollm2")
    llm, _ = local._load(b.model, b.path, b.n_ctx, b.n_threads)  # the model the other tests load
    assert "cannot build" in local.grammar_problem(llm, "root ::= undefined-rule")
    # 300 nested groups: llama.cpp 0.3.38 refuses them (max 256), older ones build them; neither crashes
    deep = "root ::= " + "(" * 300 + '"a"' + ")" * 300
    assert local.grammar_problem(llm, deep) in (None, "llama.cpp cannot build the grammar for this JSON schema")
    # a schema whose grammar llama.cpp refuses: one line naming the model, and the process goes on
    monkeypatch.setattr(local, "grammar_for", lambda schema, max_tokens: "root ::= undefined-rule")
    client = LLMClient("local/smollm2", retries=0)
    with pytest.raises(BackendError) as info:
        client.complete([{"role": "user", "content": "hi"}], json_schema=choice_schema(3))
    msg = str(info.value)
    assert "local/smollm2" in msg and "grammar" in msg and "\n" not in msg
    assert client.complete([{"role": "user", "content": "hi"}], max_tokens=4).completion_tokens > 0


@pytest.mark.local_model
def test_the_fallback_converter_is_checked_too():
    from llmscaffold.backends import local

    b = local.LocalLlamaBackend("local/smollm2")
    llm, _ = local._load(b.model, b.path, b.n_ctx, b.n_threads)  # the model the other tests load
    nested = {"type": "object", "properties": {"a": {"type": "string"},
                                               "b": {"type": "object", "properties": {"c": {"type": "integer"}}}}}
    text = local.grammar_for(nested, 512)  # not flat: llama-cpp-python's converter
    problem = local.grammar_problem(llm, text)
    # where llama.cpp refuses it (0.3.38: its maxLength nesting), the backend says so instead of crashing
    if problem is not None:
        with pytest.raises(BackendError, match="grammar"):
            local.LocalLlamaBackend("local/smollm2").complete([{"role": "user", "content": "hi"}],
                                                               {"max_tokens": 512, "json_schema": nested})
