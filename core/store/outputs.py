"""Writing outputs: never onto a run store (or its -wal/-shm) or an input, and whole or not at all."""

from __future__ import annotations

import os
import tempfile
from collections import Counter
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable, Iterator

from llmscaffold.core.base.types import UserError

# Stores open in this process (RunStore registers itself), so no output can land on one
# even when the command that writes was not told which store is open.
_OPEN_STORES: Counter[str] = Counter()
_STORE_SUFFIXES = ("", "-wal", "-shm", "-journal")


def register_store(path: str | Path) -> None:
    """Protect a store's files from outputs while it is open."""
    _OPEN_STORES[str(Path(path).resolve())] += 1


def unregister_store(path: str | Path) -> None:
    """The store was closed."""
    key = str(Path(path).resolve())
    _OPEN_STORES[key] -= 1
    if _OPEN_STORES[key] <= 0:
        del _OPEN_STORES[key]


def store_files(db: str | Path) -> list[Path]:
    """The store file and the journal files SQLite keeps beside it."""
    p = Path(db).resolve()
    return [p.with_name(p.name + s) for s in _STORE_SUFFIXES]


def _same_file(a: Path, b: Path) -> bool:
    if a == b:
        return True
    try:
        sa, sb = a.stat(), b.stat()
    except OSError:
        return False
    return (sa.st_dev, sa.st_ino) == (sb.st_dev, sb.st_ino)  # a hard link


def _protected(inputs: Iterable[str | Path], stores: Iterable[str | Path]) -> list[tuple[Path, str]]:
    out = [(f, "the run store") for db in (*_OPEN_STORES, *stores) for f in store_files(db)]
    for item in inputs:
        out.append((Path(item).resolve(), "an input of this command"))
    return out


def check_output(out: str | Path, inputs: Iterable[str | Path] = (), what: str = "--out",
                 stores: Iterable[str | Path] = ()) -> Path:
    """The resolved output file; UserError if it is a folder, a store's file (open or named) or an input."""
    target = Path(out).resolve()
    if target.is_dir():
        raise UserError(f"{what} {out} is a folder; give a file name")
    for path, kind in _protected(inputs, stores):
        if _same_file(target, path):
            raise UserError(f"{what} {out} is {kind} ({path}); writing there would destroy it: "
                            "give another output path")
    return target


def check_output_dir(out: str | Path, names: Iterable[str], inputs: Iterable[str | Path] = (),
                     what: str = "--out", stores: Iterable[str | Path] = ()) -> Path:
    """The resolved output folder; UserError if it is a file or any named output would hit a protected file."""
    folder = Path(out).resolve()
    if folder.exists() and not folder.is_dir():
        raise UserError(f"{what} {out} exists and is not a folder; give a folder for the outputs "
                        "(or remove the file)")
    for name in names:
        check_output(folder / name, inputs, what=f"{what} {out}: output", stores=stores)
    return folder


def _mode_for(target: Path) -> int:
    try:
        return target.stat().st_mode & 0o777
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


@contextmanager
def atomic_output(out: str | Path, inputs: Iterable[str | Path] = (), what: str = "--out") -> Iterator[Path]:
    """A temporary path beside out, renamed onto it when the block ends well (removed otherwise).

    An interrupted or failed write (a full disk) leaves the old file, if any, untouched.
    """
    inputs = list(inputs)
    target = check_output(out, inputs, what)
    if not target.parent.is_dir():
        raise UserError(f"{what} {out}: folder {target.parent} does not exist; create it first")
    try:
        # the temporary name keeps the suffix: writers that pick a format by it (savefig) still can
        fd, name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.stem}.partial-", suffix=target.suffix)
    except OSError as exc:
        raise UserError(f"cannot write {what} {out}: {exc.strerror or exc}") from None
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, _mode_for(target))
        check_output(out, inputs, what)  # the store may have been opened (or a link made) meanwhile
        os.replace(tmp, target)
    except OSError as exc:
        raise UserError(f"cannot write {what} {out}: {exc.strerror or exc}; nothing was replaced "
                        "(free space or fix the path, then run the command again)") from None
    finally:
        tmp.unlink(missing_ok=True)


def write_text_atomic(out: str | Path, text: str, inputs: Iterable[str | Path] = (), what: str = "--out") -> Path:
    """Write a whole text file through atomic_output; return the resolved path."""
    with atomic_output(out, inputs, what) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(out).resolve()
