"""The local process pool: forked workers run sessions, this process (the driver) commits their steps.

Each worker holds a policy and a world cache and runs one session at a time, sending one step
record (with the answers its model gave) down its pipe as each step ends; the driver commits
them under the run's lease, so SQLite has one writer whatever the worker count. A worker that
dies mid-session (killed, out of memory) is replaced and the session continues from its last
committed step; a session that raises stops the queue, lets the running ones finish, and is
raised here as run_session would raise it.
"""

from __future__ import annotations

import os
import pickle
import time
from collections import deque
from multiprocessing import connection
from typing import Any, Callable

from llmscaffold.core.base.types import UserError
from llmscaffold.core.runtime.jobs import SessionJob, StepSink
from llmscaffold.core.runtime.workers import WAITING_PER_CPU, cap_workers

RETRIES = 3
"""How often one session is started again after its worker process died."""


def _portable(exc: BaseException) -> BaseException:
    # an exception that cannot cross the pipe still arrives as its type's name and message
    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc}")


PARENT_POLL_S = 0.5
"""How often a worker looks whether its driver is still there."""


def _orphan_watch(parent: int) -> None:
    """In a worker: a daemon thread that ends this process once its driver is gone (kill -9 included)."""
    import threading

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(0)  # nothing of ours to flush: the driver, the store's one writer, is gone

    threading.Thread(target=watch, name="orphan-watch", daemon=True).start()


def _worker_main(conn: Any, inherited: list[Any], parent: int, db_path: str, config_json: str,
                 policy_factory: Any, world_factory: Any, share: int, limiter: Any) -> None:
    """A worker process: build the parts, then run each session the driver sends until None."""
    # The fork copied the driver's ends of this worker's pipe and of the older workers' pipes:
    # held here, they would keep each pipe open after the driver died, and a read wait forever.
    for end in inherited:
        end.close()
    _orphan_watch(parent)  # a worker inside a long model call does not read its pipe
    from llmscaffold.backends import ratelimit
    from llmscaffold.backends.cache import SQLiteCache
    from llmscaffold.core.base.records import StepRecord
    from llmscaffold.core.config import ExperimentConfig
    from llmscaffold.core.runtime.shipped_cache import CacheOnly, ShippedCache
    from llmscaffold.core.runtime.stepping import WorldCache, session_steps

    worlds = None
    try:
        # an embedded model in each worker takes its share of the cores, not all of them
        os.environ["LLMSCAFFOLD_PROCESS_SHARE"] = str(share)
        ratelimit.install(limiter)
        config = ExperimentConfig.model_validate_json(config_json)
        cache = ShippedCache(SQLiteCache(db_path))  # reads only: new answers go to the driver
        policy = policy_factory(config, CacheOnly(cache))
        worlds = WorldCache(world_factory)
        conn.send(("ready",))
        while (job := conn.recv()) is not None:
            run_id, i, done_json = job
            done = [StepRecord.model_validate_json(s) for s in done_json]
            try:
                for record in session_steps(config, run_id, i, done, policy, worlds):
                    conn.send(("step", record.model_dump_json(), cache.drain()))
                conn.send(("done",))
            except Exception as exc:  # the session's failure, for the driver to record and raise
                conn.send(("error", _portable(exc)))
    except Exception as exc:  # building the policy or world failed: say so, then stop
        try:
            conn.send(("error", _portable(exc)))
        except OSError:
            pass
    except (KeyboardInterrupt, EOFError):  # Ctrl-C reaches the whole group; a gone driver: stop
        pass
    finally:
        if worlds is not None:
            worlds.close()


class _Worker:
    """One worker process, its pipe, and the session it runs (None: idle)."""

    def __init__(self, context: Any, args: tuple, others: list["_Worker"]) -> None:
        self.conn, child = context.Pipe()
        inherited = [self.conn, *(w.conn for w in others)]
        self.proc = context.Process(target=_worker_main, args=(child, inherited, os.getpid(), *args), daemon=True)
        self.proc.start()
        child.close()
        self.session: int | None = None
        self.ready = False


