"""Progress bars: on a terminal (a real pseudo-terminal) each long command shows one; piped, none at all."""

from __future__ import annotations

import fcntl
import os
import pty
import re
import struct
import subprocess
import sys
import termios
from pathlib import Path

import pytest

DRIVER = Path(__file__).with_name("progress_driver.py")
NAMES = ("run", "replay", "view", "report", "bench", "learn")
OFF = ("run_quiet", "bench_off")
"""Driver sections run with --quiet or --no-progress."""
# What tqdm draws: a percentage and bar, or a count with a rate ("12step [00:01, 9.1step/s]"), redrawn with \r
BAR = re.compile(r"\d+%\||\d+(?:step|picture|item|part|answer|fit)s? \[")


def _sections(text: str) -> dict[str, str]:
    parts = re.split(r"@@ (\w+)\r?\n", text)  # a cleared bar leaves the marker after a \r
    return dict(zip(parts[1::2], parts[2::2]))


def _env() -> dict[str, str]:
    return {**os.environ, "COLUMNS": "100", "PYTHONUNBUFFERED": "1"}


def test_a_bar_is_silent_and_costs_nothing_off_a_terminal(capsys):
    from llmscaffold.core.runtime.progress import bar, counter

    with bar(10, "x") as b:  # pytest's captured stderr is no terminal
        b.update(3)
        b.update_to(7)
        assert counter(b) is None
    assert capsys.readouterr().err == ""


@pytest.fixture(scope="module")
def tty_run(tmp_path_factory):
    """The driver with stderr on a pseudo-terminal and stdout piped: (stderr as the terminal got it, stdout)."""
    d = tmp_path_factory.mktemp("tty")
    master, slave = pty.openpty()
    # a terminal 30 rows by 100 columns (a fresh pseudo-terminal has 0 columns, where tqdm draws nothing)
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))
    proc = subprocess.Popen([sys.executable, str(DRIVER), str(d)], stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=slave, env=_env(), cwd=d)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:  # EIO: the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    out = proc.stdout.read().decode()
    assert proc.wait(timeout=120) == 0, (b"".join(chunks).decode(errors="replace")[-2000:], out[-1000:])
    os.close(master)
    return b"".join(chunks).decode(errors="replace"), out


def test_each_long_command_draws_a_bar_on_a_terminal(tty_run):
    err, _ = tty_run
    sections = _sections(err)
    assert set(sections) == {*NAMES, *OFF}
    for name in NAMES:
        assert BAR.search(sections[name]), (name, sections[name][-300:])
    for name in OFF:  # --quiet and --no-progress: no bar, even on a terminal
        assert not BAR.search(sections[name]) and "\x1b[" not in sections[name], (name, sections[name][-300:])


def test_stdout_stays_clean_while_stderr_is_a_terminal(tty_run):
    _, out = tty_run
    assert "recorded in" in out and "wrote" in out and not BAR.search(out) and "\r" not in out


def test_piped_every_command_is_quiet(tmp_path, capfd, monkeypatch):
    # in this process (its imports already paid for): pytest's captured stderr and stdout are files, not terminals
    sys.path.insert(0, str(DRIVER.parent))
    try:
        from progress_driver import main as drive
    finally:
        sys.path.remove(str(DRIVER.parent))
    monkeypatch.chdir(tmp_path)
    # replay and report are run piped by their own tests, which assert the same (test_replay, test_report)
    quiet = ("run", "view", "bench", "learn")
    assert drive(tmp_path, quiet) == 0
    out, err = capfd.readouterr()
    sections = _sections(err)
    assert set(sections) == set(quiet)
    for name, text in sections.items():
        assert not BAR.search(text) and "\r" not in text and "\x1b[" not in text, (name, text[-300:])
    assert "recorded in" in out and not BAR.search(out) and "\r" not in out
