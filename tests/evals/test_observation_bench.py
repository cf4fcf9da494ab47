"""Text against picture on frozen suites: deterministic renders, a loopback vision bench, the cache."""

from __future__ import annotations

import sqlite3
import subprocess
import sys

import pytest

from llmscaffold.backends import EchoBackend, LLMClient, LoopbackServer
from llmscaffold.backends.images import has_images
from llmscaffold.core.cli.main import main
from llmscaffold.core.observation import SceneImager
from llmscaffold.core.store import RunStore
from llmscaffold.evals.bench.observation import split_key
from llmscaffold.evals.bench.runner import BenchConfig, run_bench
from llmscaffold.evals.suites.catalog import load_suite
from llmscaffold.evals.suites.format import write_suite

SUITE = "sphere-top-v1"
_RENDER = """
import sys
from llmscaffold.core.observation import SceneImager
from llmscaffold.evals.suites.catalog import load_suite
items = load_suite({suite!r}).items
with SceneImager() as imager:
    for i in {order}:
        img = imager.image(items[i].state)
print(img.sha256, img.width, img.height)
"""


@pytest.fixture(scope="module")
def small_suite(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("suite") / "vision.jsonl"
    return str(write_suite(load_suite(SUITE).items[:4], path))


def test_a_frozen_item_gives_the_same_image_bytes_in_fresh_processes():
    # two processes, one rendering another item first: the picture depends on the item alone
    procs = [subprocess.Popen([sys.executable, "-c", _RENDER.format(suite=SUITE, order=order)],
                              stdout=subprocess.PIPE, text=True) for order in ([0], [1, 0])]
    outs = [p.communicate(timeout=120)[0].split() for p in procs]
    with SceneImager() as imager:
        here = imager.image(load_suite(SUITE).items[0].state)
    assert outs[0] == outs[1] == [here.sha256, "512", "384"]


def _reply(messages) -> str:
    # a stand-in vision model: another answer when it is shown a picture, so the table differs
    return "Selected action is : 2" if has_images(messages) else "Selected action is : 1"


def test_text_and_picture_bench_through_loopback_reruns_from_the_cache(small_suite, capsys):
    with LoopbackServer(reply=_reply) as server:
        argv = ["bench", small_suite, "--models", "openai/vlm,echo", "--api-base", server.url,
                "--observation", "text,text+image", "--db", "v.db", "--out", "out", "--no-plot"]
        assert main(argv) == 0
        report = capsys.readouterr().out
        assert len(server.requests) == 8  # 4 items x (text, text+image); echo answers in-process
        sent = [imgs for imgs in server.images if imgs]
        assert len(sent) == 4 and all((i[0].width, i[0].height) == (512, 384) for i in sent)
        assert "## Text against picture" in report and "| openai/vlm |" in report  # the address is no part of the model key
        assert "| text+image 512x384 |" in report and "hit gain vs text" in report
        with RunStore("v.db") as store:
            rows = store.bench_results()
        assert {split_key(r["model"])[1] for r in rows} == {"text", "text+image 512x384"}
        shown = {r["item_id"]: r["score"]["image_sha256"] for r in rows if r["model"].startswith("openai/vlm")
                 and split_key(r["model"])[1] != "text"}
        assert {i[0].sha256 for i in sent} == set(shown.values()) and len(shown) == 4  # one picture per item
        assert not any("image_sha256" in r["score"] for r in rows if split_key(r["model"])[1] == "text")
        choices = sorted((r["model"], r["item_id"], r["choice_index"]) for r in rows)

        assert main(argv) == 0  # recorded: nothing asked again
        assert len(server.requests) == 8 and "0 new answers" in capsys.readouterr().out
        with sqlite3.connect("v.db") as con:
            con.execute("DELETE FROM bench_results")
        assert main(argv) == 0  # answers forgotten: pictures rendered again, every answer from the cache
        assert len(server.requests) == 8
        capsys.readouterr()
    with RunStore("v.db") as store:
        again = store.bench_results()
    assert sorted((r["model"], r["item_id"], r["choice_index"]) for r in again) == choices
    assert all(r["score"]["cached"] for r in again if not r["model"].startswith("echo"))


def test_a_text_only_model_keeps_its_text_rows_and_names_the_refusal(small_suite):
    client = LLMClient("reader", backend=EchoBackend(accepts_images=False))
    config = BenchConfig(suite=small_suite, models=["reader"], observations=["text", "image"])
    with RunStore("t.db") as store:
        result = run_bench(config, store, clients={"reader": client})
    assert {r["model"] for r in result.rows} == {"reader"} and len(result.rows) == 4
    assert list(result.failures) == ["reader (image)"]
    assert "cannot take images" in result.failures["reader (image)"]
