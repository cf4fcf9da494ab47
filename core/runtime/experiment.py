"""Running an experiment: a config's sessions through an executor (this process, a local pool,
or Ray), a new run or the resumption of an interrupted one from its last committed steps."""

from __future__ import annotations

from typing import Any

from llmscaffold.core.base.types import UserError
from llmscaffold.core.config import ExperimentConfig
from llmscaffold.core.runtime.executors import Executor, LocalExecutor
from llmscaffold.core.runtime.jobs import SessionJob
from llmscaffold.core.runtime.stepping import (
    PolicyFactory, SessionFailed, WorldFactory, default_policy, default_world, learns_from_run,
)
from llmscaffold.core.store import RunStore, config_hash
from llmscaffold.core.store.errors import StoreError
from llmscaffold.core.store.resume import check_resumable, resume_command


def run_experiment(
    config: ExperimentConfig | None,
    store: RunStore,
    workers: int = 1,
    resume: bool = False,
    progress: bool = True,
    run_id: str | None = None,
    policy_factory: PolicyFactory = default_policy,
    world_factory: WorldFactory = default_world,
    takeover: bool = False,
    executor: Executor | None = None,
    rate_limit: Any = None,
) -> str:
    """Run every session of a config (or resume a run) and return the run id.

    resume: continue the latest run with the same config (or `run_id`, with its stored config,
    or with `config` if it has the same identity, e.g. another api_base): done sessions are
    skipped, a partial one continues after its last committed step. With no run to resume a
    new one starts. A session failing on a UserError (backend down, missing key) marks the
    session and the run failed and raises UserError; fix the cause and resume. The run's
    lease makes this process its one writer: RunBusy while another live process writes it,
    unless `takeover`. executor: where the sessions run (default: LocalExecutor(workers));
    rate_limit: a backends.ratelimit.RateLimit every worker shares.
    """
    if workers < 1:
        raise UserError(f"--workers must be at least 1, got {workers}")
    executor = executor if executor is not None else LocalExecutor(workers)
    if run_id is not None:
        info = store.run(run_id)
        if config is not None and config_hash(config.model_dump(mode="json")) != info.config_hash:
            raise UserError(f"run {run_id} was recorded with another config; resume it with its stored one")
        config = config if config is not None else info.experiment_config()
        resume = True
    elif config is None:
        raise UserError("give a config or the id of a run to resume")
    else:
        info = store.latest_run(config) if resume else None
    assert config is not None
    if info is not None:
        check_resumable(store, info.run_id, config.sessions, takeover)  # before any write
    policy = policy_factory(config, store)  # unknown policy, model or variant fails here, before any write
    if learns_from_run(policy):  # session i learns from sessions 0..i-1: they run in order, here
        executor = LocalExecutor(1)
    prepare = getattr(executor, "prepare", None)
    if prepare is not None:  # e.g. connect to the cluster: an unreachable one records nothing
        prepare()
    if info is None:
        run_id = store.start_run(config, take_lease=True)
        todo, pending_steps = list(range(config.sessions)), config.sessions * config.steps
    else:
        run_id = info.run_id
        store.acquire_lease(run_id, takeover=takeover)
    try:
        if info is not None:  # the sessions again, now that no other process writes them
            status = {s.session_index: s for s in store.sessions(run_id)}
            todo = [i for i in range(config.sessions) if i not in status or status[i].status != "done"]
            pending_steps = sum(config.steps - (status[i].n_steps if i in status else 0) for i in todo)
            if not todo:
                if store.run(run_id).status != "done":
                    store.set_run_status(run_id, "done")
                return run_id
            store.set_run_status(run_id, "running")
        job = SessionJob(config=config, store=store, run_id=run_id, policy=policy, policy_factory=policy_factory,
                         world_factory=world_factory, rate_limit=rate_limit)
        _run_todo(job, todo, pending_steps, progress, executor)
    finally:
        store.release_lease(run_id)
    return run_id


def _run_todo(job: SessionJob, todo: list[int], pending_steps: int, progress: bool, executor: Executor) -> None:
    """Run the sessions to do under this process's lease, and record how the run ended."""
    store, run_id = job.store, job.run_id
    bar = _progress_bar(pending_steps, f"{job.config.name} {run_id}", progress)
    try:
        executor.run_sessions(job, todo, bar.update)
    except StoreError:  # nothing more can be written (full, damaged, taken over): the lease goes stale
        raise
    except SessionFailed as exc:
        store.set_run_status(run_id, "failed")
        if exc.user_error:
            flags = executor.resume_flags() if hasattr(executor, "resume_flags") else []  # on the same executor
            raise UserError(f"{exc}; fix it and continue with {resume_command(run_id, store.path, flags)}") from None
        raise
    except KeyboardInterrupt:
        store.set_run_status(run_id, "interrupted")
        raise
    except BaseException:
        store.set_run_status(run_id, "failed")
        raise
    finally:
        bar.close()
    store.set_run_status(run_id, "done")


def _progress_bar(total: int, desc: str, enabled: bool) -> Any:
    from llmscaffold.core.runtime.progress import bar

    return bar(total, desc, unit="step", enabled=enabled)  # on a terminal only
