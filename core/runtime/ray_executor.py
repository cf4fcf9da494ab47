"""Sessions on a Ray cluster: Ray tasks run them, their records stream back, the driver commits.

Up to --workers sessions run at once, each a streaming generator task: one StepRecord (as JSON)
per step, with the answers its model gave, which the driver writes to the response cache and
commits with the step (core.runtime.executors' StepSink). A worker process keeps the run's policy and
world between its tasks (worker_parts), as a pool worker does. Workers never open the store
for writing: they read the response cache through one actor on the driver's node
(core.runtime.shipped_cache). A worker that dies mid-session is replaced and the session runs again
from the driver's last committed step, so nothing is lost or duplicated; a lost cluster is one
UserError line and the run stays resumable. One RateLimit actor holds every model's window.
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
from collections import deque
from typing import Any, Callable

from llmscaffold.core.base.types import UserError
from llmscaffold.core.runtime.jobs import SessionJob

RETRIES = 3
"""How often one session is started again after its worker died."""

log = logging.getLogger("llmscaffold.executors")


def import_ray() -> Any:
    """The ray module, or a UserError naming the extra to install."""
    try:
        import ray
    except ImportError:
        raise UserError("--executor ray needs Ray: pip install 'llmscaffold[ray]'") from None
    return ray


class _Remote:
    """The remote functions and classes, defined once Ray is imported (so importing this module does not)."""

    _made: dict[str, Any] = {}

    @classmethod
    def get(cls) -> dict[str, Any]:
        if not cls._made:
            ray = import_ray()
            from llmscaffold.backends.cache import SQLiteCache
            from llmscaffold.backends.ratelimit import WindowLimits

            cls._made = {
                "limits": ray.remote(num_cpus=0)(WindowLimits),
                "cache": ray.remote(num_cpus=0)(SQLiteCache),
                # no retry by Ray: a session must continue from the driver's committed steps
                "session": ray.remote(max_retries=0)(_session_task),
            }
        return cls._made


def on_driver_node(ray: Any, remote_class: Any) -> Any:
    """remote_class's options pinning an actor to this (the driver's) node, where the store is."""
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    return remote_class.options(scheduling_strategy=NodeAffinitySchedulingStrategy(
        ray.get_runtime_context().get_node_id(), soft=False))


class _ActorLimits:
    """backends.ratelimit's LimitState over the RateLimit actor."""

    def __init__(self, actor: Any) -> None:
        self.actor = actor

    def reserve(self, model: str, tokens: int) -> tuple[float, int]:
        import ray

        return ray.get(self.actor.reserve.remote(model, tokens))

    def settle(self, model: str, ticket: int, tokens: int) -> None:
        self.actor.settle.remote(model, ticket, tokens)  # nothing to wait for

    def throttle(self, model: str, pause_s: float = 1.0) -> float:
        import ray

        return ray.get(self.actor.throttle.remote(model, pause_s))


def actor_limiter(limits: Any) -> Any:
    """A RateLimiter over the limits actor (None: no limit)."""
    from llmscaffold.backends.ratelimit import RateLimiter

    return RateLimiter(_ActorLimits(limits)) if limits is not None else None


class RemoteReader:
    """The response cache's reads, through the cache actor on the driver's node."""

    def __init__(self, actor: Any) -> None:
        self.actor = actor

    def get(self, model: str, messages: list, params: dict, sample_index: int) -> Any:
        import ray

        return ray.get(self.actor.get.remote(model, messages, params, sample_index))

    def get_many(self, entries: list) -> list:
        import ray

        return ray.get(self.actor.get_many.remote(list(entries)))


_PARTS: dict[str, Any] = {}
"""In a worker process: the parts built for the run (or bench) it last served, by that run's token."""


def worker_parts(token: str, build: Callable[[], Any]) -> Any:
    """The parts of run `token` in this worker process, built on its first task here.

    Ray reuses a worker process for many tasks: the policy, world and clients (and the imports
    behind them, LiteLLM's seconds among them) are built once per run and process, not per task.
    """
    parts = _PARTS.get(token)
    if parts is None:
        for old in _PARTS.values():  # one run at a time: the previous run's parts go
            close = getattr(old, "close", None)
            if close is not None:
                close()
        _PARTS.clear()
        parts = _PARTS[token] = build()
    return parts


class _SessionParts:
    """A worker process's policy, world cache, response cache and rate limiter for one run."""

    def __init__(self, config_json: str, policy_factory: Any, world_factory: Any, share: int,
                 limits: Any, reader: Any) -> None:
        from llmscaffold.core.config import ExperimentConfig
        from llmscaffold.core.runtime.shipped_cache import CacheOnly, ShippedCache
        from llmscaffold.core.runtime.stepping import WorldCache

        os.environ["LLMSCAFFOLD_PROCESS_SHARE"] = str(share)
        self.limiter = actor_limiter(limits)
        self.config = ExperimentConfig.model_validate_json(config_json)
        self.cache = ShippedCache(RemoteReader(reader)) if reader is not None else None
        self.policy = policy_factory(self.config, CacheOnly(self.cache) if self.cache else None)
        self.worlds = WorldCache(world_factory)

    def close(self) -> None:
        self.worlds.close()


