"""Score mode in the backends: exact embedded scores against brute force, logprobs over loopback,
refusals in one line, and the cache keyed on the method."""

import math

import numpy as np
import pytest

from llmscaffold.backends import BackendError, LLMClient, LoopbackServer, MemoryCache, SQLiteCache
from llmscaffold.backends.litellm_score import numbers_from_logprobs
from llmscaffold.backends.loopback import positions
from llmscaffold.core.choice_score import FREE_TEXT_PREFIX, JSON_PREFIX

MSGS = [{"role": "system", "content": "Choose one of the numbered actions."},
        {"role": "user", "content": "Possible actions:\n" + "\n".join(f"{i} ) Put the red cube on top of cube {i}"
                                                                      for i in range(1, 13))}]


# ---------------------------------------------------------------- embedded model (exact)

def _brute_force(llm, messages, prefix, n):
    """P(d) for d in 1..n, each full sequence evaluated from scratch, token by token."""
    import llama_cpp

    from llmscaffold.backends.llama_decode import prompt_text
    from llmscaffold.backends.llama_score import digit_mask

    text, add_bos = prompt_text(llm, messages)
    digits = digit_mask(llm)
    out, parts = [], []
    for d in range(1, n + 1):
        seq = llm.tokenize(f"{text}{prefix}{d}".encode(), add_bos=add_bos, special=True)
        own = llm.tokenize(f"{text}{prefix}".encode(), add_bos=add_bos, special=True)
        k = len(own)
        while seq[:k] != own[:k]:  # the prefix's last tokens may merge with the number's
            k -= 1
        llm.reset()
        llm._ctx.kv_cache_clear()
        llm.eval(seq[:k])
        logp, tokens = 0.0, []
        for tok in seq[k:]:
            z = np.ctypeslib.as_array(llama_cpp.llama_get_logits_ith(llm._ctx.ctx, -1), shape=(llm.n_vocab(),))
            p = np.exp(z.astype(np.float64) - z.max())
            p /= p.sum()
            logp += math.log(p[tok])
            tokens.append(float(p[tok]))
            llm.eval([tok])
        z = np.ctypeslib.as_array(llama_cpp.llama_get_logits_ith(llm._ctx.ctx, -1), shape=(llm.n_vocab(),))
        p = np.exp(z.astype(np.float64) - z.max())
        p /= p.sum()
        end = float(p[~digits].sum())
        out.append(math.exp(logp) * end)
        parts.append((tokens, end, seq[k:]))
    llm.reset()
    return out, parts


@pytest.mark.slow
@pytest.mark.local_model
@pytest.mark.parametrize("prefix", [FREE_TEXT_PREFIX, JSON_PREFIX])
def test_embedded_scores_match_brute_force(prefix):
    from llmscaffold.backends.local import LocalLlamaBackend, _load
    from llmscaffold.backends.types import ScoreOptions

    backend = LocalLlamaBackend("local/smollm2")
    scores = backend.score(MSGS, ScoreOptions(n=12, prefix=prefix))
    llm, lock = _load(backend.model, backend.path, backend.n_ctx, backend.n_threads)
    with lock:
        expected, parts = _brute_force(llm, MSGS, prefix, 12)
    assert len(scores.probs) == 12
    np.testing.assert_allclose(scores.probs, expected, rtol=2e-3, atol=1e-9)
    assert 0 < sum(scores.probs) <= 1 + 1e-9
    # "1" is P(token 1) x P(no digit next): it excludes "10".."12", which start with the same token
    tokens1, end1, seq1 = parts[0]
    tokens10, _, seq10 = parts[9]
    if seq10[: len(seq1)] == seq1:  # digits are tokens of their own (SmolLM2): "10" is "1" then "0"
        assert tokens10[0] == pytest.approx(tokens1[0])
        assert scores.probs[0] == pytest.approx(tokens1[0] * end1, rel=2e-3)
        assert end1 < 1.0
        assert scores.probs[0] + scores.probs[9] + scores.probs[10] + scores.probs[11] <= tokens1[0] * (1 + 2e-3)
    # the shared prompt is evaluated once: one branch token per distinct number prefix
    assert scores.completion_tokens <= 12 + 3


