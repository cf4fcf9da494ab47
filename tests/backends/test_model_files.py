"""Assembling a chunked GGUF once: atomic, verified, reused without re-hashing, safe under kill and races."""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time

import pytest

from llmscaffold.backends import BackendError
from llmscaffold.backends import model_files
from llmscaffold.backends.model_files import assemble_once, is_fresh, model_cache_dir


def chunks(tmp_path, sizes=(3000, 5000, 7)):
    """Chunk files of random bytes and the sha256 of their concatenation."""
    paths, digest = [], hashlib.sha256()
    for i, n in enumerate(sizes):
        data = os.urandom(n)
        p = tmp_path / f"c{i}"
        p.write_bytes(data)
        paths.append(p)
        digest.update(data)
    return paths, digest.hexdigest()


def test_assembles_verifies_and_leaves_no_temporary_file(tmp_path):
    parts, sha = chunks(tmp_path)
    target = tmp_path / "cache" / "m.gguf"
    assert assemble_once(parts, target, sha, "local/m") == target
    assert target.read_bytes() == b"".join(p.read_bytes() for p in parts)
    assert is_fresh(target, parts, sha)
    assert sorted(p.name for p in target.parent.iterdir()) == ["m.gguf", "m.gguf.lock", "m.gguf.ok"]


def test_a_fresh_file_is_reused_without_reading_it(tmp_path, monkeypatch):
    parts, sha = chunks(tmp_path)
    target = tmp_path / "m.gguf"
    assemble_once(parts, target, sha, "local/m")

    def no_reading(*a, **k):
        raise AssertionError("a fresh file was read again")

    monkeypatch.setattr(model_files, "_hash_file", no_reading)
    monkeypatch.setattr(model_files, "_concatenate", no_reading)
    assert assemble_once(parts, target, sha, "local/m") == target


@pytest.mark.parametrize("damage", ["truncate", "replace", "edit", "new_chunks"])
def test_a_damaged_or_outdated_file_is_made_again(tmp_path, damage):
    parts, sha = chunks(tmp_path)
    target = tmp_path / "m.gguf"
    assemble_once(parts, target, sha, "local/m")
    good = target.read_bytes()
    if damage == "truncate":
        with open(target, "r+b") as f:
            f.truncate(100)
    elif damage == "replace":  # same size, another file (another inode)
        (tmp_path / "other").write_bytes(b"x" * len(good))
        os.replace(tmp_path / "other", target)
    elif damage == "edit":  # same size and inode, new bytes and mtime
        time.sleep(0.01)
        with open(target, "r+b") as f:
            f.write(b"\0" * 10)
    else:  # the chunk packages reinstalled: the stamp names other chunk files
        parts = [p.rename(p.with_name(p.name + "-new")) for p in parts]
    assert not is_fresh(target, parts, sha)
    assemble_once(parts, target, sha, "local/m")
    assert target.read_bytes() == good and is_fresh(target, parts, sha)


def test_wrong_checksum_is_one_line_and_leaves_nothing(tmp_path):
    parts, _ = chunks(tmp_path)
    target = tmp_path / "cache" / "m.gguf"
    with pytest.raises(BackendError) as info:
        assemble_once(parts, target, "0" * 64, "local/m")
    assert "sha256" in str(info.value) and "reinstall" in str(info.value) and "\n" not in str(info.value)
    assert not target.exists() and not list(target.parent.glob("*.part"))


def test_unwritable_cache_folder_is_one_line(tmp_path):
    parts, sha = chunks(tmp_path)
    (tmp_path / "afile").write_text("not a folder")
    with pytest.raises(BackendError) as info:
        assemble_once(parts, tmp_path / "afile" / "sub" / "m.gguf", sha, "local/m")
    assert model_files.CACHE_ENV in str(info.value) and "\n" not in str(info.value)


ASSEMBLE = ("import sys; from pathlib import Path; from llmscaffold.backends.model_files import assemble_once; "
            "parts = [Path(p) for p in sys.argv[3:]]; assemble_once(parts, Path(sys.argv[1]), sys.argv[2], 'local/m')")


def test_killed_mid_write_leaves_no_half_file_and_the_next_call_finishes(tmp_path):
    parts, sha = chunks(tmp_path)
    target = tmp_path / "cache" / "m.gguf"
    # a chunk that is a FIFO nobody writes: the assembler blocks inside it, after the first chunk
    fifo = tmp_path / "slow"
    os.mkfifo(fifo)
    proc = subprocess.Popen([sys.executable, "-c", ASSEMBLE, str(target), sha, str(parts[0]), str(fifo)])
    deadline = time.monotonic() + 60
    while not list(target.parent.glob("*.part")) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert list(target.parent.glob("*.part")), "the assembler never started writing"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert not target.exists()  # only the temporary file was being written
    assemble_once(parts, target, sha, "local/m")
    assert hashlib.sha256(target.read_bytes()).hexdigest() == sha
    assert not list(target.parent.glob("*.part"))  # the killed one's leftover is gone


def test_two_processes_at_once_both_get_the_whole_file(tmp_path):
    parts, sha = chunks(tmp_path, sizes=(4 << 20, 4 << 20))
    target = tmp_path / "cache" / "m.gguf"
    procs = [subprocess.Popen([sys.executable, "-c", ASSEMBLE, str(target), sha, *map(str, parts)])
             for _ in range(2)]
    assert [p.wait(timeout=120) for p in procs] == [0, 0]
    assert hashlib.sha256(target.read_bytes()).hexdigest() == sha and is_fresh(target, parts, sha)


def test_cache_folder_follows_the_environment(tmp_path, monkeypatch):
    monkeypatch.delenv(model_files.CACHE_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert model_cache_dir() == tmp_path / "xdg" / "llmscaffold" / "models"
    monkeypatch.setenv(model_files.CACHE_ENV, str(tmp_path / "mine"))
    assert model_cache_dir() == tmp_path / "mine"
