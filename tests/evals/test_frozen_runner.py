"""Bench runner: stored and resumable results, samples, structured output, partial failures."""

import pytest

from llmscaffold.backends import LLMClient, MemoryCache, ScriptedBackend
from llmscaffold.backends.types import BackendError
from llmscaffold.core.base.types import Outcome, OutcomeStatus, UserError
from llmscaffold.core.store import RunStore
from llmscaffold.evals.bench.runner import BenchConfig, bench_id, model_key, run_bench
from llmscaffold.evals.scoring import PhysicsVerifier
from llmscaffold.evals.suites.catalog import load_suite


def _client(name, replies, cache=None, **kw):
    backend = ScriptedBackend(replies, model=name, **kw)
    return LLMClient(name, cache=cache if cache is not None else MemoryCache(), backend=backend, max_concurrency=2), backend


def _best_answer(messages, params):
    """An oracle-ish fake: always names the candidate that puts the sphere on top, else 1."""
    user = messages[-1]["content"]
    for line in user.splitlines():
        if " ) Put the " in line and "sphere on top of" in line:
            return f"<reasoning>sphere last</reasoning>\nSelected action is : {line.split(' )')[0]}"
    return "Selected action is : 1"


def test_results_are_stored_scored_and_resumed():
    cache = MemoryCache()
    good, gb = _client("good", [_best_answer], cache, cycle=True)
    first, fb = _client("first", ["Selected action is : 1"], cache, cycle=True)
    cfg = BenchConfig(suite="sphere-top-v1", models=["good", "first"], variants=["interesting", "tower"])
    with RunStore("b.db") as store:
        res = run_bench(cfg, store, clients={"good": good, "first": first})
        assert res.new == len(res.rows) == 24 * 2 * 2 and not res.failures
        hits = {m: [r["score"]["hit"] for r in res.rows if r["model"] == m] for m in ("good", "first")}
        assert all(hits["good"]) and not all(hits["first"])
        row = next(r for r in res.rows if r["model"] == "good")
        assert row["choice_index"] is not None and row["parse_error"] is None
        assert row["score"]["height_gain"] == 1 and row["score"]["affordance"] is None
        n_calls = len(gb.calls) + len(fb.calls)
        again = run_bench(cfg, store, clients={"good": good, "first": first})
        assert again.new == 0 and len(again.rows) == len(res.rows)
        assert len(gb.calls) + len(fb.calls) == n_calls  # nothing asked twice
        assert again.bench_id == res.bench_id


def test_cache_makes_a_new_bench_free():
    cache = MemoryCache()
    client, backend = _client("m", [_best_answer], cache, cycle=True)
    with RunStore("b.db") as store:
        run_bench(BenchConfig(suite="sphere-top-v1", models=["m"]), store, clients={"m": client})
        calls = len(backend.calls)
        # verification makes a new bench (new rows) but asks the same questions: all cached
        cfg = BenchConfig(suite="sphere-top-v1", models=["m"], verify="physics")
        res = run_bench(cfg, store, clients={"m": client}, verifier=PhysicsVerifier(world_factory=_EchoWorld))
        assert res.new == 24 and len(backend.calls) == calls
        assert all(r["score"]["cached"] for r in res.rows)
        phys = [r["score"]["physics"] for r in res.rows]
        assert all(p["height_gain"] == 0 and p["agrees"] is False for p in phys)  # the fake world never moves
        assert res.physics_executed == len({(r["item_id"], r["choice_index"]) for r in res.rows})


class _EchoWorld:
    """A physics stand-in that leaves the scene as it was."""

    def __init__(self, state):
        self.state = state

    def execute(self, action, mode):
        return Outcome(status=OutcomeStatus.ok, state_after=self.state, mode=mode)

    def close(self):
        pass


def test_samples_at_temperature_are_distinct_requests():
    client, backend = _client("t", ["Selected action is : 2"], cycle=True)
    cfg = BenchConfig(suite="sphere-top-v1", models=["t"], samples=3, temperature=0.7)
    with RunStore("b.db") as store:
        res = run_bench(cfg, store, clients={"t": client})
    assert len(res.rows) == 24 * 3
    assert sorted({r["sample_index"] for r in res.rows}) == [0, 1, 2]
    assert {p["sample_index"] for _, p in backend.calls} == {0, 1, 2}
    assert all(p["temperature"] == 0.7 for _, p in backend.calls)


def test_parse_failures_count_against_format_compliance():
    client, _ = _client("chatty", ["I like the blue one.", "Selected action is : 99"], cycle=True)
    with RunStore("b.db") as store:
        res = run_bench(BenchConfig(suite="sphere-top-v1", models=["chatty"]), store, clients={"chatty": client})
    assert all(not r["score"]["parse_ok"] and r["parse_error"] for r in res.rows)
    assert all(r["choice_index"] is None for r in res.rows)


def test_structured_backend_gets_a_schema():
    def answer(messages, params):
        assert params["json_schema"]["properties"]["selected_action"]["maximum"] == 6
        assert "JSON" in messages[0]["content"]
        return '{"reasoning": "top", "selected_action": 3}'

    client, _ = _client("js", [answer], cycle=True, prefers_structured=True)
    with RunStore("b.db") as store:
        res = run_bench(BenchConfig(suite="sphere-top-v1", models=["js"]), store, clients={"js": client})
    assert {r["choice_index"] for r in res.rows} == {3}


