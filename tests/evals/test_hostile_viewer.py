"""Hostile strings in every field a page shows: the viewer, report.html and the leaderboard render them as text
in headless chromium, and no injected markup or script runs."""

from __future__ import annotations

import json
import re

import pytest

from llmscaffold.backends import ScriptedBackend, register_backend
from llmscaffold.core.cli.main import main

from browser_helpers import chromium

# Each piece would run (setting data-pwned on <html>) or blank the page if the data were not inert:
# "<!--<script>" makes the HTML parser swallow the rest of the page, "</script>" ends the data script.
MARK = "document.documentElement.dataset.pwned=1"
HOSTILE = ("<!--<script> </script><script>" + MARK + "</script><img src=x onerror=" + MARK + "> "
           "<svg onload=" + MARK + "> \u2028\u2029 ]]> --> &amp; &lt;b&gt; ${x} `x` \\u003c")
REPLY = HOSTILE + "\nSelected action is : 1"

register_backend("hostileview", lambda model, **options: ScriptedBackend([REPLY], model=model, cycle=True))


def _no_injection(dom: str) -> None:
    assert "data-pwned" not in dom, "an injected script or handler ran"
    assert "<svg" not in dom and "<img src=\"x\"" not in dom  # the markup is text, not elements


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile-view")
    db = str(d / "h.db")
    assert main(["run", "--objects", "3 cubes + 1 sphere", "--policy", "llm", "--model", "hostileview",
                 "--mode", "symbolic", "--sessions", "1", "--steps", "2", "--seed", "1", "--no-progress",
                 "--name", HOSTILE.replace("\u2028", "").replace("\u2029", "")[:200], "--db", db]) == 0
    assert main(["bench", "sphere-top-v1", "--models", "hostileview", "--db", db, "--out", str(d / "bo"),
                 "--no-plot"]) == 0
    assert main(["view", "--db", db, "--out", str(d / "site"), "--max-snapshots", "0"]) == 0
    return d


def _page_data(page: str) -> dict:
    return json.loads(re.search(r"const DATA = (.*);\n", page).group(1))


def test_the_data_script_holds_no_markup_and_parses_to_the_stored_strings(site):
    page = (site / "site" / "index.html").read_text()
    blob = re.search(r"const DATA = (.*);\n", page).group(1)
    assert not set("<>&\u2028\u2029") & set(blob)
    data = _page_data(page)
    step = data["runs"][0]["sessions"][0]["steps"][0]
    assert step["raw"] == REPLY and data["runs"][0]["name"].startswith("<!--<script>")
    assert any(a["raw"] == REPLY for it in data["bench"][0]["items"] for cell in it["cells"].values() for a in cell)


@pytest.mark.parametrize("fragment", ["#r0-s0-t0", "#bench-0"])
def test_the_viewer_renders_the_hostile_strings_as_text(site, tmp_path, fragment):
    dom = chromium("--dump-dom", (site / "site" / "index.html").as_uri() + fragment, tmp=tmp_path / "p").stdout
    _no_injection(dom)
    assert 'id="nav-0"' in dom and 'id="nav-bench-0"' in dom  # the whole page was drawn
    if fragment == "#bench-0":
        assert "suite sphere-top-v1" in dom and 'id="item-' in dom
    else:
        assert "run " in dom and "&lt;!--&lt;script&gt;" in dom.split('id="raw"')[1][:200]


def test_every_field_the_viewer_shows_may_hold_anything(site, tmp_path):
    # run name, answer, prompt, colours in sentences, suite item ids, model names, statuses: all of them
    from llmscaffold.evals.viewer.build import render_page

    data = _page_data((site / "site" / "index.html").read_text())
    keys = {"id", "name", "raw", "prompt", "action", "sentence", "suite", "bench_id", "objects", "text", "source"}
    hostile = {k: [_strings(v, keys) for v in data[k]] for k in ("runs", "bench")}
    page = tmp_path / "index.html"
    page.write_text(render_page(hostile), encoding="utf-8")
    assert _page_data(page.read_text()) == hostile
    for fragment in ("#r0-s0-t0", "#bench-0"):
        dom = chromium("--dump-dom", page.as_uri() + fragment, tmp=tmp_path / "p").stdout
        _no_injection(dom)
        assert 'id="nav-0"' in dom and 'id="nav-bench-0"' in dom
        assert "&lt;!--&lt;script&gt;" in dom


def _strings(value, keys, key=None):
    """value with every string under the named keys (and every model name) prefixed by HOSTILE."""
    if isinstance(value, dict):
        out = {k: _strings(v, keys, k) for k, v in value.items()}
        if "models" in out and isinstance(out.get("items"), list):  # model names key the cells
            out["models"] = [HOSTILE + m for m in value["models"]]
            for it in out["items"]:
                it["cells"] = {HOSTILE + m: c for m, c in it["cells"].items()}
        return out
    if isinstance(value, list):
        return [_strings(v, keys, key) for v in value]
    if isinstance(value, str) and key in keys:
        return HOSTILE + value
    return value


def test_report_and_leaderboard_pages_show_hostile_names_as_text(site, tmp_path):
    from llmscaffold.core.store import RunStore
    from llmscaffold.evals.bench import leaderboard

    assert main(["report", "--db", str(site / "h.db"), "--out", str(tmp_path / "rep")]) == 0
    with RunStore(site / "h.db") as store:
        rows = [{**r, "model": HOSTILE + r["model"], "item_id": HOSTILE + r["item_id"]}
                for r in store.bench_results()]
    paths = leaderboard.write(rows, tmp_path / "lb", title=HOSTILE, plots=False)
    for page in (tmp_path / "rep" / "report.html", paths["html"]):
        dom = chromium("--dump-dom", page.as_uri(), tmp=tmp_path / "p").stdout
        _no_injection(dom)
        assert "&lt;!--&lt;script&gt;" in dom and "</body>" in dom
