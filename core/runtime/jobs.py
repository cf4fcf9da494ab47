"""What an executor is handed and how its steps come home: the SessionJob, the Executor protocol,
the driver's StepSink that commits each step with its answers, and the shared rate limiter.

Workers never write the store: their step records and new answers stream back to the driver,
which holds the run's lease and commits each step as it arrives (SQLite's one writer).
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Protocol

from llmscaffold.core.base.types import UserError
from llmscaffold.core.config import ExperimentConfig
from llmscaffold.core.runtime.stepping import session_failed, session_seed
from llmscaffold.core.store import RunStore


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


class StepSink:
    """The driver's end of workers' step streams: it commits each step, with its answers, as it comes."""

    def __init__(self, job: SessionJob, on_step: Callable[[int], None],
                 on_commit: Callable[[int], None] | None = None) -> None:
        self.store, self.run_id, self.config = job.store, job.run_id, job.config
        self.on_step, self.on_commit = on_step, on_commit
        self.committed = 0
        """Steps committed through this sink."""
        self._cache: Any = None

    def begin(self, i: int) -> list[str]:
        """Mark session i running; return its committed steps (JSON) for the worker to continue after."""
        self.store.start_session(self.run_id, i, session_seed(self.config.seed, i))
        return [r.model_dump_json() for r in self.store.steps(self.run_id, i)]

    def step(self, record_json: str, answers: list) -> None:
        """Write the step's new answers to the response cache, then commit the step."""
        from llmscaffold.core.base.records import StepRecord
        from llmscaffold.core.runtime.shipped_cache import commit_answers
        from llmscaffold.core.store.db import check_files_writable

        if answers:
            check_files_writable(self.store.path)  # the cache writes the same file through its own connection
            if self._cache is None:
                self._cache = self.store.response_cache()
            commit_answers(self._cache, answers)
        self.store.add_step(StepRecord.model_validate_json(record_json))
        self.committed += 1
        self.on_step(1)
        if self.on_commit is not None:
            self.on_commit(self.committed)

    def done(self, i: int) -> None:
        """Session i ended."""
        self.store.finish_session(self.run_id, i, "done")

    def failed(self, i: int, cause: BaseException) -> BaseException:
        """Mark session i failed as run_session would; return what to raise (SessionFailed for a UserError)."""
        if isinstance(cause, UserError):
            self.store.finish_session(self.run_id, i, "failed", str(cause))
            last = self.store.last_step(self.run_id, i)
            return session_failed(i, 0 if last is None else last.step + 1, cause)
        self.store.finish_session(self.run_id, i, "failed", f"{type(cause).__name__}: {cause}")
        return cause

    def close(self) -> None:
        """Close the response cache it opened."""
        if self._cache is not None:
            self._cache.close()
            self._cache = None
