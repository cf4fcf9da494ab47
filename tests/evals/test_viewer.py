"""The run viewer: the page's data matches the store; in headless chromium it renders and steps by key."""

from __future__ import annotations

import json
import re
import subprocess

import numpy as np
import pytest

from llmscaffold.core.cli.main import main

from browser_helpers import chromium


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    d = tmp_path_factory.mktemp("view")
    db = d / "v.db"
    assert main(["run", "--objects", "3 cubes + 1 sphere", "--policy", "random", "--mode", "symbolic",
                 "--sessions", "2", "--steps", "3", "--seed", "4", "--db", str(db)]) == 0
    assert main(["view", "--db", str(db), "--out", str(d / "site")]) == 0
    return db, d / "site"


def _data(page: str) -> dict:
    return json.loads(re.search(r"const DATA = (.*);\n", page).group(1).replace("<\\/", "</"))


def test_page_holds_every_step_with_its_candidates_and_images(site):
    from llmscaffold.core.store import RunStore

    db, out = site
    data = _data((out / "index.html").read_text())
    with RunStore(db) as store:
        recs = list(store.steps(store.runs()[-1].run_id))
    steps = [t for s in data["runs"][0]["sessions"] for t in s["steps"]]
    assert len(steps) == len(recs) == 6
    for t, rec in zip(steps, recs):
        assert t["height_after"] == rec.height_after and len(t["candidates"]) == len(rec.decision.candidates)
        assert all("height_after" in c for c in t["candidates"])
        assert (out / t["img_before"]).read_bytes()[:4] == b"\x89PNG"
    assert "http" not in (out / "index.html").read_text().split("<script>")[0]  # nothing fetched from outside


def _chromium(*args: str, tmp) -> subprocess.CompletedProcess:
    return chromium(*args, tmp=tmp)


def test_browser_shows_the_step_of_the_fragment_and_passes_the_key_selftest(site, tmp_path):
    db, out = site
    data = _data((out / "index.html").read_text())
    step = data["runs"][0]["sessions"][1]["steps"][1]
    url = (out / "index.html").as_uri() + "?selftest=1#r0-s1-t1"
    dom = _chromium("--dump-dom", url, tmp=tmp_path / "prof").stdout
    assert "selftest: pass" in dom, re.findall(r"id=\"(?:selftest|title)\">[^<]*", dom)
    assert "session 1 / step 2" in dom and f"action: {step['action']}" in dom


def test_screenshot_shows_the_snapshots(site, tmp_path):
    from PIL import Image

    _, out = site
    shot = tmp_path / "shot.png"
    _chromium(f"--screenshot={shot}", "--window-size=1280,900", (out / "index.html").as_uri() + "#r0-s0-t0",
              tmp=tmp_path / "prof")
    img = np.asarray(Image.open(shot).convert("RGB")).astype(float)
    region = img[60:400, 280:760]  # where the 'before' picture sits, right of the 260 px step list
    assert region.std() > 20  # a rendered scene, not a blank or a broken-image icon
