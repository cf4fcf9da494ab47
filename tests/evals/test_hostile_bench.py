"""Hostile `bench` input: one line and exit 2, asked before any model, nothing recorded lost."""

from __future__ import annotations

from pathlib import Path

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
