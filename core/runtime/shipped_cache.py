"""A worker's response cache: it reads the run store's, and ships its new answers to the driver.

Workers of an executor (local pool processes, Ray actors) never write the store: the driver is
its one writer. A worker reads the response cache through a reader (the store's SQLiteCache
opened here, or a Ray actor on the driver's node) and keeps the answers its model gave in an
outbox; the driver drains them with each step or batch and writes them into the cache itself.
"""

from __future__ import annotations

import threading
from typing import Any, Sequence


def _hit(c: Any, sample_index: int) -> Any:
    # what SQLiteCache.get would return once the driver has written c: the same fields, no more
    from llmscaffold.backends.types import Completion

    return Completion(text=c.text, model=c.model, prompt_tokens=c.prompt_tokens,
                      completion_tokens=c.completion_tokens, cost_usd=0.0, latency_s=0.0, cached=True,
                      sample_index=sample_index, finish_reason=c.finish_reason, attempts=0)


class ShippedCache:
    """get/put (and get_many/put_many) as SQLiteCache has them; puts wait in an outbox."""

    def __init__(self, reader: Any) -> None:
        self.reader = reader
        """Anything with SQLiteCache's get and get_many (reads only)."""
        self._outbox: dict[str, tuple[Any, Any]] = {}  # key -> (CacheEntry, Completion), in order
        self._lock = threading.Lock()  # a Ray shard drains it while its answers still arrive

    def get(self, model: str, messages: list, params: dict, sample_index: int) -> Any:
        """The completion answered here and not yet shipped, else the store's, else None."""
        from llmscaffold.backends.cache import cache_key

        with self._lock:
            kept = self._outbox.get(cache_key(model, messages, params, sample_index))
        if kept is not None:
            return _hit(kept[1], sample_index)
        return self.reader.get(model, messages, params, sample_index)

    def put(self, model: str, messages: list, params: dict, sample_index: int, completion: Any) -> None:
        """Keep a successful answer until the driver drains it."""
        from llmscaffold.backends.cache import cache_entries

        if completion.error is None:
            (entry,) = cache_entries(model, [(messages, params, sample_index)])
            with self._lock:
                self._outbox[entry.key] = (entry, completion)

    def get_many(self, entries: Sequence[Any]) -> list[Any]:
        """For each CacheEntry: the answer kept here or the store's (one read for the rest)."""
        out: list[Any] = [None] * len(entries)
        ask = []
        with self._lock:
            held = [self._outbox.get(e.key) for e in entries]
        for i, (e, kept) in enumerate(zip(entries, held)):
            if kept is not None:
                out[i] = _hit(kept[1], e.sample_index)
            else:
                ask.append(i)
        if ask:
            for i, hit in zip(ask, self.reader.get_many([entries[i] for i in ask])):
                out[i] = hit
        return out

    def put_many(self, items: Any) -> None:
        """Keep many successful answers until the driver drains them."""
        keep = [(entry, completion) for entry, completion in items if completion.error is None]
        with self._lock:
            self._outbox.update((entry.key, (entry, completion)) for entry, completion in keep)

    def drain(self) -> list[tuple[tuple, str]]:
        """The kept answers as (CacheEntry fields, Completion JSON), for the driver; the outbox empties."""
        with self._lock:
            kept, self._outbox = self._outbox, {}
        return [(tuple(e), c.model_dump_json()) for e, c in kept.values()]

    def close(self) -> None:
        """Close the reader if it has a close()."""
        close = getattr(self.reader, "close", None)
        if close is not None:
            close()


class CacheOnly:
    """What a policy factory gets for the store on a worker: the response cache, nothing to write."""

    def __init__(self, cache: Any) -> None:
        self._cache = cache

    def response_cache(self) -> Any:
        """The worker's ShippedCache (None when the executor gives the worker none)."""
        return self._cache


def commit_answers(cache: Any, answers: list[tuple[tuple, str]]) -> None:
    """Write answers drained from a worker's ShippedCache into the driver's response cache."""
    if cache is None or not answers:
        return
    from llmscaffold.backends.cache import CacheEntry
    from llmscaffold.backends.types import Completion

    cache.put_many([(CacheEntry(*e), Completion.model_validate_json(c)) for e, c in answers])
