"""Executors: where a run's sessions run. One method, `run_sessions`; local processes or Ray.

The session runner hands an executor a SessionJob (what to run, under which lease) and the
sessions to do; the executor gets every step committed to the run store and raises what a
session raised. `LocalExecutor` runs them in this process or a local process pool (each pool
worker writes its own steps under the driver's lease); `core.ray_executor.RayExecutor` runs
them as Ray actors whose records stream back to the driver, the run's one writer. Both share
one rate limit per model across their workers (backends.ratelimit).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Protocol

from llmscaffold.core.config import ExperimentConfig
from llmscaffold.core.store import RunStore
from llmscaffold.core.types import UserError


@dataclass
class SessionJob:
    """What an executor runs: a config's sessions of one run, and how to build their parts."""

    config: ExperimentConfig
    store: RunStore
    """The driver's store, holding the run's lease."""
    run_id: str
    policy: Any
    """The driver's own policy (for sessions run in this process)."""
    policy_factory: Any
    world_factory: Any
    rate_limit: Any = None
    """A backends.ratelimit.RateLimit shared by every worker, or None."""


class Executor(Protocol):
    """Runs sessions; every step ends up committed in job.store; on_step(n) after each n committed."""

    def run_sessions(self, job: SessionJob, todo: list[int], on_step: Callable[[int], None]) -> None: ...


def make_executor(name: str = "local", workers: int = 1, address: str | None = None) -> Executor:
    """The executor named by --executor (local or ray) with its --workers and --address."""
    if workers < 1:
        raise UserError(f"--workers must be at least 1, got {workers}")
    if name == "local":
        if address is not None:
            raise UserError("--address names a Ray cluster: add --executor ray")
        return LocalExecutor(workers)
    if name == "ray":
        from llmscaffold.core.ray_executor import RayExecutor

        return RayExecutor(address=address, workers=workers)
    raise UserError(f"unknown executor {name!r}: use local or ray")


@contextlib.contextmanager
def installed_limiter(limiter: Any) -> Iterator[None]:
    """Every LLMClient in this process asks `limiter` while the block runs."""
    from llmscaffold.backends import ratelimit

    before = ratelimit.current()
    ratelimit.install(limiter)
    try:
        yield
    finally:
        ratelimit.install(before)


class LocalExecutor:
    """This process (workers=1) or a pool of forked worker processes on this machine."""

    def __init__(self, workers: int = 1) -> None:
        self.workers = workers

    def run_sessions(self, job: SessionJob, todo: list[int], on_step: Callable[[int], None]) -> None:
        """Run the sessions here or in the pool; each worker commits its own steps under the lease."""
        from llmscaffold.backends import ratelimit
        from llmscaffold.core.session import WorldCache, run_session

        if self.workers == 1 or len(todo) == 1:
            limiter = ratelimit.local_limiter(job.rate_limit) if job.rate_limit else None
            worlds = WorldCache(job.world_factory)
            try:
                with installed_limiter(limiter):
                    for i in todo:
                        run_session(job.config, job.store, job.run_id, i, job.policy, worlds,
                                    on_step=lambda: on_step(1))
            finally:
                worlds.close()
            return
        manager = None
        limiter = None
        if job.rate_limit:  # one window for every worker: a manager process holds it
            limiter, manager = ratelimit.shared_limiter(job.rate_limit)
        try:
            _run_pool(job, todo, self.workers, limiter, on_step)
        finally:
            if manager is not None:
                manager.shutdown()


_WORKER: dict[str, Any] = {}


def _init_worker(db_path: str, config_json: str, policy_factory: Any, world_factory: Any,
                 share: int = 1, lease: tuple[str, str] | None = None, limiter: Any = None) -> None:
    from llmscaffold.backends import ratelimit
    from llmscaffold.core.session import WorldCache

    # an embedded model in each worker takes its share of the cores, not all of them
    os.environ["LLMSCAFFOLD_PROCESS_SHARE"] = str(share)
    ratelimit.install(limiter)
    config = ExperimentConfig.model_validate_json(config_json)
    store = RunStore(db_path)
    if lease is not None:  # write under the driver's lease, which it alone releases
        store.adopt_lease(*lease)
    _WORKER.update(config=config, store=store, policy=policy_factory(config, store),
                   world_factory=WorldCache(world_factory))


def _worker_session(run_id: str, session_index: int) -> int:
    from llmscaffold.core.session import run_session

    w = _WORKER
    return run_session(w["config"], w["store"], run_id, session_index, w["policy"], w["world_factory"])


def _run_pool(job: SessionJob, todo: list[int], workers: int, limiter: Any,
              on_step: Callable[[int], None]) -> None:
    # fork where the OS has it: workers inherit policies and backends registered at run time
    # (register_policy / register_backend), which spawn or forkserver would not carry over.
    methods = multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("fork" if "fork" in methods else None)
    size = min(workers, len(todo))
    store = job.store
    with ProcessPoolExecutor(
        max_workers=size, initializer=_init_worker, mp_context=context,
        initargs=(store.path, job.config.model_dump_json(), job.policy_factory, job.world_factory, size,
                  store.lease_of(job.run_id), limiter),
    ) as pool:
        futures = {pool.submit(_worker_session, job.run_id, i): i for i in todo}
        remaining = set(futures)
        try:
            while remaining:
                finished, remaining = wait(remaining, return_when=FIRST_EXCEPTION)
                for fut in finished:
                    exc = fut.exception()
                    if exc is not None:
                        for other in remaining:
                            other.cancel()
                        # let sessions already running in other workers commit and finish
                        wait(remaining)
                        raise exc
                    on_step(fut.result())
        except KeyboardInterrupt:
            # the workers got the same SIGINT; start no queued session while they stop
            for fut in futures:
                fut.cancel()
            raise
