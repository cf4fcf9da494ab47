"""`run --api-base` and `bench --api-base` reach an OpenAI-compatible server through LiteLLM."""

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
