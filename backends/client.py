"""LLMClient: cache, per-model concurrency limit, retries with backoff, concurrent fan-out."""

from __future__ import annotations

import logging
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from typing import Any, Callable, Iterable, Mapping

from pydantic import ValidationError

from llmscaffold.backends import ratelimit
from llmscaffold.backends.cache import (ResponseCache, as_hit, cache_entries, completion_as_scores, public_params,
                                        score_params, scores_as_completion)
from llmscaffold.backends.images import TEXT_ONLY_HINT, by_hash, has_images
from llmscaffold.backends.registry import get_backend
from llmscaffold.backends.scrub import scrub
from llmscaffold.backends.types import (Backend, BackendError, Completion, Request, ScoreOptions, Scores,
                                        TransientBackendError)
from llmscaffold.backends.client_checks import (  # noqa: F401 (re-exported: tests and callers read them here)
    IMAGES_HINT, MAX_ANSWER_CHARS, REPEATS_TO_STOP, Breaker, cap_answer, check_messages, client_options, scrub_completion,
    with_hint)

log = logging.getLogger("llmscaffold.backends")

KEEP_EVERY_S = 0.02
"""Answers arriving within this long of the last cache commit share the next one (commits cost ~0.1 ms)."""

class LLMClient:
    """Completes chats with one model: cached, rate-limited, retried, thread-safe."""

    def __init__(self, model: str, cache: ResponseCache | None = None, max_concurrency: int = 8,
                 retries: int = 3, backoff_s: float = 0.5, max_backoff_s: float = 30.0,
                 backend: Backend | None = None, rate_limiter: Any = None, **options: Any) -> None:
        if max_concurrency < 1:
            raise BackendError(f"model {model!r}: max_concurrency must be >= 1, got {max_concurrency}", model=model)
        if retries < 0:
            raise BackendError(f"model {model!r}: retries must be >= 0, got {retries}", model=model)
        self.model = model
        """The model name as the user gave it."""
        options, public = client_options(model, options)
        try:
            self.backend: Backend = backend if backend is not None else get_backend(model, **options)
        except BackendError as exc:  # a message naming a real api_base must not show its password
            raise BackendError(scrub(str(exc)), model=exc.model) from None
        """The backend answering (built from the registry unless given)."""
        self.cache = cache
        """Our response cache (None: every call goes to the model)."""
        self.max_concurrency = int(max_concurrency)
        """At most this many calls to this model in flight at once, across threads."""
        self.retries = int(retries)
        """Retries after a transient fault (rate limit, timeout, server error, connection)."""
        self.backoff_s = float(backoff_s)
        """First retry delay; doubles each retry."""
        self.max_backoff_s = float(max_backoff_s)
        """Cap on one retry delay."""
        # What identifies the answering model beyond its name (a GGUF path, a mock answer) belongs
        # in the cache key; credentials, transport settings and the server's address never do: the
        # same model asked the same thing at localhost or 127.0.0.1, or on a new port, is one answer
        # (a run's config keeps the address it was asked at). Entries cached with an address in their
        # key (before) are no longer hit, never misread.
        self._identity = public_params({k: v for k, v in public.items() if k != "api_base"})
        self.address: str | None = public.get("api_base")
        """The server asked, as recorded (its password and query values masked); None: the provider's default."""
        self.rate_limiter = rate_limiter
        """The limit shared with every worker asking this model (None: the one installed, if any)."""
        self._breaker = Breaker()
        self._sem = threading.BoundedSemaphore(self.max_concurrency)
        self._in_flight = 0
        self._peak = 0
        self._count_lock = threading.Lock()

    @property
    def prefers_structured(self) -> bool:
        """Whether to ask this model for JSON-schema output rather than free text."""
        return bool(getattr(self.backend, "prefers_structured", False))

    @property
    def accepts_images(self) -> bool:
        """Whether the backend takes image parts (its `accepts_images` flag; absent: text only)."""
        return bool(getattr(self.backend, "accepts_images", False))

    def check_images(self) -> None:
        """Raise BackendError (one line naming the model and what to do) if it takes no images."""
        if not self.accepts_images:
            why = getattr(self.backend, "text_only_reason", None) or "its backend reads text only"
            raise BackendError(f"model {self.model!r} cannot take images ({why}): {TEXT_ONLY_HINT}",
                               model=self.model)

    @property
    def peak_concurrency(self) -> int:
        """The most calls this client has had in flight at once (for tests and benchmarks)."""
        return self._peak

    def complete(self, messages: list[dict[str, Any]], temperature: float = 0.0, max_tokens: int = 256,
                 sample_index: int = 0, json_schema: dict[str, Any] | None = None) -> Completion:
        """One completion (from the cache when present); raises BackendError when it fails."""
        return self._complete(self._request({"messages": messages, "temperature": temperature,
                                             "max_tokens": max_tokens, "sample_index": sample_index,
                                             "json_schema": json_schema}))

    def check_score(self) -> None:
        """Raise BackendError (one line naming the model) if its backend cannot score candidates."""
        if not callable(getattr(self.backend, "score", None)):
            raise BackendError(f"model {self.model!r} cannot score candidates (its backend has no score "
                               "method): use --choice generate or a model that scores (local/..., or a "
                               "LiteLLM model whose provider returns logprobs)", model=self.model)
        problem = getattr(self.backend, "score_problem", None)
        why = problem() if callable(problem) else None
        if why:
            raise BackendError(f"model {self.model!r} cannot score candidates: {why}; use --choice generate",
                               model=self.model)

    def score(self, messages: list[dict[str, Any]], n: int, prefix: str) -> Scores:
        """P(candidate 1..n) after messages and the answer prefix (cached); raises BackendError."""
        return self.score_many([(messages, n, prefix)])[0]

    def score_many(self, requests: Iterable[tuple[list[dict[str, Any]], int, str]],
                   return_errors: bool = False) -> list[Scores]:
        """Many score calls (messages, n, prefix) concurrently, in order, cached as complete_many is."""
        self.check_score()
        reqs = [(check_messages(self.model, m, copy=False), ScoreOptions(n=n, prefix=prefix))
                for m, n, prefix in requests]
        entries = cache_entries(self.model, [(m, score_params(self._identity, o), 0) for m, o in reqs])
        cache = self.cache
        if cache is None:
            hits: list[Completion | None] = [None] * len(reqs)
        elif hasattr(cache, "get_many"):
            hits = cache.get_many(entries)
        else:
            hits = [cache.get(e.model, m, e.params, 0) for e, (m, _) in zip(entries, reqs)]
        results: list[Scores | None] = [completion_as_scores(h) if h is not None else None for h in hits]
        errors: list[BackendError | None] = [None] * len(reqs)

        def run(i: int) -> None:
            messages, options = reqs[i]
            try:
                results[i] = self._call(messages, {"max_tokens": 4, "sample_index": 0}, options)
            except BackendError as exc:
                errors[i] = exc
                results[i] = Scores(model=self.model, error=scrub(str(exc)), probs=[0.0] * options.n)

        def keep(done: list[int]) -> None:
            answered = [i for i in done if errors[i] is None and results[i] is not None]
            if cache is not None and hasattr(cache, "put_many"):
                cache.put_many([(entries[i], scores_as_completion(results[i])) for i in answered])
            elif cache is not None:
                for i in answered:
                    cache.put(self.model, reqs[i][0], entries[i].params, 0, scores_as_completion(results[i]))

        self._fan_out([i for i, r in enumerate(results) if r is None], run, keep)
        if not return_errors:
            for exc in errors:
                if exc is not None:
                    raise exc
        return [r for r in results if r is not None]

    def complete_many(self, requests: Iterable[Request | Mapping[str, Any]],
                      return_errors: bool = False) -> list[Completion]:
        """Many completions concurrently (up to max_concurrency), in the order given.

        A failed request raises its BackendError once all have finished, unless return_errors,
        in which case it comes back as a Completion with error set and text ''. With a cache that
        has get_many/put_many, the batch is looked up in one query, only the misses are asked (a
        key repeated in the batch once) and each answer is written the moment it arrives (those
        arriving together in one transaction): a killed process pays again only for the calls in flight.
        """
        reqs = [self._checked(r) if isinstance(r, Request) else self._request(r) for r in requests]
        if not reqs:
            return []
        n = len(reqs)
        results: list[Completion | None] = [None] * n
        errors: list[BackendError | None] = [None] * n
        cache = self.cache
        batched = cache is not None and hasattr(cache, "get_many") and hasattr(cache, "put_many")
        if batched:
            # One lookup for the whole batch; only the misses go to the model, each distinct key
            # once (a repeat is answered from the first, as the cache would have answered it).
            entries = cache_entries(self.model, [(r.messages, self._key_params(r), r.sample_index) for r in reqs])
            first: dict[str, int] = {}
            todo: list[int] = []
            repeats: list[tuple[int, int]] = []
            for i, hit in enumerate(cache.get_many(entries)):
                if hit is not None:
                    results[i] = hit
                elif first.setdefault(entries[i].key, i) == i:
                    todo.append(i)
                else:
                    repeats.append((i, first[entries[i].key]))
            ask = self._fresh
        else:
            todo, repeats, ask = list(range(n)), [], self._complete

        def run(i: int) -> None:
            try:
                results[i] = ask(reqs[i])
            except BackendError as exc:
                errors[i] = exc
                results[i] = exc.completion or Completion(text="", model=self.model, error=scrub(str(exc)),
                                                          sample_index=reqs[i].sample_index)

        def keep(done: list[int]) -> None:
            if batched:
                cache.put_many([(entries[i], results[i]) for i in done if errors[i] is None and results[i] is not None])

        self._fan_out(todo, run, keep)
        if batched:
            for i, j in repeats:
                errors[i] = errors[j]
                results[i] = as_hit(results[j]) if errors[j] is None else results[j]
        if not return_errors:
            for exc in errors:
                if exc is not None:
                    raise exc
        return [r for r in results if r is not None]

    def _fan_out(self, todo: list[int], run: Callable[[int], None], keep: Callable[[list[int]], None]) -> None:
        """run(i) for each i, up to max_concurrency at once; keep(done) as answers arrive.

        keep runs in this thread only (one connection commits, none waits on another). An answer is
        kept at once unless the last keep was under KEEP_EVERY_S ago (answers faster than a commit:
        a fake, a local server), then with the next: a killed process repays the calls in flight.
        """
        workers = min(self.max_concurrency, len(todo))
        held: list[int] = []
        last = time.monotonic() - KEEP_EVERY_S

        def arrived(done: list[int], flush: bool = False) -> None:
            nonlocal last
            held.extend(done)
            if held and (flush or time.monotonic() - last >= KEEP_EVERY_S):
                keep(sorted(held))
                held.clear()
                last = time.monotonic()

        try:
            if workers <= 1:
                for i in todo:
                    run(i)
                    arrived([i])
                return
            with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="llm") as pool:
                pending = {pool.submit(run, i): i for i in todo}
                while pending:
                    wait_s = max(0.0, last + KEEP_EVERY_S - time.monotonic()) if held else None
                    done, _ = wait(pending, timeout=wait_s, return_when=FIRST_COMPLETED)
                    arrived([pending.pop(f) for f in done], flush=not done)  # a timeout: what is held is due
                    for f in done:
                        f.result()  # a bug in run() (not a BackendError) is raised as pool.map raised it
        finally:
            arrived([], flush=True)  # the rest, whatever ended the loop

    def _checked(self, req: Request) -> Request:
        # A Request is already validated; only its messages' shape is the client's to check.
        check_messages(self.model, req.messages, copy=False)
        return req

    def _request(self, data: Mapping[str, Any]) -> Request:
        if not isinstance(data, Mapping):
            raise BackendError(f"model {self.model!r}: each request must be a Request or a dict with "
                               f"messages, got {type(data).__name__}", model=self.model)
        messages = check_messages(self.model, data.get("messages"))
        try:
            return Request.model_validate({**data, "messages": messages})
        except ValidationError as exc:
            first = exc.errors()[0]
            raise BackendError(f"model {self.model!r}: bad request: {'.'.join(map(str, first['loc']))}: "
                               f"{first['msg']}", model=self.model) from None

    def _key_params(self, req: Request) -> dict[str, Any]:
        # The backend identity plus what is asked: what the cache key is made of.
        params: dict[str, Any] = {**self._identity, "temperature": req.temperature, "max_tokens": req.max_tokens}
        if req.json_schema is not None:
            params["json_schema"] = req.json_schema
        return params

    def _complete(self, req: Request) -> Completion:
        key_params = self._key_params(req)
        if self.cache is not None:
            hit = self.cache.get(self.model, req.messages, key_params, req.sample_index)
            if hit is not None:
                return hit
        result = self._fresh(req)
        if self.cache is not None:
            self.cache.put(self.model, req.messages, key_params, req.sample_index, result)
        return result

    def _fresh(self, req: Request) -> Completion:
        """Ask the model (no cache), retrying transient faults; raises BackendError when it fails."""
        params: dict[str, Any] = {"temperature": req.temperature, "max_tokens": req.max_tokens}
        if req.json_schema is not None:
            params["json_schema"] = req.json_schema
        params["sample_index"] = req.sample_index
        return self._call(req.messages, params)

    def _call(self, messages: list[dict[str, Any]], params: dict[str, Any],
              score: ScoreOptions | None = None) -> Any:
        """One call (complete, or score when options are given) through the breaker: no call once the
        same failure repeated; the streak counted."""
        start = time.perf_counter()
        images = has_images(messages)
        stop = self._breaker.tripped()
        if stop is not None:  # the server would answer as it did: ask no more, say why in one line
            raise self._failed(with_hint(stop, images), start, 0, params["sample_index"], [])
        try:
            out = self._attempts(messages, params, start, score)
        except BackendError as exc:
            self._breaker.failed(str(exc))
            message = with_hint(str(exc), images)
            record = exc.completion.model_copy(update={"error": message}) if exc.completion else None
            raise BackendError(message, model=exc.model, completion=record) from None
        self._breaker.succeeded()
        return out

    def _attempts(self, messages: list[dict[str, Any]], params: dict[str, Any], start: float,
                  score: ScoreOptions | None = None) -> Any:
        if has_images(messages) and not self.accepts_images:
            try:
                self.check_images()
            except BackendError as exc:
                raise self._failed(str(exc), start, 0, params["sample_index"], []) from None
        attempt = 0
        retried: list[str] = []  # each retried fault, kept with the answer: retries leave a trace
        while True:
            attempt += 1
            # looked up per call: an executor installs its limiter after the policies are built
            limiter = self.rate_limiter if self.rate_limiter is not None else ratelimit.current()
            try:
                with self._sem:
                    # an image counts as its reference, not its base64 (a 512x384 PNG is ~20k characters)
                    ticket = limiter.acquire(self.model, ratelimit.estimate_tokens(
                        by_hash(messages), params["max_tokens"])) if limiter is not None else 0
                    self._enter()
                    out = None
                    try:
                        out = (self.backend.complete(messages, params) if score is None else
                               self.backend.score(messages, score))  # type: ignore[attr-defined]
                    finally:
                        self._leave()
                        if limiter is not None:  # answered or failed: it reached the provider
                            used = out.prompt_tokens + out.completion_tokens if isinstance(out, Completion) else 0
                            limiter.settle(self.model, ticket, used)
                want = Completion if score is None else Scores
                if not isinstance(out, want):
                    raise TypeError(f"the backend returned {type(out).__name__}, not {want.__name__}")
                if score is not None:
                    return out.model_copy(update={"latency_s": time.perf_counter() - start, "attempts": attempt,
                                                  "retry_errors": retried, "model": self.model, "cached": False})
                # Scrubbed here, where an answer enters: a key echoed by the model reaches no
                # record, cache row, export or report.
                return scrub_completion(cap_answer(out.model_copy(update={
                    "latency_s": time.perf_counter() - start, "attempts": attempt, "retry_errors": retried,
                    "sample_index": params["sample_index"], "model": self.model, "cached": False,
                })))
            except TransientBackendError as exc:
                fault = scrub(str(exc))
                if limiter is not None and exc.kind == "rate_limit":
                    limiter.rate_limited(self.model)  # every worker slows down, not only this one
                stop = self._breaker.tripped()
                if attempt > self.retries or stop is not None:  # spent, or others met the same end
                    raise self._failed(f"{fault} (gave up after {attempt} tries)", start, attempt,
                                       params["sample_index"], retried) from None
                retried.append(fault)
                delay = min(self.max_backoff_s, self.backoff_s * 2 ** (attempt - 1))
                log.warning("model %s: %s; retry %d/%d in %.2fs", self.model, fault, attempt, self.retries, delay)
                time.sleep(delay)
            except BackendError as exc:
                raise self._failed(str(exc), start, attempt, params["sample_index"], retried) from None
            except Exception as exc:  # a third-party backend's bug still becomes one clear line
                raise self._failed(f"model {self.model!r} failed: {type(exc).__name__}: {exc}",
                                   start, attempt, params["sample_index"], retried) from None

    def _failed(self, message: str, start: float, attempts: int, sample_index: int,
                retried: list[str]) -> BackendError:
        message = scrub(message)
        record = Completion(text="", model=self.model, latency_s=time.perf_counter() - start,
                            sample_index=sample_index, error=message, attempts=attempts,
                            retry_errors=retried)
        return BackendError(message, model=self.model, completion=record)

    def _enter(self) -> None:
        with self._count_lock:
            self._in_flight += 1
            self._peak = max(self._peak, self._in_flight)

    def _leave(self) -> None:
        with self._count_lock:
            self._in_flight -= 1