def _session_task(spec: tuple, run_id: str, session_index: int, done_json: list[str]) -> Any:
    """A Ray task: ('pid', its pid), then ('step', record JSON, new answers) for each step after `done`."""
    from llmscaffold.backends import ratelimit
    from llmscaffold.core.base.records import StepRecord
    from llmscaffold.core.runtime.stepping import session_steps

    yield "pid", os.getpid()
    token, *args = spec
    parts = worker_parts(token, lambda: _SessionParts(*args))
    ratelimit.install(parts.limiter)
    done = [StepRecord.model_validate_json(s) for s in done_json]
    for record in session_steps(parts.config, run_id, session_index, done, parts.policy, parts.worlds):
        yield "step", record.model_dump_json(), parts.cache.drain() if parts.cache else []


def _check_reachable(address: str | None) -> None:
    # ray.init aborts the whole process (a failed C++ check) when a HOST:PORT it is given does
    # not answer, after about a minute: look first, and say so in one line.
    if address is None or address == "auto" or address.startswith("ray://"):
        return
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        raise UserError(f"--address {address!r}: give HOST:PORT of the head node (e.g. 10.0.0.5:6379) or auto")
    try:
        conn = socket.create_connection((host or "127.0.0.1", int(port)), timeout=3)
    except OSError as exc:
        raise UserError(f"cannot reach the Ray cluster at {address}: {exc.strerror or exc}; start one with "
                        "`ray start --head` there, or pass --address auto on a node of it") from None
    with conn:
        answer = _http2_greeting(conn)
    if answer is not None:  # something listens there, but not a head node's GCS (gRPC): ray.init would wait on
        raise UserError(f"--address {address} is not a Ray head node: the program listening there {answer}; "
                        "give the head's GCS port (`ray start --head` prints it, default 6379)")


GREETING_S = 5.0
"""Seconds a head node's GCS may take to answer the HTTP/2 greeting of its gRPC port."""


def _http2_greeting(conn: Any) -> str | None:
    # A head node's GCS is a gRPC (HTTP/2) server: to a client's preface and empty SETTINGS frame
    # it answers with a SETTINGS frame (frame type 4). An HTTP/1 server or a silent listener does not.
    conn.settimeout(GREETING_S)
    try:
        conn.sendall(b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0]))
        head = b""
        while len(head) < 9:
            chunk = conn.recv(9 - len(head))
            if not chunk:
                return "closed the connection without a word of HTTP/2"
            head += chunk
    except socket.timeout:
        return f"said nothing in {GREETING_S:g} s"
    except OSError as exc:
        return f"broke the connection ({exc.strerror or exc})"
    if head[3] != 4:
        first = head.split(b"\r\n")[0].decode("ascii", "replace")
        return f"answered {first!r}, not HTTP/2" if head[:5] == b"HTTP/" else "answered, but not in HTTP/2"
    return None


class ClusterGone(ConnectionError):
    """The cluster's control store (GCS) stopped answering while the driver waited on it."""


def wait_one(ray: Any, refs: list, idle_check_s: float = 1.0) -> list:
    """ray.wait for one ready ref; ClusterGone as soon as the cluster's GCS stops answering.

    Left alone, a driver whose head node died waits a minute for it and is then ended by Ray's
    core without a word from us (and without Python's clean-up): look whenever nothing came.
    """
    while True:
        ready, _ = ray.wait(refs, num_returns=1, timeout=idle_check_s)
        if ready:
            return ready
        check_head(ray)


def check_head(ray: Any) -> None:
    """ClusterGone if the cluster's GCS does not take a connection (nothing to look at: no check)."""
    try:
        address = ray.get_runtime_context().gcs_address
        host, _, port = address.rpartition(":")
        port_n = int(port)
    except Exception:  # no GCS address to look at (Ray Client, ray://): Ray's own errors must do
        return
    try:
        socket.create_connection((host, port_n), timeout=3).close()
    except OSError as exc:
        raise ClusterGone(f"its head node at {address} does not answer ({exc.strerror or exc})") from None


