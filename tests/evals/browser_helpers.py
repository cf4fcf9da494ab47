"""Debian's chromium, headless, for the viewer's tests: fails in CI when missing, skips elsewhere."""

from __future__ import annotations

import os
import shutil
import subprocess

import pytest

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--allow-file-access-from-files"]


def chromium(*args: str, tmp, virtual_time: bool = True) -> subprocess.CompletedProcess:
    """Run chromium headless with a fresh profile in tmp; virtual_time lets timers run out before a dump."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        if os.environ.get("CI") == "true" or os.environ.get("LLMSCAFFOLD_REQUIRE_MODEL") == "1":
            pytest.fail("chromium is required in CI but missing (scripts/ci_browser.sh installs it)", pytrace=False)
        pytest.skip("chromium is not installed (scripts/ci_browser.sh installs it)")
    flags = [*FLAGS, f"--user-data-dir={tmp}"] + (["--virtual-time-budget=3000"] if virtual_time else [])
    return subprocess.run([exe, *flags, *args], capture_output=True, text=True, timeout=60)
