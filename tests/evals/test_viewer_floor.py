"""Issue 13's floor: the viewer of a 40-session run (exp3, 10 steps each) opens in headless chromium in 3 s."""

from __future__ import annotations

import re
import time

import pytest

from llmscaffold.core.cli.main import main

from browser_helpers import chromium

OPEN_FLOOR_MS = 3000
# The scripted model answers with reasoning and a choice, so every step carries a prompt and a raw answer
# as an LLM run does (a random run's page has neither and would weigh a fifth as much).
REPLIES = '{"replies": ["A taller tower needs a cube on top of the stack, so I pick the first.\\nSelected action ' \
          'is : 1", "Putting one cube next to another sets up a base.\\nSelected action is : 3"], "cycle": true}'


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    d = tmp_path_factory.mktemp("view40")
    db = d / "v.db"
    assert main(["run", "exp3", "--model", "scripted", "--mode", "symbolic", "--sessions", "40", "--steps", "10",
                 "--db", str(db), "--no-progress", "--policy-option", "max_reasks=0",
                 "--policy-option", f"client_options={REPLIES}"]) == 0
    # the page is the page of every step; the browser loads only the shown step's two snapshots, so the
    # first session's (rendered here) are the ones opening costs: the full render is bench/viewer.py's
    assert main(["view", "--db", str(db), "--out", str(d / "site"), "--max-snapshots", "10"]) == 0
    return d / "site"


def test_a_40_session_run_opens_in_3_s(site, tmp_path, capsys):
    t0 = time.perf_counter()
    dom = chromium("--dump-dom", (site / "index.html").as_uri() + "#r0-s0-t0", tmp=tmp_path / "p",
                   virtual_time=False).stdout
    wall = time.perf_counter() - t0
    m = re.search(r'id="loaded">loaded in (\d+) ms; steps (\d+); images (\d+) (\w+)', dom)
    assert m, dom[-400:]
    ms, steps, images, ok = int(m[1]), int(m[2]), int(m[3]), m[4]
    with capsys.disabled():
        print(f"\nviewer of a 40-session run: opened in {ms} ms (browser start included: {wall:.2f} s)")
    assert steps == 400 and images == 2 and ok == "ok"
    assert ms <= OPEN_FLOOR_MS
    assert dom.count('id="nav-') >= 400 and "run " in dom and "session 0 / step 1" in dom


def test_steps_without_a_rendered_snapshot_say_so(site):
    import json

    page = (site / "index.html").read_text()
    data = json.loads(re.search(r"const DATA = (.*);\n", page).group(1).replace("<\\/", "</"))
    steps = [t for s in data["runs"][0]["sessions"] for t in s["steps"]]
    assert all(t["img_before"] for t in steps[:10]) and not any(t["img_before"] for t in steps[10:])
    assert all((site / t["img_after"]).read_bytes()[:4] == b"\x89PNG" for t in steps[:10])
