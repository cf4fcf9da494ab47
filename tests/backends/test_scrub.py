"""No credential is written: keys echoed by a model, api_base passwords, retried faults."""

from __future__ import annotations

import json
import sqlite3

import pytest

from llmscaffold.backends import FailingBackend, LLMClient, LoopbackServer, MemoryCache, SQLiteCache
from llmscaffold.backends.scrub import check_api_base, is_credential_name, redact_url, reveal_url, scrub
from llmscaffold.backends.types import BackendError
from llmscaffold.core.cli.main import main
from llmscaffold.core.store import RunStore

KEY = "sk-test-SECRET123"
MSG = [{"role": "user", "content": "choose"}]


@pytest.mark.parametrize("name,secret", [
    ("OPENAI_API_KEY", True), ("ANTHROPIC_API_KEY", True), ("HF_TOKEN", True), ("AZURE_AD_TOKEN", True),
    ("AWS_SECRET_ACCESS_KEY", True), ("MY_SERVICE_SECRET", True), ("DB_PASSWORD", True), ("GITHUB_PAT", True),
    ("PWD", False), ("PATH", False), ("TOKENIZERS_PARALLELISM", False), ("SSH_AUTH_SOCK", False),
    ("OPENAI_API_BASE", False),
])
def test_credential_names(name, secret):
    assert is_credential_name(name) is secret