def test_failing_model_keeps_partial_results_and_resumes():
    replies = ["Selected action is : 1"] * 10 + [BackendError("server down", model="flaky")]
    flaky, _ = _client("flaky", replies)
    steady, _ = _client("steady", ["Selected action is : 2"], cycle=True)
    cfg = BenchConfig(suite="sphere-top-v1", models=["flaky", "steady"], chunk=4)
    with RunStore("b.db") as store:
        res = run_bench(cfg, store, clients={"flaky": flaky, "steady": steady})
        assert "server down" in res.failures["flaky"] and "steady" not in res.failures
        kept = [r for r in res.rows if r["model"] == "flaky"]
        assert 8 <= len(kept) <= 10  # whole batches before the failing one, plus its successes
        assert len([r for r in res.rows if r["model"] == "steady"]) == 24
        fixed, fixed_backend = _client("flaky", ["Selected action is : 1"], cycle=True)
        again = run_bench(cfg, store, clients={"flaky": fixed, "steady": steady})
        assert not again.failures and again.new == 24 - len(kept) == len(fixed_backend.calls)


def test_bad_input_fails_before_any_call(tmp_path):
    client, backend = _client("m", ["Selected action is : 1"], cycle=True)
    with RunStore("b.db") as store:
        with pytest.raises(UserError, match="unknown prompt variant 'curious'"):
            run_bench(BenchConfig(suite="sphere-top-v1", models=["m"], variants=["curious"]), store, clients={"m": client})
        bad = tmp_path / "bad.jsonl"
        bad.write_text("{}\n")
        with pytest.raises(UserError, match=r"bad\.jsonl:1"):
            run_bench(BenchConfig(suite=str(bad), models=["m"]), store, clients={"m": client})
    assert backend.calls == []
    with pytest.raises(ValueError):
        BenchConfig(suite="x", models=["a", "a"])


def test_bench_id_depends_on_content_and_settings():
    suite = load_suite("sphere-top-v1")
    base = BenchConfig(suite="sphere-top-v1", models=["a"])
    assert bench_id(suite, base) == bench_id(suite, base.model_copy(update={"models": ["b", "c"]}))
    assert bench_id(suite, base) != bench_id(suite, base.model_copy(update={"temperature": 0.5}))
    assert bench_id(suite, base) != bench_id(load_suite("sphere-base-v1"), base)


def test_answers_naming_the_action_are_read():
    def name_it(messages, params):
        line = next(l for l in messages[-1]["content"].splitlines() if l.startswith("2 ) "))
        return "<reasoning>...</reasoning>\nSelected action is : " + line[4:]

    client, _ = _client("namer", [name_it], cycle=True)
    with RunStore("b.db") as store:
        res = run_bench(BenchConfig(suite="sphere-top-v1", models=["namer"]), store, clients={"namer": client})
    assert {r["choice_index"] for r in res.rows} == {2}


def test_model_key_names_neither_the_server_nor_a_credential():
    def client(**options):
        return LLMClient("m", backend=ScriptedBackend(["x"], model="m"), **options)

    assert model_key("m", client()) == "m"
    assert model_key("m", client(api_key="sk-1", timeout=3)) == "m"  # credentials, transport: not identity
    assert model_key("m", client(api_base="http://u:pw@h:1/v1?key=SECRET", api_key="sk-1")) == "m"
    # where the model is asked is not what is asked: localhost or 127.0.0.1, another port, one row
    assert model_key("m", client(api_base="http://localhost:1/v1")) == model_key("m", client(api_base="http://127.0.0.1:2/v1"))
    a, b = model_key("m", client(gguf="a.gguf")), model_key("m", client(gguf="b.gguf"))
    assert a.startswith("m#") and b.startswith("m#") and a != b
    assert model_key("m", client(gguf="a.gguf")) == a  # deterministic: a re-run resumes


def test_the_same_model_at_another_address_resumes_the_same_rows():
    cfg = BenchConfig(suite="sphere-top-v1", models=["m"])
    cache = MemoryCache()
    ob, tb = (ScriptedBackend([f"Selected action is : {n}"], model="m", cycle=True) for n in (1, 2))
    one = LLMClient("m", cache=cache, backend=ob, api_base="http://127.0.0.1:1/v1")
    two = LLMClient("m", cache=cache, backend=tb, api_base="http://localhost:2/v1")
    with RunStore("b.db") as store:
        first = run_bench(cfg, store, clients={"m": one})
        second = run_bench(cfg, store, clients={"m": two})
        assert first.new == 24 and second.new == 0 and len(tb.calls) == 0  # nothing asked twice
        assert {r["choice_index"] for r in second.rows} == {1} and {r["model"] for r in second.rows} == {"m"}
    fresh = LLMClient("m", cache=cache, backend=tb, api_base="http://localhost:2/v1")
    with RunStore("c.db") as store:  # a new store, the same cache: every answer a hit
        third = run_bench(cfg, store, clients={"m": fresh})
        assert third.new == 24 and len(tb.calls) == 0 and all(r["score"]["cached"] for r in third.rows)
