"""A small OpenAI-compatible chat server on 127.0.0.1, for tests, demos and benchmarks.

It answers `POST /v1/chat/completions` (and `/chat/completions`) with canned replies after a
configurable artificial latency, and can be told to fail: answer HTTP 500 for the first N
requests, answer garbage, or hang past the client's timeout. Image parts (base64 PNG data URIs)
are decoded and checked as a vision server would: each request's images (hash, width, height)
are kept in `images`, and one that is not a valid PNG is answered 400. Given `logprobs` (OpenAI's
`choices[0].logprobs.content`: one entry per position, see `positions`), a request that asks for
logprobs gets them, as a provider that returns them would. Only loopback traffic: it binds
127.0.0.1 on a free port. Reach it through LiteLLM as `openai/<any name>` with
`api_base=server.url` and any api_key.
"""

from __future__ import annotations

import json
import socket
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any, Callable, Literal
from urllib.parse import urlsplit

from llmscaffold.backends.images import PNGInfo, received_images, text_of

Mode = Literal["ok", "garbage", "error", "hang"]
Reply = str | Callable[[list[dict[str, Any]]], str]
Logprobs = list[dict[str, Any]] | Callable[[list[dict[str, Any]]], list[dict[str, Any]]]


def positions(*tops: dict[str, float]) -> list[dict[str, Any]]:
    """OpenAI logprobs content from one {token: probability} dict per position (the likeliest is the token)."""
    import math

    out = []
    for top in tops:
        ranked = sorted(top.items(), key=lambda kv: -kv[1])
        out.append({"token": ranked[0][0], "logprob": math.log(ranked[0][1]), "bytes": None,
                    "top_logprobs": [{"token": t, "logprob": math.log(p), "bytes": None} for t, p in ranked]})
    return out


