"""The run store: SQLite (WAL), named append-only migrations, summaries and dataset export."""

from llmscaffold.core.store.migrations import MIGRATIONS  # noqa: F401
from llmscaffold.core.store.store import (  # noqa: F401
    DEFAULT_DB, RunInfo, RunStore, SessionInfo, config_hash,
)
from llmscaffold.core.store.summary import run_summary  # noqa: F401
