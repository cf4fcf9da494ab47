"""The embedded model's decoding: same answers as llama-cpp-python's own path, with or without the
kept prompt prefix, on the paper's prompts at the default budget."""

from __future__ import annotations

import json

import pytest

from llmscaffold.core.base.types import Action, Pose, SceneState, make_objects
from llmscaffold.core.parsing import choice_schema
from llmscaffold.core.prompts import messages

pytestmark = pytest.mark.local_model


def _prompts(n: int = 3, variant: str = "interesting") -> list[list[dict[str, str]]]:
    objs = make_objects(["cube"] * 5)
    out = []
    for k in range(n):
        poses = [Pose(position=(0.5 + 0.12 * i, -0.3 + 0.15 * ((i + k) % 2), 0.425)) for i in range(5)]
        state = SceneState(objects=objs, poses=tuple(poses))
        history = [Action(source=(k + 1) % 5, target=k % 5, position="top")]
        cands = [Action(source=(i + k) % 5, target=(i + k + 1 + i % 3) % 5, position=("top", "next")[i % 2])
                 for i in range(10)]
        cands = [c for c in cands if c.source != c.target]
        out.append(messages(state, history, cands, variant=variant, structured=True))
    return out


def _backend(**kw):
    from llmscaffold.backends.local import LocalLlamaBackend

    return LocalLlamaBackend("local/smollm2", **kw)


PARAMS = {"max_tokens": 512, "temperature": 0.0, "json_schema": choice_schema(10)}


def test_answers_equal_llama_cpp_pythons_own_grammar_path():
    b = _backend()
    from llmscaffold.backends.local import _load

    llm, _ = _load(b.model, b.path, b.n_ctx, b.n_threads)
    for msgs in _prompts(2):
        ours = b.complete(msgs, PARAMS)
        grammar = b._grammar(llm, PARAMS["json_schema"], 512)
        text, usage, _ = b._chat_completion(llm, msgs, 512, 0.0, 0, grammar)
        assert ours.text == text and (ours.prompt_tokens, ours.completion_tokens) == usage
        json.loads(ours.text)


def test_kept_prefix_changes_nothing_at_temperature_zero():
    prompts = _prompts(4) + _prompts(2, variant="tower")
    reuse = [_backend(prefix_cache=True).complete(m, PARAMS) for m in prompts]
    fresh = [_backend(prefix_cache=False).complete(m, PARAMS) for m in prompts]
    assert [c.text for c in reuse] == [c.text for c in fresh]
    assert [c.completion_tokens for c in reuse] == [c.completion_tokens for c in fresh]


def test_samples_at_temperature_are_seeded():
    b = _backend()
    msgs = _prompts(1)[0]
    hot = dict(PARAMS, temperature=1.0)
    a, again = b.complete(msgs, dict(hot, seed=3)), b.complete(msgs, dict(hot, seed=3))
    assert a.text == again.text
    texts = {b.complete(msgs, dict(hot, seed=s)).text for s in range(6)}
    assert len(texts) > 1 and all(1 <= json.loads(t)["selected_action"] <= 10 for t in texts)


def test_free_text_stops_at_the_end_of_turn():
    out = _backend().complete(_prompts(1)[0], {"max_tokens": 512, "temperature": 0.0})
    assert out.finish_reason == "stop" and "<|im_end|>" not in out.text and out.completion_tokens < 512
