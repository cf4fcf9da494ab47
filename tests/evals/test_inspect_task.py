"""The inspect_ai task: the same answers give the same choices and scores as `llmscaffold bench`."""

from __future__ import annotations

import hashlib
import json
import math
import re
import statistics
from pathlib import Path

import pytest

pytest.importorskip("inspect_ai")

from llmscaffold.backends import LoopbackServer  # noqa: E402
from llmscaffold.core.cli.main import main  # noqa: E402
from llmscaffold.core.store import RunStore  # noqa: E402
from llmscaffold.evals.bench.inspect_task import score_values  # noqa: E402

SUITE = "gen-offset-topple-v1"  # 40 of its 250 items disagree: both doors leave them out of the scores
SCORES = ("hit", "parse_ok", "height_gain", "affordance_violation")


def scripted(messages: list[dict]) -> str:
    """A deterministic model: its answer is a function of the user prompt only (some unparsable)."""
    user = next(m["content"] for m in messages if m["role"] == "user")
    k = len(re.findall(r"^\d+ \) ", user, flags=re.M))
    h = int(hashlib.sha256(user.encode()).hexdigest(), 16)
    if h % 9 == 0:
        return "I would rather not choose any of these."
    return f"<reasoning>It looks interesting.</reasoning>\n\nSelected action is : {h % k + 1}"


def inspect_eval(task_args: dict, model: str, log_dir: Path, **kw):
    """`inspect eval llmscaffold/affordances` in this process: the task found by its registry name."""
    from inspect_ai import eval as inspect_eval_

    [log] = inspect_eval_("llmscaffold/affordances", model=model, task_args=task_args, log_dir=str(log_dir),
                          display="none", log_realtime=False, score_display=False, **kw)
    assert log.status == "success", log.error
    return log


def metrics_of(log) -> dict[str, dict[str, float]]:
    """{score: {metric: value}} of an inspect log's results."""
    return {s.name: {m.name: m.value for m in s.metrics.values()} for s in log.results.scores}


@pytest.mark.slow  # two frameworks over 250 items: ~20 s of CPU
def test_inspect_and_bench_agree_on_a_whole_generated_suite(tmp_path, monkeypatch):
    # inspect's provider for OpenAI-compatible servers (openai-api/<service>/<model>) wants a key: any will do
    monkeypatch.setenv("LOOPBACK_API_KEY", "sk-loopback")
    with LoopbackServer(reply=scripted) as server:
        rc = main(["bench", SUITE, "--models", "openai/scripted", "--api-base", server.url,
                   "--db", str(tmp_path / "b.db"), "--out", str(tmp_path / "bench"), "--no-plot"])
        assert rc == 0
        asked_by_bench = len(server.requests)
        log = inspect_eval({"suite": SUITE, "variant": "interesting"}, "openai-api/loopback/scripted", tmp_path / "logs",
                           model_base_url=server.url)
        inspect_requests = server.requests[asked_by_bench:]
    assert asked_by_bench == 250 and len(inspect_requests) == 250
    # the same messages reached the model through both doors
    bench_prompts = sorted(json.dumps(r["messages"], sort_keys=True) for r in server.requests[:asked_by_bench])
    inspect_prompts = sorted(json.dumps([{"role": m["role"], "content": m["content"]} for m in r["messages"]],
                                        sort_keys=True) for r in inspect_requests)
    assert bench_prompts == inspect_prompts

    with RunStore(tmp_path / "b.db") as store:
        rows = store.bench_results()
    bench_choice = {r["item_id"]: r["choice_index"] for r in rows}
    inspect_choice = {s.id: (int(s.scores["affordance_scores"].answer)
                             if s.scores["affordance_scores"].answer is not None else None) for s in log.samples}
    assert len(bench_choice) == 250 and inspect_choice == bench_choice
    assert None in bench_choice.values() and len(set(bench_choice.values())) > 3  # misses and several choices

    summary = json.loads((tmp_path / "bench" / "summary.json").read_text(encoding="utf-8"))["summary"]
    [cell] = summary
    got = metrics_of(log)
    headline = [score_values(r["score"], not r["score"].get("disagreement")) for r in rows]
    for score in SCORES:
        assert got[score]["mean"] == pytest.approx(cell[score][0], abs=1e-12), score
        values = [v[score] for v in headline if v[score] is not None]  # the bench's, as stored
        assert got[score]["stderr"] == pytest.approx(statistics.stdev(values) / math.sqrt(len(values)), abs=1e-12)
    assert 0 < cell["hit"][0] < 1 and cell["parse_ok"][0] < 1
    assert cell["n"] == 210  # the 40 disagreements are out of the bench's headline, and unscored in inspect
    assert sum(not s.scores["affordance_scores"].metadata["counted"] for s in log.samples) == 40
    # inspect's log holds each sample's prompt, candidates and labels as metadata
    sample = log.samples[0]
    assert sample.metadata["suite_hash"] and len(sample.metadata["candidates"]) == len(sample.metadata["labels"])
    assert sample.messages[0].role == "system" and "interesting outcome" in sample.messages[0].text


