"""What a run records about how to rebuild it: package versions and the git revision."""

from __future__ import annotations

import platform
import subprocess
from functools import lru_cache
from importlib import metadata
from pathlib import Path

PACKAGES = ("llmscaffold", "pybullet", "litellm", "numpy", "pydantic", "networkx", "llama_cpp_python")


@lru_cache(maxsize=1)
def package_versions() -> dict[str, str | None]:
    """Python and the key packages' versions (None where a package is not installed)."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


@lru_cache(maxsize=1)
def git_revision() -> str | None:
    """HEAD of the git checkout llmscaffold is installed from, '+dirty' if tracked files changed; None elsewhere."""
    here = Path(__file__).resolve().parent
    root = next((p for p in (here, *here.parents) if (p / ".git").exists()), None)
    if root is None:
        return None
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=3
        )
        if rev.returncode != 0:
            return None
        # Only tracked files, so the check stays cheap in a checkout full of run outputs.
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root, capture_output=True, text=True, timeout=3,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    suffix = "+dirty" if dirty.returncode == 0 and dirty.stdout.strip() else ""
    return rev.stdout.strip() + suffix