@pytest.mark.slow
@pytest.mark.local_model
def test_embedded_score_through_the_client_is_cached_and_normalised(tmp_path):
    client = LLMClient("local/smollm2", cache=SQLiteCache(tmp_path / "c.sqlite"))
    first = client.score(MSGS, 5, FREE_TEXT_PREFIX)
    again = client.score(MSGS, 5, FREE_TEXT_PREFIX)
    assert not first.cached and again.cached and again.probs == pytest.approx(first.probs)
    assert sum(first.normalised()) == pytest.approx(1.0)
    assert first.mass <= 1 + 1e-9 and len(first.probs) == 5


# ---------------------------------------------------------------- LiteLLM: logprobs over loopback

def test_numbers_from_logprobs_single_tokens_and_termination():
    content = positions({"3": 0.5, "1": 0.3, "10": 0.1, "x": 0.1}, {"\n": 0.8, "0": 0.2})
    p = numbers_from_logprobs(content, 10)
    # the chosen "3" ended: x P(no digit next) = 0.8; the others are the top-20's probabilities
    assert p[2] == pytest.approx(0.5 * 0.8)
    assert p[0] == pytest.approx(0.3) and p[9] == pytest.approx(0.1)
    assert p[1] == 0.0 and sum(p) <= 1


def test_numbers_from_logprobs_multi_token_on_the_chosen_path():
    content = positions({" ": 0.9, "x": 0.1}, {"1": 0.6, "2": 0.4}, {"0": 0.5, "}": 0.5}, {"}": 1.0})
    p = numbers_from_logprobs(content, 10)
    assert p[0] == pytest.approx(0.9 * 0.6 * 0.5)  # "1", then no digit
    assert p[9] == pytest.approx(0.9 * 0.6 * 0.5 * 1.0)  # "1" then "0", then no digit
    assert p[1] == pytest.approx(0.9 * 0.4)


def test_litellm_scores_from_the_loopback_server_and_cache_by_method():
    content = positions({"2": 0.7, "1": 0.2, "4": 0.05}, {"\n": 1.0})
    with LoopbackServer(reply="2", logprobs=content) as server:
        cache = MemoryCache()
        client = LLMClient("openai/loop", cache=cache, api_base=server.url)
        s = client.score(MSGS, 4, FREE_TEXT_PREFIX)
        assert s.probs == pytest.approx([0.2, 0.7, 0.0, 0.05])
        body = server.requests[-1]
        assert body["logprobs"] is True and body["top_logprobs"] == 20 and body["max_tokens"] == 3
        assert body["messages"][-1] == {"role": "assistant", "content": FREE_TEXT_PREFIX}
        # a generate answer of the same messages is another key; a second score is a hit
        gen = client.complete(MSGS)
        assert not gen.cached and gen.text == "2"
        again = client.score(MSGS, 4, FREE_TEXT_PREFIX)
        assert again.cached and again.probs == pytest.approx(s.probs)
        assert len(server.requests) == 2 and len(cache) == 2
        # another prefix or n is another question
        assert not client.score(MSGS, 4, JSON_PREFIX).cached


def test_a_provider_without_logprobs_is_refused_in_one_line_and_nothing_is_cached():
    with LoopbackServer(reply="Selected action is : 1") as server:  # returns no logprobs
        cache = MemoryCache()
        client = LLMClient("openai/loop", cache=cache, api_base=server.url, retries=0)
        with pytest.raises(BackendError) as err:
            client.score(MSGS, 3, FREE_TEXT_PREFIX)
        assert "returned no logprobs" in str(err.value) and "--choice generate" in str(err.value)
        assert "\n" not in str(err.value) and len(cache) == 0


def test_a_backend_without_score_is_refused_before_asking():
    cache = MemoryCache()
    client = LLMClient("scripted", cache=cache, replies=["Selected action is : 1"])
    with pytest.raises(BackendError, match="cannot score candidates") as err:
        client.check_score()
    assert "--choice generate" in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(BackendError, match="cannot score candidates"):
        client.score(MSGS, 3, FREE_TEXT_PREFIX)
    assert len(cache) == 0


def test_a_mock_response_model_is_refused():
    client = LLMClient("gpt-4o-mini", mock_response="1")
    with pytest.raises(BackendError, match="no logprobs"):
        client.score(MSGS, 3, FREE_TEXT_PREFIX)
