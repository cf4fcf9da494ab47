"""Registry resolution and the fake backends shipped with the package."""

from __future__ import annotations

import json

import pytest

from llmscaffold.backends import (
    BackendError, Completion, EchoBackend, FailingBackend, LLMClient, ScriptedBackend,
    TransientBackendError, get_backend, register_backend, registered,
)
from llmscaffold.backends import registry
from llmscaffold.core.base.types import UserError

MSG = [{"role": "system", "content": "be brief"}, {"role": "user", "content": "hello world"}]


def test_builtins_are_registered_like_user_backends():
    names = registered()
    for name in ("*", "local/", "scripted", "echo", "failing", "litellm/"):
        assert name in names


def test_exact_name_then_longest_prefix_then_fallback(monkeypatch):
    monkeypatch.setattr(registry, "_FACTORIES", dict(registry._FACTORIES))
    seen = []

    def make(tag):
        def factory(model, **opts):
            seen.append((tag, model, opts))
            return EchoBackend(model=model)
        return factory

    register_backend("mine/", make("short"))
    register_backend("mine/deep/", make("long"))
    register_backend("mine/exact", make("exact"))
    register_backend("*", make("fallback"))
    get_backend("mine/x", a=1)
    get_backend("mine/deep/y")
    get_backend("mine/exact")
    get_backend("whatever-else")
    assert [s[0] for s in seen] == ["short", "long", "exact", "fallback"]
    assert seen[0] == ("short", "mine/x", {"a": 1})


def test_user_backend_through_client(monkeypatch):
    monkeypatch.setattr(registry, "_FACTORIES", dict(registry._FACTORIES))

    class Upper:
        prefers_structured = False

        def complete(self, messages, params):
            return Completion(text=messages[-1]["content"].upper(), model="upper")

    register_backend("upper", lambda model, **o: Upper())
    out = LLMClient("upper").complete(MSG)
    assert out.text == "HELLO WORLD" and out.model == "upper" and out.attempts == 1


def test_bad_registration_and_empty_model_are_clear():
    with pytest.raises(BackendError, match="non-empty"):
        register_backend("", lambda m: None)
    with pytest.raises(BackendError, match="callable"):
        register_backend("x", 3)  # type: ignore[arg-type]
    with pytest.raises(BackendError, match="no model given"):
        get_backend("  ")


def test_backend_error_is_a_user_error():
    assert issubclass(BackendError, UserError)


def test_scripted_replies_in_order_then_runs_out():
    b = get_backend("scripted", replies=["one", "two"])
    assert isinstance(b, ScriptedBackend)
    assert b.complete(MSG, {}).text == "one"
    b.enqueue("three")
    assert [b.complete(MSG, {}).text for _ in range(2)] == ["two", "three"]
    with pytest.raises(BackendError, match="ran out of replies after 3 calls"):
        b.complete(MSG, {})
    assert len(b.calls) == 4


def test_scripted_callables_exceptions_and_cycle():
    b = ScriptedBackend([lambda m, p: f"t={p['temperature']}", TransientBackendError("boom"), "x"], cycle=True)
    assert b.complete(MSG, {"temperature": 0.5}).text == "t=0.5"
    with pytest.raises(TransientBackendError):
        b.complete(MSG, {})
    assert [b.complete(MSG, {"temperature": 0}).text for _ in range(2)] == ["x", "t=0"]


def test_echo_repeats_last_user_message_and_json_when_asked():
    b = get_backend("echo")
    assert b.complete(MSG, {}).text == "hello world"
    out = b.complete(MSG, {"json_schema": {"type": "object"}})
    assert json.loads(out.text) == {"echo": "hello world"}
    assert out.prompt_tokens == 4


def test_failing_kinds():
    with pytest.raises(BackendError, match="unknown kind"):
        FailingBackend(kind="nope")
    with pytest.raises(TransientBackendError) as info:
        FailingBackend(kind="rate_limit").complete(MSG, {})
    assert info.value.kind == "rate_limit"
    with pytest.raises(BackendError, match="garbage"):
        FailingBackend(kind="garbage").complete(MSG, {})
    b = get_backend("failing", kind="timeout", times=1, reply="fine")
    with pytest.raises(TransientBackendError):
        b.complete(MSG, {})
    assert b.complete(MSG, {}).text == "fine"


def test_unknown_model_names_the_model_and_the_way_out():
    with pytest.raises(BackendError) as info:
        get_backend("definitely-not-a-model")
    msg = str(info.value)
    assert "definitely-not-a-model" in msg and "local/smollm2" in msg
    assert "\n" not in msg