class Pool:
    """One run_sessions call on the local pool: the workers, the queue, the driver's commits."""

    def __init__(self, job: SessionJob, todo: list[int], workers: int, limiter: Any,
                 on_step: Callable[[int], None]) -> None:
        import multiprocessing

        # fork where the OS has it: workers inherit policies and backends registered at run time
        # (register_policy / register_backend), which spawn or forkserver would not carry over.
        methods = multiprocessing.get_all_start_methods()
        self.context = multiprocessing.get_context("fork" if "fork" in methods else None)
        self.job, self.sink = job, StepSink(job, on_step)
        self.queue = deque(todo)
        self.size = cap_workers(workers, len(todo), WAITING_PER_CPU)
        self.args = (job.store.path, job.config.model_dump_json(), job.policy_factory, job.world_factory,
                     self.size, limiter)
        self.tries: dict[int, int] = {}
        self.failure: BaseException | None = None
        self.workers: list[_Worker] = []

    def run(self) -> None:
        """Run every queued session; raise the first failure once the running sessions have ended."""
        try:
            for _ in range(self.size):
                self.workers.append(_Worker(self.context, self.args, self.workers))
            while self.queue or any(w.session is not None for w in self.workers):
                for w in self.workers:
                    if w.ready and w.session is None and self.queue:
                        w.session = self.queue.popleft()
                        w.conn.send((self.job.run_id, w.session, self.sink.begin(w.session)))
                waiting = {w.conn: w for w in self.workers}
                waiting.update({w.proc.sentinel: w for w in self.workers})
                for ready in connection.wait(list(waiting)):
                    self._read(waiting[ready])
            if self.failure is not None:
                raise self.failure
        finally:
            self._stop()
            self.sink.close()

    def _read(self, w: _Worker) -> None:
        """Handle every message the worker has sent; replace it if it died."""
        while w in self.workers:
            try:
                if not w.conn.poll():
                    if w.proc.is_alive():
                        return
                    raise EOFError  # exited with nothing more to say
                msg = w.conn.recv()
            except (EOFError, OSError):
                self._died(w)
                return
            kind = msg[0]
            if kind == "ready":
                w.ready = True
            elif kind == "step":
                self.sink.step(msg[1], msg[2])
            elif kind == "done":
                self.sink.done(w.session)
                w.session = None
            elif w.session is None:  # the worker could not even start: nothing else can run
                self.queue.clear()
                self.failure = self.failure or msg[1]
                self._retire(w)
            else:
                self._fail(w.session, msg[1])
                w.session = None

    def _fail(self, i: int, cause: BaseException) -> None:
        raised = self.sink.failed(i, cause)
        self.queue.clear()  # start nothing new; the sessions running elsewhere finish and commit
        if self.failure is None:
            self.failure = raised

    def _died(self, w: _Worker) -> None:
        i = w.session
        self._retire(w)
        if i is None:
            if not self.workers:  # none left to run the queue
                self.queue.clear()
                self.failure = self.failure or UserError(
                    f"every local worker process died (last exit code {w.proc.exitcode})")
            return
        self.tries[i] = self.tries.get(i, 0) + 1
        if self.tries[i] > RETRIES:
            self._fail(i, UserError(f"its worker process died {self.tries[i]} times "
                                    f"(last exit code {w.proc.exitcode}); the committed steps are kept"))
            return
        self.queue.appendleft(i)  # again from its last committed step, in a fresh worker
        self.workers.append(_Worker(self.context, self.args, self.workers))

    def _retire(self, w: _Worker) -> None:
        if w in self.workers:
            self.workers.remove(w)
        w.conn.close()
        w.proc.join(timeout=5)
        if w.proc.is_alive():
            w.proc.kill()
            w.proc.join(timeout=5)

    def _stop(self) -> None:
        for w in self.workers:
            if w.session is not None:  # stopped early (Ctrl-C, a store fault): nothing more is committed
                w.proc.kill()
                continue
            try:
                w.conn.send(None)
            except OSError:
                pass
        for w in list(self.workers):
            self._retire(w)