def test_scrub_masks_env_credentials_and_url_passwords_only(monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", KEY)
    monkeypatch.setenv("SHORT_TOKEN", "abc")  # too short to scrub: it would mangle ordinary text
    monkeypatch.setenv("SOME_BASE", "http://bob:hunter2hunter2@example.org/v1")
    out = scrub(f"key {KEY}, abc, pw hunter2hunter2, cwd")
    assert out == "key ***, abc, pw ***, cwd"
    assert scrub(None) is None


def test_redact_url_keeps_the_real_one_in_memory_only():
    real = "http://user:PASSWORD-42xyz@127.0.0.1:9/v1"
    shown = redact_url(real)
    assert shown == "http://user:***@127.0.0.1:9/v1"
    assert reveal_url(shown) == real
    assert "PASSWORD-42xyz" not in scrub(f"failed at {real}")
    assert redact_url(shown) == shown  # a stored (redacted) config read back stays as it is
    with pytest.raises(BackendError, match="never stored"):
        reveal_url("http://other:***@host/v1")


@pytest.mark.parametrize("url", ["", "   ", "ftp://host/x", "not a url", "http://", "http://host:port/v1"])
def test_check_api_base_refuses_empty_and_non_urls(url):
    with pytest.raises(BackendError):
        check_api_base(url)


def test_a_key_echoed_in_an_answer_reaches_neither_the_result_nor_the_cache(monkeypatch, tmp_path):
    monkeypatch.setenv("OPENAI_API_KEY", KEY)
    cache = SQLiteCache(tmp_path / "c.db")
    with LoopbackServer(reply=f"Selected action is : 1 (my key is {KEY})") as server:
        client = LLMClient("openai/echoing", cache=cache, api_base=server.url)
        first = client.complete(MSG)
        again = client.complete(MSG)
    assert KEY not in first.text and "***" in first.text and again.cached
    cache.close()
    assert KEY.encode() not in (tmp_path / "c.db").read_bytes()
    wal = tmp_path / "c.db-wal"
    assert not wal.exists() or KEY.encode() not in wal.read_bytes()


def test_memory_cache_rows_are_scrubbed(monkeypatch):
    from llmscaffold.backends import Completion

    monkeypatch.setenv("ANTHROPIC_API_KEY", KEY)
    cache = MemoryCache()
    cache.put("m", MSG, {}, 0, Completion(text=f"x {KEY}", model="m"))
    assert KEY not in cache.get("m", MSG, {}, 0).text


def test_an_api_base_password_is_in_no_error_and_no_identity(monkeypatch):
    real = "http://user:PASSWORD-77abc@127.0.0.1:1/v1"  # port 1: nothing listens
    client = LLMClient("openai/x", api_base=real, retries=0)
    assert "PASSWORD-77abc" not in json.dumps(client._identity)
    with pytest.raises(BackendError) as err:
        client.complete(MSG)
    assert "PASSWORD-77abc" not in str(err.value)
    assert "PASSWORD-77abc" not in (err.value.completion.error or "")


def test_retries_leave_a_trace():
    client = LLMClient("failing", backend=FailingBackend(kind="server", times=2), backoff_s=0.0)
    out = client.complete(MSG)
    assert out.attempts == 3 and len(out.retry_errors) == 2 and "server" in out.retry_errors[0]
    call = out.to_model_call()
    assert call.attempts == 3 and call.retry_errors == out.retry_errors


def test_loopback_http_500s_are_recorded_with_the_answer():
    with LoopbackServer(reply="Selected action is : 1", fail_first=2) as server:
        out = LLMClient("openai/flaky", api_base=server.url, backoff_s=0.0).complete(MSG)
    assert out.attempts == 3 and len(out.retry_errors) == 2


def _all_text(db) -> bytes:
    data = b""
    for suffix in ("", "-wal"):
        p = db.with_name(db.name + suffix)
        if p.exists():
            data += p.read_bytes()
    return data


def test_run_export_and_report_hold_no_key(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("OPENAI_API_KEY", KEY)
    password = "BASEPASS-9911zz"
    db = tmp_path / "k.db"
    with LoopbackServer(reply=f"<reasoning>{KEY}</reasoning>\nSelected action is : 1") as server:
        base = server.url.replace("http://", f"http://user:{password}@")
        rc = main(["run", "--objects", "3 cubes", "--mode", "symbolic", "--sessions", "1", "--steps", "2",
                   "--model", "openai/leaky", "--api-base", base, "--db", str(db), "--no-progress", "--json"])
        assert rc == 0, capsys.readouterr().err
        run_id = json.loads(capsys.readouterr().out)["run_id"]
        assert len(server.requests) >= 2
    with RunStore(db) as store:
        config = store.run(run_id).config
        steps = list(store.steps(run_id))
    assert config["policy_options"]["client_options"]["api_base"].startswith("http://user:***@")
    assert "***" in steps[0].decision.raw_response
    assert main(["export", "--db", str(db), "--run", run_id, "--out", str(tmp_path / "rows.jsonl")]) == 0
    assert main(["report", "--db", str(db), "--out", str(tmp_path / "rep"), "--no-snapshots", "--no-exact"]) == 0
    written = capsys.readouterr()
    with sqlite3.connect(db) as conn:
        rows = conn.execute("SELECT r.request, COALESCE(t.text, r.text) FROM llm_responses r"
                            " LEFT JOIN answer_texts t ON t.sha256 = r.text_sha").fetchall()  # a long answer once
    assert rows
    for secret in (KEY, password):
        assert secret.encode() not in _all_text(db)
        assert all(secret not in r[0] and secret not in r[1] for r in rows)
        assert secret not in (tmp_path / "rows.jsonl").read_text()
        for f in (tmp_path / "rep").rglob("*"):
            if f.is_file():
                assert secret.encode() not in f.read_bytes(), f
        assert secret not in written.out + written.err


def test_bench_rows_and_report_hold_no_key(monkeypatch, tmp_path):
    monkeypatch.setenv("OPENAI_API_KEY", KEY)
    db = tmp_path / "b.db"
    with LoopbackServer(reply=f"Selected action is : 1, and {KEY}") as server:
        assert main(["bench", "sphere-top-v1", "--models", "openai/leaky", "--api-base", server.url,
                     "--db", str(db), "--out", str(tmp_path / "out"), "--no-plot"]) == 0
    with RunStore(db) as store:
        rows = list(store.bench_results())
    assert rows and all("***" in r["raw_response"] for r in rows)
    assert KEY.encode() not in _all_text(db)
    assert all(KEY.encode() not in f.read_bytes() for f in (tmp_path / "out").rglob("*") if f.is_file())
