"""Hostile paths, store damage, full disks, locks and resumes: one line, exit 2, nothing recorded lost.

Rival processes on one run are tests/core/test_store_lease.py's.
"""

from __future__ import annotations

import errno
import json
import os
import sqlite3
from pathlib import Path

import pytest

from llmscaffold.core.cli.main import main
from llmscaffold.core.config import ExperimentConfig
from llmscaffold.core.runtime.experiment import run_experiment
from llmscaffold.core.store import RunStore

CFG = ExperimentConfig(objects="3 cubes + 1 sphere", policy="random", mode="symbolic", sessions=4, steps=5, seed=2)
TABLES = ("runs", "sessions", "steps", "model_calls", "bench_results", "run_leases")


def _cli(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def _one_line(err: str) -> str:
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def _dump(db: str) -> dict[str, list]:
    """Everything recorded, table by table (a fresh connection, reading only)."""
    conn = sqlite3.connect(db)
    try:
        have = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        return {t: sorted(map(repr, conn.execute(f"SELECT * FROM {t}"))) for t in TABLES if t in have}
    finally:
        conn.close()


def _files(db: str) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in Path(db).parent.glob(Path(db).name + "*")}


def _record(db: str, cfg: ExperimentConfig = CFG) -> str:
    with RunStore(db) as store:
        return run_experiment(cfg, store, progress=False)


def _interrupt(db: str, run_id: str, session: int = 0, keep: int = 2) -> None:
    """Make the run look killed mid-session: later steps gone, session running, run interrupted."""
    conn = sqlite3.connect(db)
    with conn:
        conn.execute("DELETE FROM model_calls WHERE run_id = ? AND session_index = ? AND step >= ?",
                     (run_id, session, keep))
        conn.execute("DELETE FROM steps WHERE run_id = ? AND session_index = ? AND step >= ?", (run_id, session, keep))
        conn.execute("UPDATE sessions SET status = 'running', finished = NULL WHERE run_id = ? AND session_index = ?",
                     (run_id, session))
        conn.execute("UPDATE runs SET status = 'interrupted' WHERE run_id = ?", (run_id,))
    conn.close()


# -- item 1: no output lands on the store, by any path ------------------------------------------
def _aliases(tmp_path: Path) -> dict[str, str]:
    (tmp_path / "sub").mkdir()
    os.symlink(tmp_path / "runs.jsonl", tmp_path / "link.jsonl")
    os.link(tmp_path / "runs.jsonl", tmp_path / "hard.jsonl")
    return {"same name": "runs.jsonl", "other spelling": "sub/../runs.jsonl", "symlink": "link.jsonl",
            "hard link": "hard.jsonl", "its -wal": "runs.jsonl-wal", "absolute": str(tmp_path / "runs.jsonl")}


# (export takes only .jsonl/.parquet names, so the -wal case is bench --freeze's)
@pytest.mark.parametrize("alias", ["same name", "other spelling", "symlink", "hard link", "absolute"])
def test_export_never_writes_over_the_store(capsys, tmp_path, alias):
    _record("runs.jsonl")
    out = _aliases(tmp_path)[alias]
    before = _dump("runs.jsonl")
    rc, _, err = _cli(capsys, "export", "--db", "runs.jsonl", "--out", out)
    assert rc == 2 and "run store" in _one_line(err)
    assert _dump("runs.jsonl") == before
    assert not list(tmp_path.glob("*.partial*"))


LLM = CFG.model_copy(update={"policy": "llm", "model": "scripted", "sessions": 2, "steps": 3, "policy_options": {
    "client_options": {"replies": ["Selected action is : 1"], "cycle": True}}})


@pytest.mark.parametrize("alias", ["same name", "symlink", "hard link", "its -wal"])
def test_freeze_never_writes_over_the_store(capsys, tmp_path, alias):
    run_id = _record("runs.jsonl", LLM)  # an llm run: its steps offered candidates, so they can be frozen
    out = _aliases(tmp_path)[alias]
    before = _dump("runs.jsonl")
    rc, _, err = _cli(capsys, "bench", "--freeze", out, "--db", "runs.jsonl", "--run", run_id)
    assert rc == 2 and "run store" in _one_line(err)
    assert _dump("runs.jsonl") == before


def test_bench_and_report_folders_never_write_over_the_store(capsys, tmp_path):
    (tmp_path / "out").mkdir()
    _record("out/report.md")
    before = _dump("out/report.md")
    rc, _, err = _cli(capsys, "bench", "sphere-top-v1", "--models", "scripted", "--db", "out/report.md",
                      "--out", "out")
    assert rc == 2 and "run store" in _one_line(err)
    rc, _, err = _cli(capsys, "report", "--db", "out/report.md", "--out", "out", "--no-snapshots", "--no-exact")
    assert rc == 2 and "run store" in _one_line(err)
    assert _dump("out/report.md") == before  # bench asked no model and recorded nothing


