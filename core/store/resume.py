"""What resuming a run needs from the store: a check before any write, and the command to print."""

from __future__ import annotations

import shlex
from typing import Sequence

from llmscaffold.core.store.errors import RunBusy
from llmscaffold.core.store.lease import busy_message
from llmscaffold.core.store.store import RunStore


def check_resumable(store: RunStore, run_id: str, sessions: int, takeover: bool = False) -> None:
    """Refuse, before any write, a run another process writes, a damaged store or an unreadable record."""
    writer = store.run_writer(run_id)
    if writer is not None and not takeover:
        raise RunBusy(busy_message(run_id, writer))
    store.quick_check()
    for s in store.sessions(run_id):
        if s.status != "done" and s.session_index < sessions:
            for _ in store.steps(run_id, s.session_index):  # the records the session continues from
                pass


def resume_command(run_id: str, db: str, flags: Sequence[str] = ()) -> str:
    """The command line that continues a run (with the executor's flags), quoted for a shell, in backquotes."""
    more = "".join(f" {shlex.quote(str(f))}" for f in flags)
    return f"`llmscaffold run --resume --run {shlex.quote(run_id)} --db {shlex.quote(db)}{more}`"
