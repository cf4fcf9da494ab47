"""Image parts: PNG checks, hash-only keys and records, text-only refusals, a loopback vision server."""

from __future__ import annotations

import base64
import hashlib
import json
import sqlite3
import urllib.error
import urllib.request

import numpy as np
import pytest

from llmscaffold.backends import (
    BackendError, EchoBackend, FailingBackend, LLMClient, LoopbackServer, MemoryCache, ScriptedBackend, SQLiteCache,
    cache_key,
)
from llmscaffold.backends.images import by_hash, data_uri, image_part, png_info, received_images
from llmscaffold.physics.render import encode_png


def _png(seed: int, w: int = 64, h: int = 48) -> bytes:
    return encode_png(np.random.default_rng(seed).integers(0, 256, size=(h, w, 3), dtype=np.uint8))


PNG_A, PNG_B = _png(1), _png(2)


def _msgs(png: bytes, text: str = "1 ) Put the red cube on top of the blue cube") -> list[dict]:
    return [{"role": "system", "content": "Choose one."},
            {"role": "user", "content": [{"type": "text", "text": text}, image_part(png)]}]


def test_png_info_decodes_every_row_and_refuses_damage():
    info = png_info(PNG_A)
    assert (info.width, info.height, info.nbytes) == (64, 48, len(PNG_A))
    assert info.sha256 == hashlib.sha256(PNG_A).hexdigest()
    for bad in (PNG_A[:-30], PNG_A[:40] + bytes([PNG_A[40] ^ 1]) + PNG_A[41:], b"GIF89a" + PNG_A[6:]):
        with pytest.raises(ValueError):
            png_info(bad)


def test_keys_and_stored_requests_name_the_image_by_hash(tmp_path):
    text_only = [{"role": "user", "content": "1 ) Put it"}]
    assert by_hash(text_only) is text_only  # a text request's key is what it always was
    ref = by_hash(_msgs(PNG_A))[1]["content"][1]["image_url"]["url"]
    assert ref == "sha256:" + hashlib.sha256(PNG_A).hexdigest()
    params = {"temperature": 0.0}
    key_a = cache_key("m", _msgs(PNG_A), params, 0)
    assert key_a == cache_key("m", _msgs(PNG_A), params, 0)  # same picture, same key
    assert key_a != cache_key("m", _msgs(PNG_B), params, 0)  # another picture, another key
    assert key_a != cache_key("m", _msgs(PNG_A, "2 ) Put it"), params, 0)
    cache = SQLiteCache(tmp_path / "c.sqlite")
    client = LLMClient("echo", cache=cache)
    client.complete(_msgs(PNG_A))
    client.complete_many([{"messages": _msgs(PNG_B)}])
    cache.close()
    rows = sqlite3.connect(tmp_path / "c.sqlite").execute("SELECT request, text FROM llm_responses").fetchall()
    assert len(rows) == 2
    b64 = base64.b64encode(PNG_A).decode()[:40]
    for request, _ in rows:
        assert "sha256:" in request and "base64" not in request and b64 not in request
        assert len(request) < 1000


def test_echo_fake_says_which_image_it_saw():
    out = LLMClient("echo").complete(_msgs(PNG_A))
    first, line = out.text.split("\n")
    assert first.startswith("1 ) Put the red cube")
    assert line == f"[image sha256:{hashlib.sha256(PNG_A).hexdigest()} 64x48]"


@pytest.mark.parametrize("backend", [EchoBackend(accepts_images=False), FailingBackend(),
                                     ScriptedBackend(["x"], accepts_images=False)])
def test_text_only_backends_refuse_in_one_line(backend):
    client = LLMClient("text-model", backend=backend)
    with pytest.raises(BackendError) as info:
        client.check_images()
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("model 'text-model' cannot take images")
    assert "--observation text" in msg
    with pytest.raises(BackendError, match="cannot take images"):
        client.complete(_msgs(PNG_A))  # and a request with a picture never reaches it
    assert getattr(backend, "calls", 0) in (0, [])


def test_the_embedded_model_and_gpt35_refuse_but_vision_and_own_servers_take_images(monkeypatch):
    from llmscaffold.backends.local import LocalLlamaBackend
    from llmscaffold.backends.litellm_backend import LiteLLMBackend

    assert LocalLlamaBackend.accepts_images is False
    assert "llama.cpp" in LocalLlamaBackend.text_only_reason
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test-not-real")
    assert LiteLLMBackend("gpt-3.5-turbo").accepts_images is False  # the paper's model reads text only
    assert LiteLLMBackend("gpt-4o").accepts_images is True
    assert LiteLLMBackend("openai/my-vlm", api_base="http://127.0.0.1:9/v1").accepts_images is True


def test_malformed_parts_are_one_line_errors():
    client = LLMClient("echo")
    for content, why in (([], "empty"), ([{"type": "audio"}], "not 'audio'"),
                         ([{"type": "image_url", "image_url": {"url": "data:image/png;base64,@@@"}}], "base64"),
                         ([{"type": "image_url", "image_url": {"url": "file:///etc/passwd"}}], "data URI")):
        with pytest.raises(BackendError, match=why):
            client.complete([{"role": "user", "content": content}])


def test_loopback_server_decodes_the_image_litellm_sends_and_the_cache_answers_the_repeat():
    with LoopbackServer(reply="Selected action is : 1") as server:
        client = LLMClient("openai/vlm", api_base=server.url, cache=MemoryCache())
        first = client.complete(_msgs(PNG_A))
        again = client.complete(_msgs(PNG_A))
        other = client.complete(_msgs(PNG_B))
        sent = server.requests[0]["messages"][1]["content"]
        assert len(server.requests) == 2  # the repeat came from the cache
        assert server.images[0] == [png_info(PNG_A)] and server.images[1] == [png_info(PNG_B)]
        assert sent[1] == {"type": "image_url", "image_url": {"url": data_uri(PNG_A)}}  # the standard part, as built
        assert not first.cached and again.cached and not other.cached
        body = json.dumps({"model": "x", "messages": [{"role": "user", "content": [
            {"type": "image_url", "image_url": {"url": data_uri(PNG_A[:-30])}}]}]}).encode()
        req = urllib.request.Request(server.url + "/chat/completions", data=body,
                                     headers={"Content-Type": "application/json"})
        with pytest.raises(urllib.error.HTTPError) as info:
            urllib.request.urlopen(req, timeout=10)
        assert info.value.code == 400  # a truncated PNG is refused, as a vision server would
    assert received_images(_msgs(PNG_B)) == [png_info(PNG_B)]
