"""An --api-base with a query string (http://127.0.0.1:PORT/v1?key=K): the server receives the query on every
request, at the right path, and the values stay masked in the store and the output (issue 23, item 2's rest)."""

from __future__ import annotations

import pytest

from llmscaffold.backends import BackendError, LLMClient, LoopbackServer
from llmscaffold.core.cli.main import main

SECRET = "qs-secret-0123456789"
MSG = [{"role": "user", "content": "1 ) Put it"}]


def test_every_request_carries_the_query_at_the_chat_path_and_the_values_stay_masked(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test")
    db = tmp_path / "q.db"
    with LoopbackServer(reply="Selected action is : 1") as server:
        base = f"{server.url}?key={SECRET}&tenant=t1"
        argv = ["run", "--objects", "3 cubes", "--mode", "symbolic", "--sessions", "1", "--steps", "2",
                "--model", "openai/m", "--api-base", base, "--db", str(db), "--no-progress",
                "--policy-option", "structured=true"]
        assert main(argv) == 0
        assert main(["bench", "sphere-top-v1", "--models", "openai/m", "--api-base", base, "--items", "1",
                     "--no-plot", "--db", str(db),
                     "--out", str(tmp_path / "out")]) == 0
        paths = list(server.paths)
    assert len(paths) >= 3
    assert set(paths) == {f"/v1/chat/completions?key={SECRET}&tenant=t1"}, paths  # LiteLLM put it after the query
    out = capsys.readouterr()
    written = b"".join(p.read_bytes() for p in tmp_path.rglob("*") if p.is_file())
    assert SECRET not in out.out + out.err and SECRET.encode() not in written
    assert b"key=***" in written  # the address is recorded, masked


def test_the_query_reaches_the_server_for_scores_too_and_a_provider_that_cannot_send_it_is_one_line(monkeypatch):
    from llmscaffold.backends.loopback import positions

    monkeypatch.setenv("OPENAI_API_KEY", "sk-test")
    with LoopbackServer(logprobs=positions({"1": 0.7, "2": 0.3})) as server:
        client = LLMClient("openai/m", api_base=f"{server.url}?key={SECRET}")
        assert client.score(MSG, 2, "Selected action is : ").probs[0] == pytest.approx(0.7)
        assert server.paths == [f"/v1/chat/completions?key={SECRET}"]
        with pytest.raises(BackendError, match="has a query string") as err:
            LLMClient("hosted_vllm/m", api_base=f"{server.url}?key={SECRET}")
    assert SECRET not in str(err.value) and "key=***" in str(err.value)
