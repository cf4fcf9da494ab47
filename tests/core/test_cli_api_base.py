"""`run --api-base` and `bench --api-base` reach an OpenAI-compatible server through LiteLLM."""

import csv
import json

from llmscaffold.backends import LoopbackServer
from llmscaffold.core.cli.main import main
from llmscaffold.core.store import RunStore


def test_run_against_a_loopback_server(capsys):
    with LoopbackServer(reply="<reasoning>stack</reasoning>\nSelected action is : 2") as server:
        url = server.url
        rc = main(["run", "exp1", "--mode", "symbolic", "--sessions", "1", "--steps", "2",
                   "--model", "openai/loopback", "--api-base", server.url, "--db", "a.db",
                   "--no-progress", "--json"])
        assert rc == 0
        summary = json.loads(capsys.readouterr().out)
        assert summary["steps"] == 2
        assert len(server.requests) >= 2
    with RunStore("a.db") as store:
        steps = list(store.steps(summary["run_id"]))
        assert [s.decision.choice.index for s in steps] == [2, 2]
        assert steps[0].decision.action == steps[0].decision.candidates[1]
        assert store.run(summary["run_id"]).config["policy_options"]["client_options"]["api_base"] == url


def test_bench_against_a_loopback_server(tmp_path):
    with LoopbackServer(reply="Selected action is : 1") as server:
        rc = main(["bench", "sphere-top-v1", "--models", "openai/loopback", "--api-base", server.url,
                   "--db", "b.db", "--out", str(tmp_path / "out"), "--no-plot"])
        assert rc == 0
        assert len(server.requests) > 0
    assert (tmp_path / "out" / "report.md").exists()


def test_bench_keeps_the_results_of_each_server_apart(tmp_path, capsys):
    # Two servers answer for the same model name; one's answers must never stand for the other's.
    with LoopbackServer(reply="Selected action is : 1") as a, LoopbackServer(reply="Selected action is : 2") as b:
        def bench(server, out):
            rc = main(["bench", "sphere-top-v1", "--models", "openai/same", "--api-base", server.url,
                       "--db", "b.db", "--out", str(tmp_path / out), "--no-plot"])
            assert rc == 0
            return capsys.readouterr().out

        assert "24 new answers, 0 already recorded" in bench(a, "a")
        assert "24 new answers, 0 already recorded" in bench(b, "b")  # not A's 24, reused
        assert len(b.requests) == 24
        again = bench(b, "b2")  # a plain re-run resumes: nothing asked, nothing recomputed
        assert "0 new answers, 24 already recorded" in again and len(b.requests) == 24
        assert f"openai/same@{b.url}" in again and a.url not in again
        choices = {}
        for out, server in (("a", a), ("b", b)):
            rows = list(csv.DictReader((tmp_path / out / "results.csv").read_text(encoding="utf-8").splitlines()))
            assert len(rows) == 24 and {r["model"] for r in rows} == {f"openai/same@{server.url}"}
            choices[out] = {r["choice_index"] for r in rows}
        assert choices == {"a": {"1"}, "b": {"2"}}
        keys = {f"openai/same@{a.url}", f"openai/same@{b.url}"}  # url: only while the servers run
    with RunStore("b.db") as store:
        assert {r["model"] for r in store.bench_results()} == keys
