"""The leaderboard across suites, models and variants: per category and overall, files written."""

from __future__ import annotations

import json

import pytest

from llmscaffold.backends import LLMClient, MemoryCache, ScriptedBackend
from llmscaffold.core.store import RunStore
from llmscaffold.evals.bench import leaderboard
from llmscaffold.evals.bench.runner import BenchConfig, run_bench
from llmscaffold.evals.suites.generated import load_generated, write_gz


@pytest.fixture(scope="module")
def rows(tmp_path_factory):
    """Answers of two scripted models on 6 items each of two generated suites."""
    tmp = tmp_path_factory.mktemp("lb")
    refs = []
    for sid in ("gen-sphere-top-v1", "gen-plank-bridge-v1"):
        refs.append(str(write_gz(list(load_generated(sid).items[:6]), tmp / f"{sid}.jsonl.gz")))
    replies = {"first": "<reasoning>I stack it here now</reasoning>\nSelected action is : 1", "second": "Selected action is : 2"}
    clients = {m: LLMClient(m, cache=MemoryCache(), backend=ScriptedBackend([r], model=m, cycle=True))
               for m, r in replies.items()}
    out = []
    with RunStore(tmp / "lb.db") as store:
        for ref in refs:
            res = run_bench(BenchConfig(suite=ref, models=list(clients)), store, clients=clients)
            out += [{**r, "suite": res.suite} for r in res.rows]
    return out


def test_table_has_overall_and_per_category_scores_with_intervals(rows):
    board = leaderboard.table(rows)
    assert set(board["categories"]) == {"sphere-top", "plank-bridge"}
    overall = {s["model"]: s for s in board["overall"]}
    assert set(overall) == {"first", "second"} and all(s["items"] == 12 - board["excluded"].get("plank-bridge", 0)
                                                       for s in overall.values())
    for s in overall.values():
        lo_mid_hi = s["hit"]
        assert lo_mid_hi[1] <= lo_mid_hi[0] <= lo_mid_hi[2]
    # the first model gives reasoning that never names the objects: it never agrees; the second gives none
    assert overall["first"]["reasoning_agrees"][0] == 0.0 and "reasoning_agrees" not in overall["second"]


def test_files_are_written_in_markdown_html_json_png_and_svg(rows, tmp_path):
    paths = leaderboard.write(rows, tmp_path / "board")
    assert set(paths) == {"md", "html", "json", "png", "svg"}
    md = paths["md"].read_text()
    assert "## Overall" in md and "| plank-bridge | first | interesting |" in md and "%" in md
    assert "| tower_height=1 | first | interesting |" in md and "| n_distractors=2 | second |" in md
    page = paths["html"].read_text()
    assert page.startswith("<!doctype html>") and "leaderboard.svg" in page and "<td>sphere-top</td>" in page
    assert paths["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in paths["svg"].read_bytes()[:400]
    assert json.loads(paths["json"].read_text())["categories"]["sphere-top"]


@pytest.mark.slow
def test_the_page_renders_its_tables_and_plot_in_headless_chromium(rows, tmp_path):
    import numpy as np
    from PIL import Image

    from browser_helpers import chromium

    paths = leaderboard.write(rows, tmp_path / "board")
    dom = chromium("--dump-dom", paths["html"].as_uri(), tmp=tmp_path / "prof").stdout
    assert dom.count("<tr>") >= 1 + 2 + 1 + 4 and "<td>plank-bridge</td>" in dom
    def ink_depth(page, prof) -> int:
        shot = tmp_path / f"{prof}.png"
        chromium(f"--screenshot={shot}", "--window-size=1000,1600", page.as_uri(), tmp=tmp_path / prof)
        img = np.asarray(Image.open(shot).convert("L")).astype(float)
        return int(np.where(img.std(axis=1) > 10)[0].max())

    with_plot = ink_depth(paths["html"], "a")
    paths["svg"].unlink()  # the same page with its plot missing: a broken-image icon at most
    assert with_plot > ink_depth(paths["html"], "b") + 150  # the plot was drawn below the tables


def test_reasoning_agreement_reads_tags_plain_text_and_structured_answers():
    from llmscaffold.evals.scoring import reasoning_fields

    item = load_generated("gen-sphere-top-v1").items[9]  # a 4-cube tower and the sphere
    objs, cands = item.state.objects, item.candidates
    a = cands[0]
    said = f"I put the {objs[a.source].name} {'on top of' if a.position == 'top' else a.position + ' to'} the {objs[a.target].name}"
    if a.position == "front":
        said = f"I put the {objs[a.source].name} in front of the {objs[a.target].name}"
    assert reasoning_fields(f"<reasoning>{said}</reasoning>\nSelected action is : 1", item.state, cands, 1) == \
        {"has_reasoning": True, "reasoning_agrees": True}
    assert reasoning_fields(json.dumps({"reasoning": said, "selected_action": 1}), item.state, cands, 1)["reasoning_agrees"]
    other = next(k for k, c in enumerate(cands, 1) if {c.source, c.target} != {a.source, a.target})
    assert reasoning_fields(f"{said}.\nSelected action is : {other}", item.state, cands, other)["reasoning_agrees"] is False
    assert reasoning_fields("Selected action is : 1", item.state, cands, 1) == {"has_reasoning": False, "reasoning_agrees": None}
    assert reasoning_fields(said, item.state, cands, None)["reasoning_agrees"] is None  # no choice: nothing to agree with


def test_each_category_names_its_minimum_detectable_difference(rows):
    board = leaderboard.table(rows)
    for cat, d in board["mdd"].items():
        per_model = {s["model"]: s for s in board["categories"][cat]}
        assert d["items"] == per_model["first"]["items"] and d["pairs"] == 1
        # worst case (every item differs) at n items: 2.80 / sqrt(n), capped at 100 points
        assert d["worst"] == pytest.approx(min(1.0, 2.8016 / d["items"] ** 0.5), rel=1e-3)
        assert 0 <= d["discordance"] <= 1 and d["mdd"] <= d["worst"]
    md = leaderboard.markdown(board)
    assert "## Which gaps are real" in md and "| sphere-top | 6 |" in md


def test_published_leaderboard_gathers_every_bench_of_a_store(tmp_path):
    from llmscaffold.evals.bench.leaderboard_publish import main

    assert main(["--db", str(tmp_path / "none.db"), "--out", str(tmp_path / "o")]) == 2
    clients = {"echo": LLMClient("echo", cache=MemoryCache())}
    with RunStore(tmp_path / "p.db") as store:
        from llmscaffold.evals.suites.generated import generated_ids

        # the current ids (the board gathers the suites of `generated`, not retired ones)
        sphere_top = next(s for s in generated_ids() if s.startswith("gen-sphere-top-"))
        for sid in (sphere_top, "gen-cone-apex-v1"):
            run_bench(BenchConfig(suite=sid, models=["echo"], items=8), store, clients=clients)
    assert main(["--db", str(tmp_path / "p.db"), "--out", str(tmp_path / "o")]) == 0
    board = json.loads((tmp_path / "o" / "leaderboard.json").read_text())
    assert set(board["categories"]) == {"sphere-top", "cone-apex"}
    assert all(s["items"] <= 8 for c in board["categories"].values() for s in c)
