"""The viewer's bench view: in headless chromium, each item's row holds each model's choice and physics label."""

from __future__ import annotations

from html.parser import HTMLParser

import pytest

from llmscaffold.backends import ScriptedBackend, register_backend
from llmscaffold.core.cli.main import main

from browser_helpers import chromium


def _fake(reply):
    return lambda model, **options: ScriptedBackend([reply], model=model, cycle=True)


register_backend("viewfake-first", _fake("The first keeps things simple.\nSelected action is : 1"))
register_backend("viewfake-second", _fake("Selected action is : 2"))


class _Rows(HTMLParser):
    """The text of each cell of each table row with an id, as the browser left the DOM."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: dict[str, list[str]] = {}
        self._row: str | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "tr" and (a.get("id") or "").startswith("item-"):
            self._row = a["id"][5:]
            self.rows[self._row] = []
        elif tag == "td" and self._row is not None:
            self.rows[self._row].append("")

    def handle_endtag(self, tag):
        if tag == "tr":
            self._row = None

    def handle_data(self, data):
        if self._row is not None and self.rows[self._row]:
            self.rows[self._row][-1] += data


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    d = tmp_path_factory.mktemp("vbench")
    db = d / "b.db"
    assert main(["bench", "sphere-top-v1", "--models", "viewfake-first,viewfake-second", "--db", str(db),
                 "--verify", "physics", "--out", str(d / "bo")]) == 0
    assert main(["view", "--db", str(db), "--out", str(d / "site")]) == 0
    return db, d / "site"


def test_bench_table_in_the_browser_matches_the_store(site, tmp_path):
    from llmscaffold.core.store import RunStore
    from llmscaffold.evals.suites.catalog import load_suite

    db, out = site
    dom = chromium("--dump-dom", (out / "index.html").as_uri() + "#bench-0", tmp=tmp_path / "p").stdout
    parser = _Rows()
    parser.feed(dom)
    with RunStore(db) as store:
        rows = store.bench_results()
    items = {i.id: i for i in load_suite("sphere-top-v1").items}
    assert rows and set(parser.rows) == {r["item_id"] for r in rows}
    models = list(dict.fromkeys(f"{r['model']} / {r['variant']}" for r in rows))
    assert len(models) == 2 and models[0].startswith("viewfake-first / ")
    assert "suite sphere-top-v1" in dom and all(f"<th>{m}</th>" in dom for m in models)
    for r in rows:
        cells = parser.rows[r["item_id"]]
        text = cells[1 + models.index(f"{r['model']} / {r['variant']}")]
        phys, item = r["score"]["physics"], items[r["item_id"]]
        sentence = item.candidates[r["choice_index"] - 1].sentence(item.state.objects)
        assert f"choice {r['choice_index']}: {sentence}" in text
        assert f"{phys['status']}, height {r['score']['height_before']} -> {phys['height_after']}" in text
        assert ("fell" in text) == phys["fell"] and "[physics (re-executed)]" in text
    assert parser.rows[rows[0]["item_id"]][0] == rows[0]["item_id"]
