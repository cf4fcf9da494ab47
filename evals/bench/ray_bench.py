"""`bench --executor ray`: a bench's questions as Ray tasks; answers and rows stream back to the driver.

run_bench(..., executor=RayBench(...)) splits each batch of a model's pending questions into one
shard per worker and asks the shards as Ray tasks, at most --workers at once. A task renders,
asks (through the shared rate limit and the store's response cache, read on the driver's node),
parses and scores its shard in a worker process that keeps the bench's tasks and clients
between shards. It sends the model's answers as they arrive, which the driver, the store's one
writer, commits to the response cache at once (a killed bench repays only the calls in flight, as
locally), then the shard's rows, which the driver writes with the batch's in one transaction, in
the order the local runner writes them, so the rows equal a local bench's apart from ids and
timings. Requests that share a cache key go to one shard, so a repeat is a cache hit as it is
locally. A dead worker's shard is asked again in another (its answers already sent are cache hits);
a lost cluster raises ClusterLost, and the same command run again asks only what is not stored.
"""

from __future__ import annotations

import json
import os
import threading
from typing import Any, Callable

from llmscaffold.core.base.types import UserError
from llmscaffold.evals.bench.runner import BenchConfig, _Run, model_key, observed_key
from llmscaffold.evals.suites.format import Suite

RETRIES = 3
"""How often one shard is asked again after its worker died."""
SHIP_EVERY_S = 0.02
"""How often a shard sends the driver the answers that arrived meanwhile (the local client's commit grouping)."""


class ClusterLost(RuntimeError):
    """The Ray cluster went away mid-bench (the CLI turns it into one line and exit code 2)."""


class _NoneStored:
    """A worker's stand-in for the store: _Run only asks it what is recorded (the driver knows)."""

    def bench_keys(self, bench_id: str) -> set:
        return set()


class _Executed:
    """The physics executions the workers report, as a verifier's count (each worker's distinct ones, summed)."""

    executed = 0


class _BenchParts:
    """A worker process's clients (per model) and _Run (per bench) for one RayBench."""

    def __init__(self, max_concurrency: int, api_base: str | None, share: int, limits: Any, reader: Any,
                 timeout: float | None = None) -> None:
        from llmscaffold.core.runtime.ray_executor import RemoteReader, actor_limiter
        from llmscaffold.core.runtime.shipped_cache import ShippedCache

        os.environ["LLMSCAFFOLD_PROCESS_SHARE"] = str(share)
        self.limiter = actor_limiter(limits)
        self.cache = ShippedCache(RemoteReader(reader))
        self.options = (max_concurrency, api_base, timeout)
        self.clients: dict[str, Any] = {}
        self.runs: dict[str, _Run] = {}
        self.reported: dict[str, int] = {}  # bench -> physics executions already reported

    def run(self, bench: str, config_json: str, suite: Suite) -> _Run:
        """The bench's tasks, prompts and scorer, built here once."""
        if bench not in self.runs:
            from llmscaffold.evals.scoring import PhysicsVerifier

            config = BenchConfig.model_validate_json(config_json)
            verifier = PhysicsVerifier("kinematic") if config.verify == "physics" else None
            self.runs[bench] = _Run(config, _NoneStored(), suite, verifier, None)
        return self.runs[bench]

    def client(self, model: str) -> Any:
        from llmscaffold.evals.bench.runner import make_clients

        if model not in self.clients:
            self.clients.update(make_clients([model], cache=self.cache, max_concurrency=self.options[0],
                                             api_base=self.options[1], timeout=self.options[2]))
        return self.clients[model]

    def close(self) -> None:
        for run in self.runs.values():
            run.close()
            if run.verifier is not None:
                run.verifier.close()


