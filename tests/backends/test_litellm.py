"""The LiteLLM adapter: mock_response offline, and a real loopback server reached through LiteLLM."""

from __future__ import annotations

import time

import pytest

from llmscaffold.backends import BackendError, LLMClient, LoopbackServer, SQLiteCache, get_backend

MSG = [{"role": "system", "content": "Choose one and explain."}, {"role": "user", "content": "1 ) Put it"}]
SCHEMA = {"type": "object", "properties": {"selected_action": {"type": "integer"}}, "required": ["selected_action"]}


def loop_client(server: LoopbackServer, **kw) -> LLMClient:
    kw.setdefault("backoff_s", 0.01)
    return LLMClient("openai/loopback", api_base=server.url, api_key="sk-loopback-dummy", **kw)


def test_mock_response_gives_text_usage_and_cost():
    client = LLMClient("gpt-3.5-turbo", mock_response="Selected action is : 3")
    out = client.complete(MSG)
    assert out.text == "Selected action is : 3"
    assert out.model == "gpt-3.5-turbo" and not out.cached and out.error is None
    assert out.prompt_tokens > 0 and out.completion_tokens > 0
    assert out.cost_usd > 0  # gpt-3.5-turbo is in LiteLLM's bundled price map
    assert out.latency_s > 0


def test_missing_key_is_one_clear_line():
    with pytest.raises(BackendError) as info:
        get_backend("gpt-3.5-turbo")
    msg = str(info.value)
    assert msg == "model 'gpt-3.5-turbo': OPENAI_API_KEY is not set: export it or use --model local/smollm2"


def test_key_from_the_environment_is_enough(monkeypatch):
    monkeypatch.setenv("ANTHROPIC_API_KEY", "sk-ant-test")
    backend = get_backend("anthropic/claude-3-5-haiku-20241022")
    assert backend.prefers_structured is False


def test_ollama_needs_no_key():
    backend = get_backend("ollama_chat/llama3")  # has a default base URL: no key check fails
    assert backend.model == "ollama_chat/llama3" and backend.prefers_structured is False


def test_litellm_prefix_is_stripped():
    assert get_backend("litellm/gpt-4o", mock_response="x").model == "gpt-4o"


def test_loopback_success_sends_the_paper_defaults():
    with LoopbackServer(reply="<reasoning>tall</reasoning> Selected action is : 2") as server:
        out = loop_client(server).complete(MSG, max_tokens=64)
        body = server.requests[0]
    assert out.text.endswith("Selected action is : 2")
    assert out.cost_usd == 0.0 and out.completion_tokens == len(out.text.split())
    assert body["temperature"] == 0.0 and body["max_tokens"] == 64
    assert body["messages"] == MSG


def test_loopback_json_schema_is_sent_as_response_format():
    with LoopbackServer(reply='{"selected_action": 1}') as server:
        loop_client(server).complete(MSG, json_schema=SCHEMA)
        fmt = server.requests[0]["response_format"]
    assert fmt["type"] == "json_schema" and fmt["json_schema"]["schema"] == SCHEMA


def test_api_base_alone_is_enough_for_a_local_openai_server():
    with LoopbackServer(reply="hi") as server:
        assert LLMClient("openai/any", api_base=server.url).complete(MSG).text == "hi"


@pytest.mark.parametrize("status", [500, 429])
def test_server_error_then_retry_succeeds(status):
    with LoopbackServer(reply="fine", fail_first=2, fail_status=status) as server:
        out = loop_client(server, retries=3).complete(MSG)
        assert len(server.requests) == 3
    assert out.text == "fine" and out.attempts == 3


def test_garbage_answer_is_a_clear_error():
    with LoopbackServer(mode="garbage") as server:
        with pytest.raises(BackendError) as info:
            loop_client(server, retries=1).complete(MSG)
    msg = str(info.value)
    assert "openai/loopback" in msg and "garbage" in msg and "gave up after 2 tries" in msg


def test_server_down_is_a_clear_error():
    server = LoopbackServer().start()
    url = server.url
    server.stop()
    client = LLMClient("openai/loopback", api_base=url, api_key="sk-x", retries=1, backoff_s=0.01)
    with pytest.raises(BackendError) as info:
        client.complete(MSG)
    msg = str(info.value)
    assert "cannot reach the server" in msg and url in msg and "is it running" in msg
    assert info.value.completion is not None and info.value.completion.attempts == 2


def test_timeout_is_retried_then_reported():
    with LoopbackServer(mode="hang") as server:
        t0 = time.perf_counter()
        with pytest.raises(BackendError, match="timed out"):
            loop_client(server, retries=1, timeout=0.3).complete(MSG)
        assert time.perf_counter() - t0 < 10
        assert len(server.requests) == 2


def test_refused_key_is_not_retried():
    with LoopbackServer(mode="error", fail_status=401) as server:
        with pytest.raises(BackendError, match="API key was refused"):
            loop_client(server, retries=3).complete(MSG)
        assert len(server.requests) == 1


def test_concurrent_fan_out_through_litellm_overlaps():
    with LoopbackServer(reply=lambda m: m[-1]["content"], latency_s=0.2) as server:
        client = loop_client(server, max_concurrency=8)
        reqs = [{"messages": [{"role": "user", "content": f"q{i}"}]} for i in range(8)]
        t0 = time.perf_counter()
        out = client.complete_many(reqs)
        wall = time.perf_counter() - t0
    assert [c.text for c in out] == [f"q{i}" for i in range(8)]
    assert wall < 8 * 0.2 / 2  # serial would take 1.6 s


def test_loopback_key_stays_out_of_the_store(tmp_path):
    secret = "sk-loopback-SECRET-9876543210"
    with LoopbackServer(reply="stored answer") as server:
        url = server.url
        client = LLMClient("openai/loopback", api_base=server.url, api_key=secret,
                           cache=SQLiteCache(tmp_path / "s.sqlite"))
        client.complete(MSG)
        client.cache.close()
    blob = b"".join(p.read_bytes() for p in tmp_path.iterdir())
    assert b"stored answer" in blob and url.encode() not in blob  # the address is not part of what was asked
    assert secret.encode() not in blob


def test_loopback_server_in_a_child_process():
    from llmscaffold.backends import LoopbackProcess

    with LoopbackProcess(reply="from the child", fail_first=1) as proc:
        out = LLMClient("openai/child", api_base=proc.url, retries=2, backoff_s=0.01).complete(MSG)
        url = proc.url
    assert out.text == "from the child" and out.attempts == 2
    with pytest.raises(BackendError, match="cannot reach"):  # stopped means gone
        LLMClient("openai/child", api_base=url, retries=0).complete(MSG)


def test_api_key_stays_out_of_logs_and_error_messages(caplog):
    import logging

    secret = "sk-loopback-LOGS-5555555555"
    caplog.set_level(logging.DEBUG)
    with LoopbackServer(reply="fine", fail_first=1) as server:
        client = LLMClient("openai/loopback", api_base=server.url, api_key=secret, retries=1, backoff_s=0.01)
        assert client.complete(MSG).text == "fine"
        assert "retry 1/1" in caplog.text  # the retry was logged...
    with LoopbackServer(mode="error", fail_status=401) as server:
        with pytest.raises(BackendError) as info:
            LLMClient("openai/loopback", api_base=server.url, api_key=secret).complete(MSG)
    assert secret not in caplog.text and secret not in str(info.value)  # ...without the key
    assert secret not in repr(client.backend) and secret not in repr(client)
