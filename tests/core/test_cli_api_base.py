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


def test_the_same_model_at_another_address_is_answered_from_the_store(tmp_path, capsys):
    # The address is not part of what was asked: localhost for 127.0.0.1, or the same model on a new
    # port, asks nothing again; another model name (other weights) is asked afresh.
    with LoopbackServer(reply="Selected action is : 1") as a, LoopbackServer(reply="Selected action is : 2") as b:
        def bench(model, url, out):
            rc = main(["bench", "sphere-top-v1", "--models", model, "--api-base", url,
                       "--db", "b.db", "--out", str(tmp_path / out), "--no-plot"])
            assert rc == 0
            return capsys.readouterr().out

        assert "24 new answers, 0 already recorded" in bench("openai/same", a.url, "a")
        assert "0 new answers, 24 already recorded" in bench("openai/same", a.url.replace("127.0.0.1", "localhost"), "l")
        assert "0 new answers, 24 already recorded" in bench("openai/same", b.url, "b")
        assert len(a.requests) == 24 and len(b.requests) == 0
        assert "24 new answers, 0 already recorded" in bench("openai/other", b.url, "o")
        assert len(b.requests) == 24
        choices = {}
        for out in ("a", "l", "b", "o"):
            rows = list(csv.DictReader((tmp_path / out / "results.csv").read_text(encoding="utf-8").splitlines()))
            assert len(rows) == 24 and not any("127.0.0.1" in r["model"] or "localhost" in r["model"] for r in rows)
            choices[out] = {r["choice_index"] for r in rows}
        assert choices == {"a": {"1"}, "l": {"1"}, "b": {"1"}, "o": {"2"}}
    with RunStore("b.db") as store:
        assert {r["model"] for r in store.bench_results()} == {"openai/same", "openai/other"}


def test_a_run_at_another_address_of_the_same_server_is_answered_by_the_cache(capsys):
    with LoopbackServer(reply="Selected action is : 2") as server:
        def run(url):
            assert main(["run", "exp1", "--mode", "symbolic", "--sessions", "1", "--steps", "2", "--model",
                         "openai/loopback", "--api-base", url, "--db", "a.db", "--no-progress", "--json"]) == 0
            return json.loads(capsys.readouterr().out)

        url, other = server.url, server.url.replace("127.0.0.1", "localhost")
        first = run(url)
        asked = len(server.requests)
        second = run(other)
        assert second["run_id"] != first["run_id"] and len(server.requests) == asked  # every call a cache hit
        assert second["cached_calls"] == second["model_calls"] > 0
    with RunStore("a.db") as store:  # the address each run was asked at is kept with the run
        bases = [store.run(r["run_id"]).config["policy_options"]["client_options"]["api_base"] for r in (first, second)]
        assert bases == [url, other]