def _shard_task(spec: tuple, bench: tuple, model: str, key: str, items: list[tuple[int, str, int]],
                observation: str = "text") -> Any:
    """A Ray task: ('pid', its pid), ('answers', answers) as they arrive, then ('rows', rows, errors, answers,
    executions) for the items.

    items: (task index, variant, sample); answers: the model's new answers since the last yield, for the
    driver to commit at once; rows: one per item, None where its call failed (errors: those calls' errors,
    in order); executions: distinct actions this process's verifier ran since it last reported.
    """
    from llmscaffold.backends import ratelimit
    from llmscaffold.core.runtime.ray_executor import worker_parts

    yield "pid", os.getpid()
    token, *args = spec
    parts = worker_parts(token, lambda: _BenchParts(*args))
    ratelimit.install(parts.limiter)
    run, client = parts.run(*bench), parts.client(model)
    cfg, structured = run.config, bool(getattr(client, "prefers_structured", False))
    mine = observed_key(model_key(model, client), observation, cfg.image_size)
    if mine != key:
        raise UserError(f"model {model}: a Ray worker builds it as {mine}, the driver as {key}; give the "
                        "model's options on the command line (--api-base) so both agree")
    tasks = [(run.tasks[t], variant, k) for t, variant, k in items]
    requests = run._requests(tasks, structured, observation)  # rendered here: the renderer is this thread's
    box: dict[str, Any] = {}

    def ask() -> None:
        try:
            box["answers"] = client.complete_many(requests, return_errors=True)
        except BaseException as exc:  # raised again in the task's own thread
            box["error"] = exc

    # The calls run beside the task, which ships each answer as it arrives (as a local bench commits
    # it): a killed bench repays only the calls in flight, not the shard's answers so far.
    asking = threading.Thread(target=ask, name="shard-ask", daemon=True)
    asking.start()
    while asking.is_alive():
        asking.join(SHIP_EVERY_S)
        answers = parts.cache.drain()
        if answers:
            yield "answers", answers
    if "error" in box:
        raise box["error"]
    rows, errors = [], []
    for (task, variant, k), comp in zip(tasks, box["answers"]):
        if comp.error:
            errors.append(comp.error)
            rows.append(None)
            continue
        rows.append(run._row(key, task, variant, k, comp, structured, api_base=getattr(client, "address", None)))
    bench_id = bench[0]
    executed = run.verifier.executed if run.verifier is not None else 0
    fresh, parts.reported[bench_id] = executed - parts.reported.get(bench_id, 0), executed
    yield "rows", rows, errors, parts.cache.drain(), fresh


_REMOTE: list[Any] = []


def _remote_shard(ray: Any) -> Any:
    """_shard_task as a Ray remote function, made once (no retry by Ray: the driver asks again)."""
    if not _REMOTE:
        _REMOTE.append(ray.remote(max_retries=0)(_shard_task))
    return _REMOTE[0]


