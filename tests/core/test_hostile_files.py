"""The store's file under hostile conditions: refused commands create nothing, a full or read-only store
is said to be what it is (not damaged), and a store deleted or replaced mid-run is never reported as recorded."""

from __future__ import annotations

import os
import shutil
import sqlite3
from pathlib import Path

import pytest

from llmscaffold.backends import EchoBackend, ScriptedBackend, register_backend
from llmscaffold.core.cli.main import main
from llmscaffold.core.store import RunStore

register_backend("files-textonly", lambda model, **o: EchoBackend(model=model, accepts_images=False))
register_backend("files-one", lambda model, **o: ScriptedBackend(["Selected action is : 1"], model=model, cycle=True))

RUN = ["run", "--objects", "3 cubes", "--mode", "symbolic", "--no-progress"]


@pytest.mark.parametrize("argv", [
    [*RUN, "--model", "files-textonly", "--observation", "text+image", "--db", "new.db"],
    [*RUN, "--model", "files-textonly", "--observation", "image"],  # the default store, llmscaffold.db
    [*RUN, "--model", "no-such-provider/none", "--db", "new.db"],
    [*RUN, "--model", "files-one", "--variant", "no-such-variant", "--db", "new.db"],
    [*RUN, "--policy", "random", "--workers", "0", "--db", "new.db"],
    ["bench", "sphere-top-v1", "--models", "files-textonly", "--observation", "text+image", "--db", "new.db",
     "--out", "bo"],
    ["bench", "sphere-top-v1", "--models", "no-such-provider/none", "--db", "new.db", "--out", "bo"],
    ["bench", "sphere-top-v1", "--models", "files-one", "--variants", "no-such-variant", "--db", "new.db",
     "--out", "bo"],
])
def test_a_refused_command_creates_no_file(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert sorted(p.name for p in Path(".").iterdir()) == []  # no .db, -wal, -shm or report folder


def test_a_refusal_never_deletes_a_store_that_was_there(capsys):
    assert main([*RUN, "--policy", "random", "--steps", "1", "--sessions", "1", "--db", "old.db"]) == 0
    assert main([*RUN, "--model", "files-textonly", "--observation", "image", "--db", "old.db"]) == 2
    with RunStore("old.db") as store:
        assert len(store.runs()) == 1


def _limit_pages(monkeypatch, extra: int) -> None:
    """Every SQLite connection from now on may grow its file by `extra` pages only: SQLITE_FULL for real."""
    real = sqlite3.connect

    def connect(*args, **kwargs):
        conn = real(*args, **kwargs)
        pages = conn.execute("PRAGMA page_count").fetchone()[0]
        conn.execute(f"PRAGMA max_page_count = {pages + extra}")
        return conn

    monkeypatch.setattr(sqlite3, "connect", connect)


@pytest.mark.parametrize("policy", [["--policy", "random"], ["--model", "files-one"]])
def test_a_full_disk_says_so_and_resume_continues_once_there_is_space(policy, monkeypatch, capsys):
    argv = [*RUN, *policy, "--sessions", "2", "--steps", "6", "--db", "s.db"]
    assert main([*RUN, "--policy", "random", "--steps", "1", "--sessions", "1", "--db", "s.db"]) == 0  # the schema
    capsys.readouterr()
    with monkeypatch.context() as m:
        _limit_pages(m, 4)
        assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "no space left" in err, err
    assert "damaged" not in err.replace("not damaged", "") and ".recover" not in err and "--resume" in err
    assert main([*argv, "--resume"]) == 0
    with RunStore("s.db") as store:
        run = store.runs()[-1]
        assert run.status == "done" and len(list(store.steps(run.run_id))) == 12


def test_a_read_only_store_says_so_not_damaged(monkeypatch, capsys):
    assert main([*RUN, "--policy", "random", "--steps", "1", "--sessions", "1", "--db", "s.db"]) == 0
    capsys.readouterr()
    real = sqlite3.connect
    ro = f"{Path('s.db').resolve().as_uri()}?mode=ro"

    def connect(database, *args, **kwargs):  # the file opened read-only, as on a read-only mount
        if str(database) == "s.db" or str(database) == str(Path("s.db").resolve()):
            return real(ro, *args, **{**kwargs, "uri": True})
        return real(database, *args, **kwargs)

    monkeypatch.setattr(sqlite3, "connect", connect)
    assert main([*RUN, "--policy", "random", "--steps", "1", "--sessions", "1", "--db", "s.db"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "read-only" in err, err
    assert "damaged" not in err.replace("not damaged", "") and ".recover" not in err


def _deleting(after: int, replace: bool):
    """A model whose answer number `after` deletes the store (or puts another store in its place)."""
    n = {"i": 0}

    def reply(messages, params):
        n["i"] += 1
        if n["i"] == after:
            for suffix in ("-wal", "-shm", ""):
                Path(f"s.db{suffix}").unlink(missing_ok=True)
            if replace:
                shutil.copy("other.db", "s.db")
        return "Selected action is : 1"

    return reply


@pytest.mark.parametrize("replace", [False, True])
def test_a_store_deleted_or_replaced_mid_run_is_no_record(replace, capsys):
    assert main([*RUN, "--policy", "random", "--steps", "1", "--sessions", "1", "--db", "other.db"]) == 0
    reply = _deleting(3, replace)
    register_backend("files-deleter", lambda model, **o: ScriptedBackend([reply], model=model, cycle=True))
    capsys.readouterr()
    assert main([*RUN, "--model", "files-deleter", "--sessions", "1", "--steps", "5", "--db", "s.db"]) == 2
    out, err = capsys.readouterr()
    assert "recorded in" not in out
    assert len(err.strip().splitlines()) == 1
    assert ("replaced by another file" if replace else "was deleted") in err and "run the command again" in err
    assert os.path.exists("s.db") == replace


def test_a_bench_whose_store_is_deleted_mid_bench_is_no_record(capsys):
    reply = _deleting(5, False)
    register_backend("files-deleter-b", lambda model, **o: ScriptedBackend([reply], model=model, cycle=True))
    assert main(["bench", "sphere-top-v1", "--models", "files-deleter-b", "--db", "s.db", "--out", "bo",
                 "--no-plot"]) == 2
    out, err = capsys.readouterr()
    assert "store s.db" not in out and "was deleted" in err and len(err.strip().splitlines()) == 1