def test_export_onto_a_folder_is_one_line(capsys, tmp_path):
    _record("e.db")
    (tmp_path / "d.jsonl").mkdir()
    rc, _, err = _cli(capsys, "export", "--db", "e.db", "--out", "d.jsonl")
    assert rc == 2 and "folder" in _one_line(err)
    assert list((tmp_path / "d.jsonl").iterdir()) == []


def test_an_export_that_fails_midway_leaves_the_old_file(capsys, tmp_path, monkeypatch):
    from llmscaffold.core.store import export

    _record("e.db")
    Path("old.jsonl").write_text("the previous export\n")

    def full_disk(store, run_id, path, *status):
        Path(path).write_text('{"half": ')
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(export, "_write_jsonl", full_disk)
    before = _dump("e.db")
    rc, _, err = _cli(capsys, "export", "--db", "e.db", "--out", "old.jsonl")
    assert rc == 2 and "No space left on device" in _one_line(err)
    assert Path("old.jsonl").read_text() == "the previous export\n"
    assert not list(tmp_path.glob(".old*")) and _dump("e.db") == before


def test_bench_out_onto_a_file_is_refused_before_any_model_is_asked(capsys, tmp_path):
    Path("taken").write_text("mine\n")
    rc, _, err = _cli(capsys, "bench", "sphere-top-v1", "--models", "scripted", "--db", "b.db", "--out", "taken")
    assert rc == 2 and "not a folder" in _one_line(err)
    assert Path("taken").read_text() == "mine\n"
    assert not Path("b.db").exists() or _dump("b.db")["bench_results"] == []