def test_order_bias_presentations_score_per_item_as_the_bench_does(tmp_path):
    from inspect_ai.model import ModelOutput, ModelUsage

    def answer(messages, *_):
        """mockllm's scripted output: the same function of the prompt as the loopback server's."""
        out = ModelOutput.from_content("mockllm", scripted([{"role": m.role, "content": m.text} for m in messages]))
        out.usage = ModelUsage(input_tokens=1, output_tokens=1, total_tokens=2)  # nothing for inspect to count
        return out

    suite = "order-bias-v1"
    log = inspect_eval({"suite": suite}, "mockllm/model", tmp_path / "logs", model_args={"custom_outputs": answer})
    with LoopbackServer(reply=scripted) as server:
        assert main(["bench", suite, "--models", "openai/scripted", "--api-base", server.url,
                     "--db", str(tmp_path / "b.db"), "--out", str(tmp_path / "bench"), "--no-plot"]) == 0
    with RunStore(tmp_path / "b.db") as store:
        bench_choice = {r["item_id"]: r["choice_index"] for r in store.bench_results()}
    assert any("#p" in k for k in bench_choice)
    assert {s.id: s.scores["affordance_scores"].answer for s in log.samples} == \
        {k: None if v is None else str(v) for k, v in bench_choice.items()}
    [cell] = json.loads((tmp_path / "bench" / "summary.json").read_text(encoding="utf-8"))["summary"]
    got = metrics_of(log)
    for score in SCORES:
        assert got[score]["item_mean"] == pytest.approx(cell[score][0], abs=1e-12), score


def test_the_task_is_an_inspect_extension_and_logs_where_inspect_view_looks(tmp_path):
    from importlib.metadata import entry_points

    from inspect_ai import eval as inspect_eval_
    from inspect_ai.log import list_eval_logs, read_eval_log

    [entry] = entry_points(group="inspect_ai", name="llmscaffold")  # what `inspect eval llmscaffold/...` loads
    assert entry.value == "llmscaffold.evals.bench.inspect_task"
    [log] = inspect_eval_("llmscaffold/affordances", model="mockllm/model", display="none",
                          task_args={"suite": "sphere-top-v1", "variant": "tower"})
    [info] = list_eval_logs("logs")  # no --log-dir: ./logs, which `inspect view` opens by default
    log = read_eval_log(info)
    assert log.eval.task == "llmscaffold/affordances" and len(log.samples) == 24
    # mockllm's fixed answer names no candidate: every answer is a format failure and a miss
    got = metrics_of(log)
    assert got["parse_ok"]["mean"] == 0 and got["hit"]["mean"] == 0
    assert "highest possible tower" in log.samples[0].messages[0].text
