"""Runs the long commands one after another in one process, a marker line on stderr before each.

Used by test_progress.py under a pseudo-terminal and piped: python progress_driver.py DIR
"""

from __future__ import annotations

import sys
from pathlib import Path


def commands(d: Path) -> list[tuple[str, list[str]]]:
    """(name, argv) of each command, on a small symbolic run (the CLI's defaults otherwise)."""
    db = str(d / "p.db")
    return [
        ("run", ["run", "--objects", "3 cubes", "--policy", "random", "--mode", "symbolic", "--sessions", "2",
                 "--steps", "3", "--seed", "1", "--db", db]),
        ("replay", ["replay", "--db", db, "--out", str(d / "r.gif")]),
        ("view", ["view", "--db", db, "--out", str(d / "site")]),
        ("report", ["report", "--db", db, "--out", str(d / "rep"), "--no-exact", "--no-snapshots"]),
        ("bench", ["bench", "sphere-top-v1", "--models", "drivefake", "--db", str(d / "b.db"), "--out", str(d / "bo")]),
        # a small test set (3 items per cell, not 30): the bar is what is tested, not the learner
        ("learn", ["learn", "--db", db, "--out", str(d / "learn"), "--sizes", "5", "--seeds", "1", "--per-cell", "3"]),
        # the same commands asked for no bar: none, even on a terminal
        ("run_quiet", ["run", "--objects", "3 cubes", "--policy", "random", "--mode", "symbolic", "--sessions", "2",
                       "--steps", "3", "--seed", "2", "--db", db, "--quiet"]),
        ("bench_off", ["bench", "sphere-top-v1", "--models", "drivefake", "--db", str(d / "b2.db"), "--out",
                       str(d / "bo2"), "--no-progress"]),
    ]


def main(d: Path, only: tuple[str, ...] | None = None) -> int:
    """Run every command (or those named in only); 1 if one failed."""
    from llmscaffold.backends import ScriptedBackend, register_backend
    from llmscaffold.core.cli.main import main as cli

    register_backend("drivefake", lambda model, **o: ScriptedBackend(["Selected action is : 1"], model=model,
                                                                     cycle=True))
    import time

    failed = 0
    for name, argv in commands(d):
        if only is not None and name not in only:
            continue
        print(f"@@ {name}", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        failed |= cli(argv) != 0
        print(f"{name} took {time.perf_counter() - t0:.2f} s", file=sys.stderr, flush=True)
    return int(failed)


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1])))
