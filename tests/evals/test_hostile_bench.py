"""Hostile `bench` input: one line and exit 2, asked before any model, nothing recorded lost."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from llmscaffold.backends import LoopbackServer
from llmscaffold.core.cli.main import main


def test_a_failing_model_exits_2_with_one_retry_line_and_one_error(capsys):
    # every request at once: the retries of all 24 overlap (about 4 s of back-off in all)
    assert main(["bench", "sphere-top-v1", "--models", "failing", "--concurrency", "24", "--db", "b.db",
                 "--out", "out", "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len([ln for ln in lines if "retry" in ln]) == 1  # not one per concurrent request
    errors = [ln for ln in lines if ln.startswith("llmscaffold bench: error:")]
    assert len(errors) == 1 and "failing" in errors[0]


def test_zero_concurrency_is_refused_before_the_store_is_opened(capsys):
    assert main(["bench", "sphere-top-v1", "--models", "scripted", "--concurrency", "0", "--db", "b.db"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--concurrency must be at least 1" in err
    assert not Path("b.db").exists()


def test_a_server_refusing_every_picture_is_asked_a_few_times_not_64_and_the_line_names_images(capsys):
    from llmscaffold.backends import LoopbackServer

    with LoopbackServer(mode="error", fail_status=500) as server:  # as llama.cpp's server answers images
        rc = main(["bench", "sphere-top-v1", "--models", "openai/textonly", "--api-base", server.url,
                   "--observation", "text+image", "--db", "b.db", "--out", "out", "--no-plot"])
        asked = len(server.requests)
    assert rc == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    errors = [ln for ln in err.strip().splitlines() if ln.startswith("llmscaffold bench: error:")]
    assert len(errors) == 1 and "may not take images" in errors[0] and "--observation text" in errors[0], err
    from llmscaffold.backends.client import REPEATS_TO_STOP

    # at most the calls in flight when the third one gave up, each with its 4 tries; then no more (was 256)
    assert asked <= (REPEATS_TO_STOP + 4 - 1) * 4


def _stored_answers(db: str) -> int:
    import sqlite3

    with sqlite3.connect(db) as conn:  # what a killed bench left: its response cache rows
        return conn.execute("SELECT COUNT(*) FROM llm_responses").fetchone()[0]


@pytest.mark.slow
def test_kill_9_mid_batch_keeps_every_answer_received_and_the_rerun_asks_only_the_rest(tmp_path, capsys):
    # 24 items in one batch of 64: 4 at a time, 0.5 s each; killed once 12 have been asked
    argv = ["bench", "sphere-top-v1", "--models", "openai/slow", "--concurrency", "4", "--db", "b.db",
            "--out", "out", "--no-plot"]
    with LoopbackServer(reply="Selected action is : 1", latency_s=0.5) as server:
        proc = subprocess.Popen([sys.executable, "-m", "llmscaffold.core.cli.main", *argv, "--api-base", server.url],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=dict(os.environ))
        deadline = time.monotonic() + 120
        while len(server.requests) < 12:
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read() if proc.poll() else "slow"
            time.sleep(0.01)
        time.sleep(0.25)  # halfway through the 12th call: the 8 before it answered a quarter second ago
        proc.kill()  # SIGKILL: no handler runs, nothing is flushed on the way out
        proc.wait()
        asked = len(server.requests)
        kept = _stored_answers("b.db")
        assert 0 < asked < 24
        assert kept >= asked - 4  # at most the calls in flight (--concurrency) are lost
        assert main([*argv, "--api-base", server.url]) == 0
        assert len(server.requests) - asked == 24 - kept  # the re-run asked only what was not kept
    assert "24 new answers" in capsys.readouterr().out  # rows built from the kept answers, at no cost


def test_a_bench_whose_server_fails_midway_says_first_it_is_partial_and_resumes(tmp_path, capsys):
    state = {"n": 0}

    def reply(messages):
        state["n"] += 1
        if state["n"] >= 7:  # the 7th is the last answer: the server refuses everything after it
            server.mode, server.fail_status = "error", 400
        return "Selected action is : 1"

    argv = ["bench", "sphere-top-v1", "--models", "openai/dying", "--concurrency", "1", "--db", "b.db",
            "--out", "out", "--no-plot"]
    with LoopbackServer(reply=reply) as server:
        assert main([*argv, "--api-base", server.url]) == 2
    out, err = capsys.readouterr()
    first = "INCOMPLETE: 17 of 24 answers are missing"
    assert out.splitlines()[0].startswith(first) and "run the same command again to resume" in out.splitlines()[0]
    assert Path("out/report.md").read_text().startswith(first)
    summary = json.loads(Path("out/summary.json").read_text())
    assert summary["complete"] is False and summary["answers"] == 7 and summary["expected"] == 24
    assert first in Path("out/summary.csv").read_text() and first in Path("out/results.csv").read_text()
    assert len([ln for ln in err.splitlines() if ln.startswith("llmscaffold bench: error:")]) == 1
    with LoopbackServer(reply="Selected action is : 1") as again:  # the server back, on a new port
        assert main([*argv, "--api-base", again.url]) == 0
        assert len(again.requests) == 17
    out = capsys.readouterr().out
    assert "INCOMPLETE" not in out and "17 new answers, 7 already recorded" in out
    summary = json.loads(Path("out/summary.json").read_text())
    assert summary["complete"] is True and summary["incomplete"] is None
    assert "INCOMPLETE" not in Path("out/report.md").read_text() + Path("out/results.csv").read_text()


def test_a_finished_bench_with_a_reference_and_pictures_is_not_called_partial(capsys):
    # a reference answers the text observation only: its missing picture rows are none missing
    assert main(["bench", "sphere-top-v1", "--models", "echo,random", "--observation", "text,text+image",
                 "--db", "b.db", "--out", "out", "--no-plot"]) == 0
    assert "INCOMPLETE" not in capsys.readouterr().out
    summary = json.loads(Path("out/summary.json").read_text())
    assert summary["complete"] is True and summary["answers"] == summary["expected"] == 24 * 3
