"""A key in the --api-base query string (or its password) reaches no store, file, report or output line."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from llmscaffold.backends import BackendError, LoopbackServer
from llmscaffold.backends.scrub import redact_url, reveal_url, scrub
from llmscaffold.core.cli.main import main

SECRET = "SECRET"  # shorter than a scrubbed environment value: masked for being a URL's query value


def _hits(root: Path, out: str, err: str, secret: str = SECRET) -> dict[str, int]:
    """Where the secret appears: every file under root (the store and its WAL included) and the output."""
    found = {str(p.relative_to(root)): p.read_bytes().count(secret.encode()) for p in root.rglob("*") if p.is_file()}
    found.update(stdout=out.count(secret), stderr=err.count(secret))
    return {k: n for k, n in found.items() if n}


def test_a_query_string_key_is_masked_everywhere_a_url_goes(tmp_path, capsys):
    run = ["run", "exp1", "--mode", "symbolic", "--sessions", "1", "--steps", "2", "--model", "openai/loopback",
           "--db", "s.db", "--no-progress"]
    bench = ["bench", "sphere-top-v1", "--models", "openai/loopback", "--db", "s.db", "--out", "bo", "--no-plot"]
    with LoopbackServer(reply="Selected action is : 1") as server:
        url = f"{server.url}?key={SECRET}&user=me-{SECRET}-2"
        # LiteLLM's OpenAI client appends the route after the query ("/v1?key=...chat/completions"),
        # so asked directly this server fails: the error line names the URL, which must be masked
        assert main([*run, "--api-base", url]) in (0, 2)
        assert main([*run, "--api-base", server.url]) == 0  # answers the next runs find in the cache
        assert main([*run, "--api-base", url, "--json"]) == 0
        assert main([*run, "--api-base", url]) == 0
        assert main([*bench, "--api-base", server.url]) == 0
        assert main([*bench, "--api-base", url, "--out", "bk"]) == 0  # rows, report and summaries, all written
        assert main([*bench, "--api-base", url, "--variants", "tower", "--out", "bf"]) in (0, 2)
    assert main(["report", "--db", "s.db", "--out", "rep"]) == 0
    assert main(["export", "--db", "s.db", "--out", "ex.jsonl"]) == 0
    out, err = capsys.readouterr()
    assert _hits(tmp_path, out, err) == {}
    stored = b"".join(p.read_bytes() for p in tmp_path.glob("s.db*"))
    assert b"key=***" in stored  # the run's config keeps where it was asked, masked


def test_an_unreachable_server_names_its_url_masked(tmp_path, capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed once the block ends: nothing listens there
    url = f"http://admin:pw-{SECRET}-77@127.0.0.1:{port}/v1?api_key={SECRET}"
    rc = main(["bench", "sphere-top-v1", "--models", "openai/nobody", "--api-base", url, "--db", "s.db",
               "--out", "bo", "--no-plot"])
    out, err = capsys.readouterr()
    assert rc == 2 and "cannot reach the server" in err
    assert _hits(tmp_path, out, err) == {}


@pytest.mark.parametrize("url,shown", [
    ("http://h:1/v1?key=SECRET", "http://h:1/v1?key=***"),
    ("http://h:1/v1?a=SECRET&b=&c=x", "http://h:1/v1?a=***&b=&c=***"),
    ("http://u:SECRET@h:1/v1?key=SECRET", "http://u:***@h:1/v1?key=***"),
    ("http://h:9/v1?key=***", "http://h:9/v1?key=***"),  # a stored one read back stays as it is
    ("http://h:1/v1", "http://h:1/v1"),
])
def test_redact_url_masks_every_query_value_and_password(url, shown):
    assert redact_url(url) == shown
    if "***" in url:  # masked before this process saw it: the real one must be given again
        with pytest.raises(BackendError, match="give the URL again"):
            reveal_url(shown)
    else:
        assert reveal_url(shown) == url
    if "SECRET" in url:  # once seen, the pair is masked in any text (an error naming the request's URL)
        assert SECRET not in scrub(f"POST {url.replace('/v1', '/v1/chat/completions')} failed")


def test_a_short_query_value_is_masked_in_its_url_only():
    redact_url("http://h:3/v1?c=x&v=1")
    assert scrub("src=x onerror, v=1, c=x") == "src=x onerror, v=1, c=x"  # ordinary text is left alone
    assert scrub("GET http://h:3/v1/chat?c=x&v=1") == "GET http://h:3/v1/chat?c=***&v=***"
