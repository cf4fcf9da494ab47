"""What the store reports of a run and of a session (read back from its rows)."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict


class RunInfo(BaseModel):
    """One recorded run: its config and provenance, status and progress counts."""

    model_config = ConfigDict(extra="forbid")

    run_id: str
    """Unique id of the run."""
    name: str
    """The config's name (a preset such as exp1, or 'adhoc')."""
    config: dict[str, Any]
    """The ExperimentConfig as JSON."""
    config_hash: str
    """Hash of the config's identity (resume finds runs by it)."""
    seed: int
    """The run seed."""
    versions: dict[str, str | None]
    """Python and package versions that produced it."""
    git_rev: str | None
    """Git revision of the code, if run from a checkout."""
    created: str
    """UTC ISO time the run started."""
    finished: str | None
    """UTC ISO time it last finished (None while running or interrupted)."""
    status: str
    """running, done, failed or interrupted."""
    n_sessions: int = 0
    """Sessions started so far."""
    sessions_done: int = 0
    """Sessions completed."""
    n_steps: int = 0
    """Steps recorded."""

    def experiment_config(self) -> Any:
        """The stored config parsed back into an ExperimentConfig."""
        from llmscaffold.core.config import ExperimentConfig

        return ExperimentConfig.model_validate(self.config)


class SessionInfo(BaseModel):
    """One session of a run: its seed, status, error and recorded step count."""

    model_config = ConfigDict(extra="forbid")

    run_id: str
    """Run it belongs to."""
    session_index: int
    """0-based session number."""
    seed: int
    """Session seed (derived from the run seed and index)."""
    status: str
    """running, done or failed."""
    error: str | None
    """Why it failed, if it did."""
    n_steps: int
    """Steps recorded."""