class LoopbackServer:
    """An OpenAI-compatible chat-completions server in a background thread (context manager)."""

    def __init__(
        self,
        reply: Reply = "Selected action is : 1",
        latency_s: float = 0.0,
        mode: Mode = "ok",
        fail_first: int = 0,
        fail_status: int = 500,
        logprobs: Logprobs | None = None,
    ) -> None:
        self.reply = reply
        """The answer text, or a function of the request's messages returning it."""
        self.latency_s = latency_s
        """Seconds to wait before answering each request (simulates a remote model)."""
        self.mode = mode
        """ok: valid answers; garbage: 200 with a non-JSON body; error: always fail_status;
        hang: sleep far longer than any sane client timeout."""
        self.fail_first = fail_first
        """Answer fail_status to this many requests first, then behave as mode says."""
        self.fail_status = fail_status
        """HTTP status of injected failures (500 server error, 429 rate limit, ...)."""
        self.logprobs = logprobs
        """Logprobs content for requests that ask for them (or a function of the messages); None: never sent."""
        self.requests: list[dict[str, Any]] = []
        """Bodies of the requests received, in arrival order."""
        self.paths: list[str] = []
        """The path and query string of each request received (/v1/chat/completions?key=K), in arrival order."""
        self.arrivals: list[float] = []
        """time.monotonic() when each request was received, in arrival order (rate-limit checks)."""
        self.images: list[list[PNGInfo]] = []
        """The decoded PNG images of each request, in arrival order (an empty list for text only)."""
        self._lock = threading.Lock()
        self._stopped = threading.Event()
        self._httpd: ThreadingHTTPServer | None = None
        self._thread: threading.Thread | None = None

    @property
    def port(self) -> int:
        """The port bound (after start)."""
        if self._httpd is None:
            raise RuntimeError("LoopbackServer is not started")
        return self._httpd.server_address[1]

    @property
    def url(self) -> str:
        """The api_base to give LiteLLM: http://127.0.0.1:<port>/v1."""
        return f"http://127.0.0.1:{self.port}/v1"

    def start(self) -> "LoopbackServer":
        """Bind a free loopback port and serve in a daemon thread."""
        server = self
        self._stopped.clear()

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def setup(self) -> None:
                super().setup()
                # Headers and body go out in two writes; without TCP_NODELAY, Nagle plus the
                # client's delayed ACK adds ~40 ms to every keep-alive answer.
                self.connection.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

            def log_message(self, *args: Any) -> None:  # keep test and bench output clean
                pass

            def do_POST(self) -> None:  # noqa: N802 - http.server's naming
                length = int(self.headers.get("Content-Length") or 0)
                raw = self.rfile.read(length) if length else b""
                server._handle(self, raw)

            def do_GET(self) -> None:  # noqa: N802
                if self.path.rstrip("/").endswith("/models"):
                    _send(self, 200, {"object": "list", "data": [{"id": "loopback", "object": "model"}]})
                else:
                    _send(self, 404, {"error": {"message": "not found"}})

        httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        httpd.daemon_threads = True
        self._httpd = httpd
        self._thread = threading.Thread(target=httpd.serve_forever, name="loopback-llm", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and free the port."""
        self._stopped.set()  # wakes hanging handlers
        if self._httpd is not None:
            self._httpd.shutdown()
            self._httpd.server_close()
            self._httpd = None
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None

    def __enter__(self) -> "LoopbackServer":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _handle(self, handler: BaseHTTPRequestHandler, raw: bytes) -> None:
        with self._lock:
            self.paths.append(handler.path)
        if not urlsplit(handler.path).path.rstrip("/").endswith("/chat/completions"):
            _send(handler, 404, {"error": {"message": f"no route {handler.path}"}})
            return
        try:
            body = json.loads(raw or b"{}")
        except ValueError:
            _send(handler, 400, {"error": {"message": "request body is not JSON"}})
            return
        messages = body.get("messages") if isinstance(body, dict) else None
        try:
            images = received_images(messages if isinstance(messages, list) else [])
        except ValueError as exc:  # as a vision server: a bad image is the client's fault
            images = None
            problem = str(exc)
        with self._lock:
            self.requests.append(body)
            self.arrivals.append(time.monotonic())
            self.images.append(images or [])
            index = len(self.requests)
        if images is None:
            _send(handler, 400, {"error": {"message": f"invalid image: {problem}", "type": "invalid_request_error"}})
            return
        if self.mode == "hang":
            self._stopped.wait(3600)
            return
        if self.latency_s > 0:
            time.sleep(self.latency_s)
        if index <= self.fail_first or self.mode == "error":
            _send(handler, self.fail_status, {"error": {"message": "injected failure", "type": "server_error"}})
            return
        if self.mode == "garbage":
            data = b"<html>this is not an OpenAI answer</html>"
            handler.send_response(200)
            handler.send_header("Content-Type", "application/json")
            handler.send_header("Content-Length", str(len(data)))
            handler.end_headers()
            handler.wfile.write(data)
            return
        messages = body.get("messages") or []
        text = self.reply(messages) if callable(self.reply) else self.reply
        prompt_words = sum(len(text_of(m.get("content", "")).split()) for m in messages)
        choice: dict[str, Any] = {"index": 0, "message": {"role": "assistant", "content": text}, "finish_reason": "stop"}
        if body.get("logprobs") and self.logprobs is not None:
            content = self.logprobs(messages) if callable(self.logprobs) else self.logprobs
            choice["logprobs"] = {"content": content}
        _send(handler, 200, {
            "id": f"chatcmpl-loopback-{index}",
            "object": "chat.completion",
            "created": int(time.time()),
            "model": str(body.get("model", "loopback")),
            "choices": [choice],
            "usage": {
                "prompt_tokens": prompt_words,
                "completion_tokens": len(text.split()),
                "total_tokens": prompt_words + len(text.split()),
            },
        })


def _send(handler: BaseHTTPRequestHandler, status: int, payload: dict[str, Any]) -> None:
    data = json.dumps(payload).encode()
    handler.send_response(status)
    handler.send_header("Content-Type", "application/json")
    handler.send_header("Content-Length", str(len(data)))
    handler.end_headers()
    handler.wfile.write(data)


def _serve_child(conn: Any, options: dict[str, Any]) -> None:
    server = LoopbackServer(**options).start()
    conn.send(server.port)
    conn.recv()  # any message (or the parent closing the pipe) means stop
    server.stop()


class LoopbackProcess:
    """A LoopbackServer in a child process (context manager): its request handling then does
    not compete with the client for the GIL, as with a real server. Text replies only."""

    def __init__(self, reply: str = "Selected action is : 1", latency_s: float = 0.0, mode: Mode = "ok",
                 fail_first: int = 0, fail_status: int = 500, logprobs: list[dict[str, Any]] | None = None) -> None:
        self.options = {"reply": reply, "latency_s": latency_s, "mode": mode,
                        "fail_first": fail_first, "fail_status": fail_status, "logprobs": logprobs}
        """What the child's LoopbackServer is built with."""
        self.port = 0
        """The port bound (after start)."""
        self._proc: Any = None
        self._conn: Any = None

    @property
    def url(self) -> str:
        """The api_base to give LiteLLM."""
        if not self.port:
            raise RuntimeError("LoopbackProcess is not started")
        return f"http://127.0.0.1:{self.port}/v1"

    def start(self) -> "LoopbackProcess":
        """Spawn the child and wait until it listens."""
        import multiprocessing

        ctx = multiprocessing.get_context("spawn")  # no fork of a process that runs threads
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve_child, args=(child, self.options), daemon=True)
        self._proc.start()
        deadline = time.monotonic() + 60
        while not self._conn.poll(0.2):
            if not self._proc.is_alive() or time.monotonic() > deadline:
                code = self._proc.exitcode
                self.stop()
                raise RuntimeError(f"the loopback server process did not start (exit code {code}); "
                                   "a script using it needs an `if __name__ == '__main__':` guard")
        self.port = int(self._conn.recv())
        return self

    def stop(self) -> None:
        """Stop the child and wait for it."""
        if self._conn is not None:
            try:
                self._conn.send("stop")
            except (OSError, EOFError):
                pass
            self._conn.close()
            self._conn = None
        if self._proc is not None:
            self._proc.join(timeout=10)
            if self._proc.is_alive():
                self._proc.terminate()
                self._proc.join(timeout=5)
            self._proc = None

    def __enter__(self) -> "LoopbackProcess":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