class RayBench:
    """Where run_bench asks its questions: --workers Ray tasks at a time (context manager)."""

    def __init__(self, address: str | None = None, workers: int = 1, rate_limit: Any = None,
                 max_concurrency: int = 4, api_base: str | None = None, retries: int = RETRIES,
                 timeout: float | None = None) -> None:
        if workers < 1:
            raise UserError(f"--workers must be at least 1, got {workers}")
        self.address, self.workers, self.rate_limit = address, workers, rate_limit
        self.max_concurrency, self.api_base, self.retries = max_concurrency, api_base, retries
        self.timeout = timeout
        """Deadline of one model call in seconds (None: the backend's default)."""
        self.pids: set[int] = set()
        """Process ids of every worker that answered a shard."""
        self.running: dict[int, int] = {}
        """Shard -> process id of the worker asking it now (tests kill one)."""
        self.retried = 0
        """Shards asked again because their worker died."""
        self._ray: Any = None
        self._limits: Any = None
        self._specs: dict[str, Any] = {}  # store path -> the workers' spec (its cache reader within)
        self._readers: list[Any] = []
        self._benches: dict[str, Any] = {}  # bench id -> (id, config, suite) in the object store

    # -- the cluster -------------------------------------------------------------------
    def __enter__(self) -> "RayBench":
        from llmscaffold.core.runtime.ray_executor import RayExecutor, import_ray

        self._ray = import_ray()
        RayExecutor(address=self.address, workers=self.workers).prepare()  # one line if unreachable
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Kill the rate-limit and cache actors this bench started (the cluster stays)."""
        ray = self._ray
        if ray is None:
            return
        for actor in [self._limits, *self._readers]:
            if actor is not None:
                try:
                    ray.kill(actor)
                except Exception:  # a lost cluster has nothing left to kill
                    pass
        self._limits, self._readers, self._specs, self._benches = None, [], {}, {}

    def lost(self, exc: BaseException) -> ClusterLost:
        """The ClusterLost for a failure of the cluster itself."""
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        return ClusterLost(f"lost the Ray cluster at {self.address or 'local'}: {first}; the answers already "
                           "stored are kept: run the same command again to continue")

    def _spec(self, path: str) -> Any:
        import uuid

        from llmscaffold.backends.cache import SQLiteCache
        from llmscaffold.backends.ratelimit import WindowLimits
        from llmscaffold.core.runtime.ray_executor import on_driver_node

        ray = self._ray
        if path not in self._specs:
            if self.rate_limit is not None and self._limits is None:  # one window per model for every worker
                self._limits = ray.remote(num_cpus=0)(WindowLimits).remote(self.rate_limit)
            reader = on_driver_node(ray, ray.remote(num_cpus=0)(SQLiteCache)).remote(path)
            self._readers.append(reader)
            self._specs[path] = ray.put((uuid.uuid4().hex, self.max_concurrency, self.api_base, self.workers,
                                         self._limits, reader, self.timeout))
        return self._specs[path]

    # -- what run_bench calls ----------------------------------------------------------
    def bench_run(self, config: BenchConfig, store: Any, suite: Suite, verifier: Any,
                  progress: Callable[[str, int, int], None] | None) -> "_RayRun":
        """The run object run_bench drives (verifier: unused; the workers verify with their own)."""
        if self._ray is None:
            self.__enter__()
        return _RayRun(self, config, store, suite, progress)

    def ask(self, run: "_RayRun", model: str, key: str, shards: list[list[tuple[int, str, int]]],
            observation: str = "text", arrived: Callable[[list], None] | None = None) -> list[tuple]:
        """Each shard's (rows, errors, answers, executions), in shard order; a dead worker's is asked again.

        arrived(answers): called with each group of answers a shard sends before it ends (to be committed).
        """
        from llmscaffold.core.runtime.ray_executor import ClusterGone, wait_one

        ray = self._ray
        try:
            task = _remote_shard(ray).options(num_returns="streaming")
            spec, bench = self._spec(run.store.path), self._bench(run)
            queue, streams, tries = list(range(len(shards))), {}, [0] * len(shards)
            out: list[Any] = [None] * len(shards)
            try:
                while queue or streams:
                    while queue and len(streams) < self.workers:
                        s = queue.pop(0)
                        streams[task.remote(spec, bench, model, key, shards[s], observation)] = s
                    (gen, *_) = wait_one(ray, list(streams))
                    s = streams[gen]
                    try:
                        item = ray.get(next(gen))
                    except StopIteration:
                        del streams[gen]
                        self.running.pop(s, None)
                        continue
                    except (ray.exceptions.RayActorError, ray.exceptions.WorkerCrashedError,
                            ray.exceptions.NodeDiedError, ray.exceptions.ObjectLostError) as exc:
                        del streams[gen]
                        self.running.pop(s, None)
                        tries[s] += 1
                        if tries[s] > self.retries:
                            raise UserError(f"model {model}: a Ray worker died {tries[s]} times on one batch "
                                            f"({type(exc).__name__}); the answers already stored are kept") from None
                        self.retried += 1
                        queue.insert(0, s)  # asked again in another worker: the answers it sent are hits
                        continue
                    except ray.exceptions.RayTaskError as exc:
                        cause = exc.cause if isinstance(getattr(exc, "cause", None), BaseException) else exc
                        raise cause from None
                    if item[0] == "pid":
                        self.running[s] = item[1]
                        self.pids.add(item[1])
                    elif item[0] == "answers":
                        if arrived is not None:
                            arrived(item[1])
                    else:
                        out[s] = item[1:]
            except ClusterGone:
                self._limits, self._readers, streams = None, [], {}  # nothing left to stop or kill
                raise
            finally:
                for gen in streams:  # a failure: the other shards' answers are not wanted
                    try:
                        ray.cancel(gen)
                    except Exception:
                        pass
            return out
        except (ray.exceptions.RaySystemError, ConnectionError) as exc:
            raise self.lost(exc) from None

    def _bench(self, run: "_RayRun") -> Any:
        bench = run.result.bench_id
        if bench not in self._benches:  # the suite goes to the object store once, not with every shard
            self._benches[bench] = self._ray.put((bench, run.config.model_dump_json(), run.suite))
        return self._benches[bench]


class _RayRun(_Run):
    """runner._Run with model() asking the batches on the RayBench's workers."""

    def __init__(self, bench: RayBench, config: BenchConfig, store: Any, suite: Suite,
                 progress: Callable[[str, int, int], None] | None) -> None:
        super().__init__(config, store, suite, None, progress)
        self.bench = bench
        self.verifier = _Executed()  # type: ignore[assignment]  # its count: the workers' executions

    def model(self, model: str, client: Any, observation: str = "text") -> None:
        """Ask one model everything not yet stored, batch by batch on the workers; stop at a failing batch."""
        from llmscaffold.core.runtime.shipped_cache import commit_answers
        from llmscaffold.evals.bench.references import is_reference

        if client is None and is_reference(model):  # no model to ask: chosen and scored here, as a local run does
            return _Run.model(self, model, client, observation)

        cfg, structured = self.config, bool(getattr(client, "prefers_structured", False))
        key = observed_key(model_key(model, client), observation, cfg.image_size)
        if observation != "text" and callable(getattr(client, "check_images", None)):
            client.check_images()  # a text-only model: one line, before anything is asked
        pending = [
            (t, variant, k)
            for variant in cfg.variants for t, task in enumerate(self.tasks) for k in range(cfg.samples)
            if (task.pres.task_id, key, variant, k) not in self.done
        ]
        chunk = max(cfg.chunk, self.bench.workers)
        cache = self.store.response_cache()
        try:
            for start in range(0, len(pending), chunk):
                batch = pending[start : start + chunk]
                shards = self._shards(batch, structured, observation)
                results = self.bench.ask(self, model, key, [[batch[j] for j in shard] for shard in shards],
                                         observation, arrived=lambda answers: commit_answers(cache, answers))
                rows: list[Any] = [None] * len(batch)
                errors: list[Any] = [None] * len(batch)
                for shard, (got, errs, answers, _) in zip(shards, results):
                    commit_answers(cache, answers)
                    failed_iter = iter(errs)
                    for j, row in zip(shard, got):
                        rows[j] = row
                        errors[j] = next(failed_iter) if row is None else None
                for err in errors:  # in batch order, as the local runner meets them
                    if err is not None:
                        self.result.failed_calls += 1
                        self.result.failures.setdefault(model, err)
                self.result.new += sum(self.store.add_bench_results([r for r in rows if r is not None]))
                self.verifier.executed += sum(r[3] for r in results)
                if self.progress:
                    label = model if observation == "text" else f"{model} ({observation})"
                    self.progress(label, min(start + chunk, len(pending)), len(pending))
                if any(e is not None for e in errors):
                    return
        finally:
            cache.close()

    def _shards(self, batch: list[tuple[int, str, int]], structured: bool, observation: str) -> list[list[int]]:
        """Positions of the batch in up to --workers shards; requests with one cache key share a shard."""
        groups: dict[tuple[str, int], list[int]] = {}
        for j, (t, variant, k) in enumerate(batch):
            text = json.dumps(self.messages(self.tasks[t], variant, structured, observation), sort_keys=True)
            groups.setdefault((text, k), []).append(j)
        n = min(self.bench.workers, len(groups))
        shards: list[list[int]] = [[] for _ in range(n)]
        for g, positions in enumerate(groups.values()):
            shards[g * n // len(groups)].extend(positions)  # contiguous runs of groups, about equal
        return [sorted(s) for s in shards]
