"""How many worker processes a command may start: never more than its work and this machine can use."""

from __future__ import annotations

import os

WAITING_PER_CPU = 4
"""Workers per CPU for work that mostly waits (a run's sessions wait on their model's answers)."""


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity where the OS says, else the machine's)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def cap_workers(asked: int, jobs: int, per_cpu: int = 1) -> int:
    """asked, at most one per job and per_cpu per usable CPU, at least 1 (--workers 100000 forks no more)."""
    return max(1, min(int(asked), int(jobs), per_cpu * usable_cpus()))