class RayExecutor:
    """Sessions as Ray tasks on a cluster (address: host:port, 'auto', or None for a local one)."""

    def __init__(self, address: str | None = None, workers: int = 1, retries: int = RETRIES) -> None:
        self.address = address
        self.workers = workers
        self.retries = retries
        self.pids: set[int] = set()
        """Process ids of every worker that ran a session of this executor."""
        self.running: dict[int, int] = {}
        """Session index -> process id of the worker running it now (tests kill one)."""
        self.retried = 0
        """Sessions started again because their worker died."""
        self.on_commit: Callable[[int], None] | None = None
        """Called with the number of steps committed so far, after each (tests use it)."""

    def resume_flags(self) -> list[str]:
        """The flags that resume a run on this cluster with as many workers."""
        where = ["--address", self.address] if self.address else []
        return ["--executor", "ray", *where, "--workers", str(self.workers)]

    def prepare(self) -> None:
        """Connect to the cluster (or start a local one); UserError if it cannot be reached."""
        ray = import_ray()
        _check_reachable(self.address)  # first: a connected process must not hide a wrong --address
        if ray.is_initialized():
            return
        try:
            ray.init(address=self.address, include_dashboard=False, log_to_driver=False,
                     configure_logging=False)
        except Exception as exc:  # ConnectionError, a version mismatch, a bad address: one line
            where = self.address or "a new local cluster"
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise UserError(f"cannot reach the Ray cluster at {where}: {first}; start one with "
                            "`ray start --head` or pass --address HOST:PORT") from None

    def run_sessions(self, job: SessionJob, todo: list[int], on_step: Callable[[int], None]) -> None:
        """Run the sessions as Ray tasks; commit each streamed step here, in order."""
        ray = import_ray()
        self.prepare()
        try:
            _Run(ray, self, job, todo, on_step).run()
        except UserError:
            raise
        except (ray.exceptions.RaySystemError, ConnectionError) as exc:
            raise self._lost(job, exc) from None

    def _lost(self, job: SessionJob, exc: BaseException) -> UserError:
        from llmscaffold.core.store.resume import resume_command

        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        hint = resume_command(job.run_id, job.store.path, self.resume_flags())
        return UserError(f"lost the Ray cluster at {self.address or 'local'}: {first}; every committed step is "
                         f"kept: continue with {hint} once it is back")


class _Run:
    """One run_sessions call: the queue of sessions, the streams of the tasks running them."""

    def __init__(self, ray: Any, ex: RayExecutor, job: SessionJob, todo: list[int],
                 on_step: Callable[[int], None]) -> None:
        import uuid

        from llmscaffold.core.runtime.jobs import StepSink

        self.ray, self.ex, self.job = ray, ex, job
        self.sink = StepSink(job, on_step, ex.on_commit)
        self.queue = deque(todo)
        self.tries: dict[int, int] = {}
        made = _Remote.get()
        self.limits = made["limits"].remote(job.rate_limit) if job.rate_limit else None
        self.reader = None
        if job.config.policy in ("llm", "saycan"):  # reads the response cache where the store is
            self.reader = on_driver_node(ray, made["cache"]).remote(job.store.path)
        self.size = min(ex.workers, len(todo))
        self.spec = ray.put((uuid.uuid4().hex, job.config.model_dump_json(), job.policy_factory,
                             job.world_factory, self.size, self.limits, self.reader))

    def run(self) -> None:
        ray, streams = self.ray, {}
        try:
            while self.queue or streams:
                while self.queue and len(streams) < self.size:
                    i = self.queue.popleft()
                    streams[self._start(i)] = i
                for gen in wait_one(ray, list(streams)):
                    i = streams[gen]
                    if not self._advance(gen, i):
                        del streams[gen]
                        self.ex.running.pop(i, None)
        except ClusterGone:
            streams = {}  # nothing left to stop; asking the cluster would wait for it a minute
            self.limits = self.reader = None
            raise
        finally:
            self.sink.close()
            with contextlib.suppress(Exception):
                for gen in streams:
                    ray.cancel(gen)
                for extra in (self.limits, self.reader):
                    if extra is not None:
                        ray.kill(extra)

    def _start(self, i: int) -> Any:
        done = self.sink.begin(i)
        return _Remote.get()["session"].options(num_returns="streaming").remote(self.spec, self.job.run_id, i, done)

    def _advance(self, gen: Any, i: int) -> bool:
        """Take the stream's next item (commit a step); False when the session ended or its worker died."""
        ray = self.ray
        try:
            item = ray.get(next(gen))
        except StopIteration:
            self.sink.done(i)
            return False
        except (ray.exceptions.RayActorError, ray.exceptions.WorkerCrashedError,
                ray.exceptions.NodeDiedError, ray.exceptions.ObjectLostError) as exc:
            self.tries[i] = self.tries.get(i, 0) + 1
            if self.tries[i] > self.ex.retries:
                raise self.sink.failed(i, UserError(f"its Ray worker died {self.tries[i]} times "
                                                    f"({type(exc).__name__}); the committed steps are kept")) from None
            check_head(ray)  # a worker that died with its head is not replaced: the cluster is gone
            self.ex.retried += 1
            last = self.sink.store.last_step(self.job.run_id, i)
            log.warning("ray: the worker running session %d died (%s); it starts again after its %d committed "
                        "step(s) in another worker (retry %d of %d)", i, type(exc).__name__,
                        0 if last is None else last.step + 1, self.tries[i], self.ex.retries)
            self.queue.appendleft(i)  # again, from its committed steps, in another worker
            return False
        except ray.exceptions.RayTaskError as exc:
            cause = exc.cause if isinstance(getattr(exc, "cause", None), BaseException) else exc
            raise self.sink.failed(i, cause) from None
        if item[0] == "pid":
            self.ex.running[i] = item[1]
            self.ex.pids.add(item[1])
        else:
            self.sink.step(item[1], item[2])
        return True
