"""Executors: where a run's sessions run. One method, `run_sessions`; local processes or Ray.

The session runner hands an executor a SessionJob (what to run, under which lease) and the
sessions to do; the executor gets every step committed to the run store and raises what a
session raised. `LocalExecutor` runs them in this process or in forked worker processes
(core.runtime.local_pool); `core.runtime.ray_executor.RayExecutor` runs them as Ray tasks. Workers never write
the store: their step records and new answers stream back to the driver, which holds the
run's lease and commits each step as it arrives (SQLite's one writer). Both share one rate
limit per model across their workers (backends.ratelimit).
"""


from __future__ import annotations

from typing import Callable

from llmscaffold.core.base.types import UserError
from llmscaffold.core.runtime.jobs import Executor, SessionJob, installed_limiter
from llmscaffold.core.runtime.stepping import WorldCache, run_session

__all__ = ["Executor", "LocalExecutor", "make_executor"]


def make_executor(name: str = "local", workers: int = 1, address: str | None = None) -> Executor:
    """The executor named by --executor (local or ray) with its --workers and --address."""
    if workers < 1:
        raise UserError(f"--workers must be at least 1, got {workers}")
    if name == "local":
        if address is not None:
            raise UserError("--address names a Ray cluster: add --executor ray")
        return LocalExecutor(workers)
    if name == "ray":
        from llmscaffold.core.runtime.ray_executor import RayExecutor

        return RayExecutor(address=address, workers=workers)
    raise UserError(f"unknown executor {name!r}: use local or ray")


class LocalExecutor:
    """This process (workers=1) or a pool of forked worker processes on this machine."""

    def __init__(self, workers: int = 1) -> None:
        self.workers = workers

    def resume_flags(self) -> list[str]:
        """--workers N when more than one."""
        return ["--workers", str(self.workers)] if self.workers > 1 else []

    def run_sessions(self, job: SessionJob, todo: list[int], on_step: Callable[[int], None]) -> None:
        """Run the sessions here or in worker processes whose records this process commits."""
        from llmscaffold.backends import ratelimit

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
            from llmscaffold.core.runtime.local_pool import Pool

            Pool(job, todo, self.workers, limiter, on_step).run()
        finally:
            if manager is not None:
                manager.shutdown()
