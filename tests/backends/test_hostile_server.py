"""Hostile servers reached through LiteLLM: one that trickles a byte at a time, one that answers without end."""

from __future__ import annotations

import socket
import sqlite3
import threading
import time

import pytest

from llmscaffold.backends import BackendError, LLMClient

MSG = [{"role": "system", "content": "Choose one."}, {"role": "user", "content": "1 ) Put it"}]


class RawServer:
    """A loopback TCP server whose every connection is handled by `serve(conn)` (a context manager)."""

    def __init__(self, serve) -> None:
        self.serve, self.connections = serve, 0
        self.stopped = threading.Event()
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.url = f"http://127.0.0.1:{self.sock.getsockname()[1]}/v1"

    def __enter__(self) -> "RawServer":
        threading.Thread(target=self._accept, daemon=True).start()
        return self

    def __exit__(self, *exc) -> None:
        self.stopped.set()
        self.sock.close()

    def _accept(self) -> None:
        while not self.stopped.is_set():
            try:
                conn, _ = self.sock.accept()
            except OSError:
                continue
            self.connections += 1
            threading.Thread(target=self._one, args=(conn,), daemon=True).start()

    def _one(self, conn: socket.socket) -> None:
        with conn:
            conn.settimeout(5)
            try:
                conn.recv(65536)  # the request (small: one short chat)
                self.serve(conn, self.stopped)
            except OSError:
                pass


def trickle(conn: socket.socket, stopped: threading.Event) -> None:
    """A status line, then one header byte every 0.2 s: never a whole answer, never silent long."""
    conn.sendall(b"HTTP/1.1 200 OK\r\n")
    while not stopped.wait(0.2):
        conn.sendall(b"X")


def _client(url: str, **kw) -> LLMClient:
    return LLMClient("openai/hostile", api_base=url, api_key="sk-dummy", backoff_s=0.01, **kw)


def _within(seconds: float, fn) -> BaseException | None:
    """Run fn in a thread; fail the test if it is still running after `seconds` (the bug: forever)."""
    box: dict = {}

    def target() -> None:
        try:
            fn()
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            box["error"] = exc

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), f"the call was still running after {seconds} s"
    return box.get("error")


def test_a_trickling_server_meets_the_total_deadline_and_is_retried_as_transient():
    with RawServer(trickle) as server:
        client = _client(server.url, retries=1, timeout=1.5)  # LiteLLM's import is not the call's time
        t0 = time.perf_counter()
        error = _within(30, lambda: client.complete(MSG))
        took = time.perf_counter() - t0
    assert isinstance(error, BackendError)
    assert "timed out" in str(error) and "1.5 s" in str(error) and "gave up after 2 tries" in str(error)
    assert error.completion.attempts == 2  # retried as a transient failure
    assert 2.5 < took < 15
    assert server.connections == 2


@pytest.mark.parametrize("bad", [0, -1, float("inf"), float("nan"), "soon"])
def test_a_bad_deadline_is_one_line(bad):
    with pytest.raises(BackendError, match="timeout must be a number of seconds > 0"):
        _client("http://127.0.0.1:9/v1", timeout=bad)


def test_the_default_deadline_is_minutes_not_forever():
    from llmscaffold.backends.litellm_backend import DEFAULT_TIMEOUT_S

    backend = _client("http://127.0.0.1:9/v1").backend
    assert backend.deadline_s == DEFAULT_TIMEOUT_S and 60 <= DEFAULT_TIMEOUT_S <= 600


def test_a_huge_answer_is_cut_at_the_cap_and_the_cut_is_recorded(tmp_path):
    from pathlib import Path

    from llmscaffold.backends import LoopbackServer
    from llmscaffold.backends.client import MAX_ANSWER_CHARS
    from llmscaffold.core.cli.main import main
    from llmscaffold.core.store import RunStore

    huge = "Selected action is : 1 " + "x" * (5 * MAX_ANSWER_CHARS)
    db = tmp_path / "h.db"
    with LoopbackServer(reply=huge) as server:
        argv = ["run", "--objects", "3 cubes", "--mode", "symbolic", "--sessions", "1", "--steps", "2",
                "--model", "openai/huge", "--api-base", server.url, "--db", str(db), "--no-progress"]
        assert main(argv) == 0
    with RunStore(db) as store:
        (run,) = store.runs()
        steps = list(store.steps(run.run_id))
    for s in steps:
        assert len(s.decision.raw_response) == MAX_ANSWER_CHARS
        assert s.decision.choice.index == 1
        assert [c.finish_reason for c in s.decision.calls] == ["truncated"]
    conn = sqlite3.connect(db)
    conn.execute("VACUUM")
    conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")  # the WAL's page copies are not what is kept
    conn.close()
    stored = sum(p.stat().st_size for p in Path(db).parent.glob(Path(db).name + "*"))
    # one answer (both steps got the same), kept once for the step records and the response cache, never 5 MB
    assert stored < 1.3 * MAX_ANSWER_CHARS
    assert MAX_ANSWER_CHARS == 1_000_000


def test_a_run_showing_pictures_to_a_server_that_refuses_them_says_so_in_one_line(tmp_path, capsys):
    from llmscaffold.backends import LoopbackServer
    from llmscaffold.core.cli.main import main

    with LoopbackServer(mode="error", fail_status=500) as server:
        rc = main(["run", "--objects", "3 cubes", "--mode", "symbolic", "--sessions", "2", "--steps", "1",
                   "--model", "openai/textonly", "--api-base", server.url, "--observation", "text+image",
                   "--db", str(tmp_path / "i.db"), "--no-progress"])
        asked = len(server.requests)
    assert rc == 2
    errors = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("llmscaffold run: error:")]
    assert len(errors) == 1 and "may not take images" in errors[0] and "--observation text" in errors[0]
    assert asked == 4  # one call and its retries: the run stops at the first failed session
