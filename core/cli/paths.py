"""Checks of the paths a command is given (--db, --out, ...), before it opens or creates anything."""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path
from typing import Any

PATH_FLAGS = ("db", "out", "config", "test", "variants_file", "state")
"""argparse destinations that hold a path (each command has some of them)."""


def _name_max(path: Path) -> int:
    # the limit of the filesystem the path would be on: its nearest existing folder's
    for folder in (path, *path.parents):
        try:
            return os.pathconf(folder, "PC_NAME_MAX")
        except (OSError, ValueError, AttributeError):
            continue
    return 255


def check_path(value: str, flag: str) -> None:
    """UserError (one line) for a path no file can have: a name too long, a symlink loop, a file as a folder."""
    from llmscaffold.core.base.types import UserError

    if value == "-" or not value:
        return
    path = Path(value)
    limit = _name_max(path)
    for part in path.parts:
        size = len(os.fsencode(part))
        if size > limit:
            raise UserError(f"{flag} {value[:60]}...: the name {part[:20]}... is {size} bytes, too long for "
                            f"this filesystem (at most {limit}); give a shorter path")
    if len(os.fsencode(value)) >= 4096:
        raise UserError(f"{flag} {value[:60]}...: the path is too long ({len(os.fsencode(value))} bytes); "
                        "give a shorter one")
    for depth, p in enumerate((path, *path.parents)):
        try:
            mode = os.stat(p).st_mode
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise UserError(f"{flag} {value}: {p} is a loop of symbolic links; give a real path") from None
            continue  # not there yet (it will be made), or a file higher up: found there
        if depth and not stat.S_ISDIR(mode):
            raise UserError(f"{flag} {value}: {p} is a file, not a folder; give a path inside a folder")
        if depth:
            return  # the nearest existing folder: everything below it can be made


def check_paths(args: Any) -> None:
    """check_path for every path option the command was given."""
    for dest in PATH_FLAGS:
        value = getattr(args, dest, None)
        if isinstance(value, str):
            check_path(value, "STATE.json" if dest == "state" else "--" + dest.replace("_", "-"))
