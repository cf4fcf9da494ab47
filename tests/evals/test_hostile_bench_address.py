"""Each bench answer records the server it was asked at (masked), and the report names it (issue 23 item 14's
"keep the address in the call record"): the address left the cache key and the model key, not the record."""

from __future__ import annotations

import json
import sqlite3

from llmscaffold.backends import LoopbackServer
from llmscaffold.core.cli.main import main
from llmscaffold.core.store import RunStore

SECRET = "addr-secret-0123456789"


def test_bench_rows_and_the_report_name_the_masked_server_each_answer_came_from(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test")
    db, out = tmp_path / "a.db", tmp_path / "out"
    with LoopbackServer(reply="Selected action is : 1") as first, LoopbackServer(reply="Selected action is : 1") as second:
        argv = ["bench", "sphere-top-v1", "--models", "openai/m,random", "--items", "2", "--no-plot", "--db", str(db)]
        urls = first.url, second.url
        assert main([*argv, "--api-base", f"{first.url}?key={SECRET}", "--out", str(tmp_path / "o1")]) == 0
        with sqlite3.connect(db) as conn:  # the second server is asked again once an answer and the cache are gone
            conn.execute("DELETE FROM llm_responses")
            conn.execute("DELETE FROM bench_results WHERE model = 'openai/m' AND item_id = "
                         "(SELECT MIN(item_id) FROM bench_results WHERE model = 'openai/m')")
        assert main([*argv, "--api-base", second.url, "--out", str(out)]) == 0
        assert first.requests and second.requests
    first_url, second_url = urls
    with RunStore(db) as store:
        rows = store.bench_results()
    asked = {r["api_base"] for r in rows if r["model"] == "openai/m"}
    assert asked == {f"{first_url}?key=***", second_url}  # each row: the server that answered it, masked
    assert {r["api_base"] for r in rows if r["model"] == "random"} == {None}  # a reference asks no server
    report = (out / "report.md").read_text()
    assert f"Asked at: openai/m at {first_url}?key=***, {second_url}." in report
    assert json.loads((out / "summary.json").read_text())["servers"] == {"openai/m": [f"{first_url}?key=***",
                                                                                      second_url]}
    assert f"{first_url}?key=***" in (out / "results.csv").read_text()
    written = b"".join(p.read_bytes() for p in tmp_path.rglob("*") if p.is_file())
    assert SECRET.encode() not in written and SECRET not in "".join(capsys.readouterr())
