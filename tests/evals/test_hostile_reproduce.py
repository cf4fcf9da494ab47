"""Hostile `reproduce`: a user's own server (--api-base, --timeout), and a dry run that says what is missing."""

from __future__ import annotations

from llmscaffold.backends import LoopbackServer
from llmscaffold.core.cli.main import main
from llmscaffold.core.store import RunStore


def test_dry_run_without_the_key_says_it_is_missing(capsys, monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    assert main(["reproduce", "--dry-run", "--model", "gpt-3.5-turbo", "--sessions", "2"]) == 0
    out = capsys.readouterr().out
    assert "cost: about $" in out
    missing = [ln for ln in out.splitlines() if ln.startswith("missing:")]
    assert len(missing) == 1 and "OPENAI_API_KEY" in missing[0] and "the run would fail" in missing[0]
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test-dummy-key")
    assert main(["reproduce", "--dry-run", "--model", "gpt-3.5-turbo", "--sessions", "2"]) == 0
    assert "missing:" not in capsys.readouterr().out


def test_reproduce_reaches_the_users_own_server(tmp_path, capsys):
    with LoopbackServer() as server:
        assert main(["reproduce", "--dry-run", "--model", "openai/mine", "--api-base", server.url]) == 0
        assert "missing:" not in capsys.readouterr().out  # a local server takes any key
        assert main(["reproduce", "--model", "openai/mine", "--api-base", server.url, "--timeout", "30",
                     "--db", str(tmp_path / "r.db"), "--out", str(tmp_path / "out"), "--sessions", "1",
                     "--steps", "1", "--mode", "symbolic", "--no-snapshots", "--no-progress"]) == 0
        asked, url = len(server.requests), server.url
    assert asked >= 1
    with RunStore(tmp_path / "r.db") as store:
        llm = [r for r in store.runs() if r.config["policy"] == "llm"]
    assert llm and all(r.config["policy_options"]["client_options"] == {"api_base": url, "timeout": 30.0}
                       for r in llm)