# -- damage: a bad page, a hand-edited row, a dropped table ------------------------------------
def _damage_page(db: str) -> None:
    """Overwrite the header of a steps leaf page in the middle of the file."""
    data = bytearray(Path(db).read_bytes())
    size = int.from_bytes(data[16:18], "big") or 65536
    leaves = [i for i in range(1, len(data) // size)
              if data[i * size] == 0x0D and b'{"run_id"' in data[i * size:(i + 1) * size]]
    assert len(leaves) >= 3, "the fixture run should span several pages"
    at = leaves[len(leaves) // 2] * size
    data[at:at + 8] = b"\xff" * 8
    Path(db).write_bytes(bytes(data))


@pytest.fixture
def big_run(tmp_path) -> str:
    run_id = _record("d.db", CFG.model_copy(update={"sessions": 12}))
    _interrupt("d.db", run_id, session=11)
    assert not Path("d.db-wal").exists()  # closed: every page is in the main file
    return run_id


def test_a_damaged_page_gets_one_line_and_no_write(capsys, big_run):
    _damage_page("d.db")
    before = _files("d.db")
    for argv in (["export", "--db", "d.db", "--run", big_run, "--out", "x.jsonl"],
                 ["run", "--run", big_run, "--db", "d.db", "--no-progress"],
                 ["report", "--db", "d.db", "--out", "rep", "--no-snapshots", "--no-exact"]):
        rc, _, err = _cli(capsys, *argv)
        assert rc == 2 and "damaged" in _one_line(err), argv
    assert _files("d.db") == before and not Path("x.jsonl").exists()


@pytest.mark.parametrize("edit", ["UPDATE steps SET record = '{\"oops\": 1}' WHERE session_index = 11 AND step = 1",
                                  "UPDATE steps SET record = 'not json' WHERE session_index = 11 AND step = 0",
                                  "UPDATE runs SET config = '{\"name\": ' ",
                                  "DROP TABLE steps",
                                  "DROP TABLE sessions"])
def test_a_hand_edited_store_gets_one_line_and_no_write(capsys, big_run, edit):
    conn = sqlite3.connect("d.db")
    conn.execute(edit)
    conn.commit()
    conn.close()
    before = _files("d.db")
    for argv in (["export", "--db", "d.db", "--run", big_run, "--out", "x.jsonl"],
                 ["run", "--run", big_run, "--db", "d.db", "--no-progress"],
                 ["run", "--policy", "random", "--mode", "symbolic", "--objects", "3 cubes + 1 sphere",
                  "--sessions", "12", "--steps", "5", "--seed", "2", "--resume", "--db", "d.db", "--no-progress"],
                 ["report", "--db", "d.db", "--out", "rep", "--no-snapshots", "--no-exact"]):
        rc, _, err = _cli(capsys, *argv)
        line = _one_line(err)
        assert rc == 2 and any(w in line for w in ("damaged", "does not read back", "no run")), (argv, line)
    assert _files("d.db") == before and not Path("x.jsonl").exists()


# -- a full disk, a locked store ----------------------------------------------------------------
def test_a_full_disk_stops_with_one_line_and_keeps_every_record(capsys, monkeypatch):
    from llmscaffold.core.store import store as store_module

    first = _record("f.db")
    kept = _dump("f.db")
    real = store_module.connect

    def small_disk(path):
        conn = real(path)
        pages = conn.execute("PRAGMA page_count").fetchone()[0]
        conn.execute(f"PRAGMA max_page_count = {pages + 3}")  # SQLITE_FULL a few pages on
        return conn

    monkeypatch.setattr(store_module, "connect", small_disk)
    argv = ["run", "--policy", "random", "--mode", "symbolic", "--sessions", "40", "--steps", "10", "--seed", "5",
            "--db", "f.db", "--no-progress"]
    rc, _, err = _cli(capsys, *argv)
    assert rc == 2 and "full" in _one_line(err)
    after = _dump("f.db")
    assert [r for r in after["steps"] if first in r] == [r for r in kept["steps"] if first in r]
    monkeypatch.setattr(store_module, "connect", real)  # space freed: the run resumes where it stopped
    rc, _, err = _cli(capsys, *argv[:-3], "--resume", "--db", "f.db", "--no-progress")
    assert rc == 0, err
    with RunStore("f.db") as store:
        resumed = [r for r in store.runs() if r.run_id != first]
        assert len(resumed) == 1 and resumed[0].status == "done" and resumed[0].n_steps == 400
        with RunStore("ref.db") as other:  # an uninterrupted run of the same config
            ref = run_experiment(resumed[0].experiment_config(), other, progress=False)
            want = [(s.session_index, s.step, s.state_after.state_id) for s in other.steps(ref)]
        assert [(s.session_index, s.step, s.state_after.state_id) for s in store.steps(resumed[0].run_id)] == want


def test_a_store_locked_by_another_program_gets_one_line(capsys, monkeypatch):
    from llmscaffold.core.store import db

    _record("l.db")
    before = _dump("l.db")
    monkeypatch.setattr(db, "BUSY_TIMEOUT_MS", 200)  # the real wait is 30 s
    other = sqlite3.connect("l.db", isolation_level=None)
    other.execute("BEGIN IMMEDIATE")  # a program holding the write lock
    try:
        rc, _, err = _cli(capsys, "run", "--policy", "random", "--mode", "symbolic", "--db", "l.db", "--no-progress")
        assert rc == 2 and "locked by another program" in _one_line(err)
        other.execute("ROLLBACK")
        other.execute("PRAGMA locking_mode = EXCLUSIVE")
        other.execute("BEGIN EXCLUSIVE")  # now not even a reader gets in
        other.execute("INSERT INTO migrations (name, applied) VALUES ('x', 'y')")
        rc, _, err = _cli(capsys, "export", "--db", "l.db", "--out", "x.jsonl")
        assert rc == 2 and "locked by another program" in _one_line(err)
        other.execute("ROLLBACK")
    finally:
        other.close()
    assert _dump("l.db") == before and not Path("x.jsonl").exists()


# -- resume: the recorded run is what continues ---------------------------------------------------
SCRIPTED = ["--policy-option", 'client_options={"replies": ["Selected action is : 1"], "cycle": true}']


def test_a_variant_file_is_pinned_in_the_run(capsys):
    Path("mine.txt").write_text("Build the tallest tower you can. TEXT-A")
    argv = ["run", "--objects", "3 cubes", "--mode", "symbolic", "--model", "scripted", "--variant", "mine.txt",
            "--sessions", "2", "--steps", "3", *SCRIPTED, "--db", "v.db", "--no-progress", "--json"]
    rc, out, err = _cli(capsys, *argv)
    assert rc == 0, err
    run_id = json.loads(out)["run_id"]
    _interrupt("v.db", run_id, session=1, keep=1)
    Path("mine.txt").write_text("Knock every tower down. TEXT-B")  # edited between a kill and the resume
    before = _dump("v.db")
    rc, _, err = _cli(capsys, *argv, "--resume")
    line = _one_line(err)
    assert rc == 2 and "mine.txt changed since run" in line and f"--run {run_id} --db v.db" in line
    assert _dump("v.db") == before
    rc, _, err = _cli(capsys, "run", "--run", run_id, "--db", "v.db", "--no-progress")  # the recorded text
    assert rc == 0, err
    Path("mine.txt").unlink()  # nor is the file needed any more
    rc, _, err = _cli(capsys, "run", "--run", run_id, "--db", "v.db", "--no-progress")
    assert rc == 0, err
    with RunStore("v.db") as store:
        systems = [s.decision.messages[0]["content"] for s in store.steps(run_id)]
        options = store.run(run_id).config["policy_options"]
    assert len(systems) == 6 and all("TEXT-A" in s and "TEXT-B" not in s for s in systems)
    assert options["variants"] == {"mine.txt": "Build the tallest tower you can. TEXT-A"}
    assert len(options["variant_files"]["mine.txt"]) == 64


def test_resume_keeps_the_recorded_options_but_may_move_to_another_server(capsys):
    from llmscaffold.backends import LoopbackServer

    with LoopbackServer(reply="Selected action is : 2") as first:
        rc, out, err = _cli(capsys, "run", "--objects", "3 cubes", "--mode", "symbolic", "--model", "openai/lb",
                            "--api-base", first.url, "--sessions", "2", "--steps", "2", "--db", "o.db",
                            "--no-progress", "--json")
        assert rc == 0, err
    run_id = json.loads(out)["run_id"]
    _interrupt("o.db", run_id, session=1, keep=1)
    before = _dump("o.db")
    for argv, match in [
        (["--policy-option", "max_reasks=5"], "drop --policy-option"),
        (["--seed", "3"], "drop --seed"),
        (["--api-base", ""], "--api-base is empty"),
        (["--db", "elsewhere.db"], "does not exist"),
    ]:
        full = ["run", "--run", run_id, "--db", "o.db", "--no-progress", *argv]
        rc, _, err = _cli(capsys, *full)
        assert rc == 2 and match in _one_line(err), (argv, err)
    assert _dump("o.db") == before and not Path("elsewhere.db").exists()
    with sqlite3.connect("o.db") as con:  # the lost step's answer would come from the cache (no address in its key)
        con.execute("DELETE FROM llm_responses")
    with LoopbackServer(reply="Selected action is : 2") as second:  # the first server is gone
        rc, _, err = _cli(capsys, "run", "--run", run_id, "--db", "o.db", "--api-base", second.url,
                          "--no-progress")
        assert rc == 0, err
        assert len(second.requests) == 1
    with RunStore("o.db") as store:
        assert store.run(run_id).status == "done" and store.run(run_id).n_steps == 4


def test_the_resume_hint_names_the_store(capsys, tmp_path):
    (tmp_path / "sub").mkdir()
    rc, _, err = _cli(capsys, "run", "--objects", "3 cubes", "--mode", "symbolic", "--model", "scripted",
                      "--policy-option", 'client_options={"replies": []}', "--sessions", "1", "--steps", "2",
                      "--db", "sub/x.db", "--no-progress")
    line = _one_line(err)
    assert rc == 2 and "--db sub/x.db" in line and "llmscaffold run --resume --run" in line
    assert not Path("llmscaffold.db").exists()


@pytest.mark.parametrize("argv, match", [
    (["run", "--model", "scripted", "--mode", "symbolic", *SCRIPTED, "--policy-option", "max_reasks=100000000",
      "--db", "r.db"], "max_reasks: Input should be less than or equal to 100"),
    (["report", "--db", "r.db", "--exact-steps", "500", "--no-snapshots"], "--exact-steps 500 is beyond"),
])
def test_bounds_on_resume_and_report_options(capsys, argv, match):
    _record("r.db")
    before = _dump("r.db")
    rc, _, err = _cli(capsys, *argv)
    assert rc == 2 and match in _one_line(err)
    assert _dump("r.db") == before and not Path("report").exists()


def test_twenty_reasks_as_the_authors_used_are_allowed(capsys):
    rc, out, err = _cli(capsys, "run", "--model", "scripted", "--mode", "symbolic", "--sessions", "1", "--steps", "1",
                        *SCRIPTED, "--policy-option", "max_reasks=20", "--db", "m.db", "--no-progress", "--json")
    assert rc == 0, err
    assert json.loads(out)["steps_recorded"] == 1


def test_a_database_fault_outside_the_store_is_one_line(monkeypatch, capsys):
    import sqlite3

    from llmscaffold.core.cli import cmd_experiments
    from llmscaffold.core.cli.main import main

    def boom(args):
        raise sqlite3.DatabaseError("database disk image is malformed")

    monkeypatch.setattr(cmd_experiments, "run", boom)  # registered when main builds its parser
    assert main(["experiments"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "malformed" in err and "Traceback" not in err
