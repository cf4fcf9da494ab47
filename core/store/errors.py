"""Faults of the store itself (damaged, locked, full, taken over) as one-line StoreErrors."""

from __future__ import annotations

import errno
import functools
import inspect
import json
import sqlite3
from typing import Any, Callable, TypeVar

from pydantic import ValidationError

from llmscaffold.core.base.types import UserError, short_error

F = TypeVar("F", bound=Callable[..., Any])

# The busy timeout db.connect sets (kept here: this module imports nothing of the store).
LOCK_WAIT_S = 30


class StoreError(UserError):
    """The run store cannot be read or written; whoever catches it writes nothing more to it."""


class RunBusy(StoreError):
    """Another live process holds the run's lease."""


class LeaseLost(StoreError):
    """This process's lease on a run was taken over by another process."""


# SQLite's primary result codes (the low byte of an extended code) for faults that are no damage.
_SQLITE_READONLY, _SQLITE_FULL = 8, 13
_AGAIN = "run the same command again (`run` with --resume continues its run; `bench` resumes by itself)"


def _code(exc: BaseException) -> int | None:
    code = getattr(exc, "sqlite_errorcode", None)
    return code & 0xFF if isinstance(code, int) else None


def describe(exc: BaseException, path: str) -> str:
    """One line saying what went wrong with the store at path and what to do."""
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    if (isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT) or _code(exc) == _SQLITE_FULL
            or "database or disk is full" in text):
        return (f"no space left for {path} ({text}): the store is not damaged and every committed record is "
                f"kept; free some space (or raise the quota), then {_AGAIN}")
    if (isinstance(exc, OSError) and exc.errno in (errno.EROFS, errno.EACCES, errno.EPERM)
            or _code(exc) == _SQLITE_READONLY or "readonly database" in text or "read-only" in text):
        return (f"{path} is read-only here ({text}): the store is not damaged and every committed record is "
                f"kept; make the file and its folder writable (permissions, a read-only mount), then {_AGAIN}")
    if isinstance(exc, sqlite3.OperationalError) and ("locked" in text or "busy" in text):
        return (f"{path} is locked by another program (waited {LOCK_WAIT_S} s: {text}); close the program "
                "holding it (an open `sqlite3` shell, a viewer) and run the command again")
    if "disk I/O error" in text:
        return (f"cannot read or write {path} ({text}); check that its disk is present and not full, "
                "then run the command again")
    if isinstance(exc, ValidationError):
        return (f"{path}: a recorded row does not read back ({short_error(exc)}); the store was edited or "
                "damaged: restore it from a backup or use another --db")
    if isinstance(exc, (json.JSONDecodeError, sqlite3.DatabaseError)):
        return (f"{path} is damaged ({text}); copy what is readable with `sqlite3 {path} .recover` "
                "into a new file, or use another --db")
    return f"{path}: {text}"


def to_store_error(exc: BaseException, path: str) -> StoreError:
    """The StoreError for a sqlite, validation or decoding fault (or a full disk)."""
    return StoreError(describe(exc, path))


_FAULTS = (sqlite3.DatabaseError, ValidationError, json.JSONDecodeError)
# Not faults of the store but of the code using it (a duplicate key, a closed connection).
_BUGS = (sqlite3.IntegrityError, sqlite3.ProgrammingError)


def guarded(method: F) -> F:
    """Turn store faults raised by a RunStore method (or generator method) into StoreError."""
    if inspect.isgeneratorfunction(method):
        @functools.wraps(method)
        def gen(self: Any, *args: Any, **kwargs: Any) -> Any:
            try:
                yield from method(self, *args, **kwargs)
            except (StoreError, *_BUGS):
                raise
            except _FAULTS as exc:
                raise to_store_error(exc, self.path) from None
        return gen  # type: ignore[return-value]

    @functools.wraps(method)
    def plain(self: Any, *args: Any, **kwargs: Any) -> Any:
        try:
            return method(self, *args, **kwargs)
        except (StoreError, *_BUGS):
            raise
        except _FAULTS as exc:
            raise to_store_error(exc, self.path) from None
    return plain  # type: ignore[return-value]


class GuardedCursor:
    """A read cursor whose fetches raise StoreError for store faults (RunStore.execute returns one)."""

    def __init__(self, cursor: Any, path: str) -> None:
        self._cursor, self.path = cursor, path

    @property
    def description(self) -> Any:
        """The columns of the result, as sqlite3.Cursor.description."""
        return self._cursor.description

    @guarded
    def fetchone(self) -> Any:
        """The next row, or None."""
        return self._cursor.fetchone()

    @guarded
    def fetchall(self) -> list[Any]:
        """Every remaining row."""
        return self._cursor.fetchall()

    @guarded
    def fetchmany(self, size: int = 64) -> list[Any]:
        """Up to size rows."""
        return self._cursor.fetchmany(size)

    @guarded
    def __iter__(self) -> Any:
        yield from self._cursor
