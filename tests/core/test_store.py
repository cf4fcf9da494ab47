"""The run store: runs with provenance, steps committed and streamed, model calls, bench results."""

import sqlite3
import tracemalloc
import types

import pytest

from llmscaffold.core.base.records import Decision, ModelCall, StepRecord
from llmscaffold.core.base.types import Action, OutcomeStatus, Pose, SceneState, UserError, make_objects
from llmscaffold.core.config import ExperimentConfig
from llmscaffold.core.store import RunStore, config_hash


def _state(shift: float = 0.0) -> SceneState:
    objs = make_objects(["cube", "cube", "sphere"])
    poses = tuple(Pose(position=(0.6 + 0.2 * i + shift, 0.0, 0.425)) for i in range(3))
    return SceneState(objects=objs, poses=poses)


def _record(run_id: str, session: int, step: int, height: int = 1, calls=()) -> StepRecord:
    return StepRecord(
        run_id=run_id, session_index=session, step=step, state_before=_state(step * 0.001),
        relations_before=[], height_before=1,
        decision=Decision(action=Action(source=1, target=0, position="top"), calls=list(calls),
                          raw_response="Selected action is : 1"),
        status=OutcomeStatus.ok, state_after=_state(step * 0.001 + 0.0005), relations_after=[],
        height_after=height, mode="symbolic",
    )


def test_start_run_records_config_seed_versions_and_git_revision():
    cfg = ExperimentConfig(name="exp1", seed=7, policy="random")
    with RunStore("s.db") as store:
        run_id = store.start_run(cfg)
        info = store.run(run_id)
    assert info.name == "exp1" and info.seed == 7 and info.status == "running"
    assert info.experiment_config() == cfg
    for pkg in ("python", "pybullet", "litellm", "numpy", "pydantic"):
        assert pkg in info.versions
    assert info.versions["pydantic"] and info.versions["numpy"]
    assert info.created.endswith("+00:00")
    # this repo is a git checkout: the revision is 40 hex digits (maybe +dirty)
    assert info.git_rev is None or len(info.git_rev.split("+")[0]) == 40


def test_config_identity_ignores_workers_only():
    a = ExperimentConfig(policy="random").model_dump(mode="json")
    b = ExperimentConfig(policy="random", workers=4).model_dump(mode="json")
    c = ExperimentConfig(policy="random", seed=1).model_dump(mode="json")
    assert config_hash(a) == config_hash(b) != config_hash(c)


def test_steps_roundtrip_in_order_with_model_calls():
    store = RunStore("s.db")
    run_id = store.start_run({"name": "t", "seed": 0})
    for s in (1, 0):
        store.start_session(run_id, s, seed=100 + s)
        for i in range(3):
            calls = [ModelCall(model="scripted", prompt_tokens=10 + i, completion_tokens=2, cost_usd=0.001)]
            store.add_step(_record(run_id, s, i, height=i + 1, calls=calls))
        store.finish_session(run_id, s)
    it = store.steps(run_id)
    assert isinstance(it, types.GeneratorType)
    got = [(r.session_index, r.step, r.height_after) for r in it]
    assert got == [(0, 0, 1), (0, 1, 2), (0, 2, 3), (1, 0, 1), (1, 1, 2), (1, 2, 3)]
    assert [r.step for r in store.steps(run_id, session_index=1)] == [0, 1, 2]
    assert store.last_step(run_id, 1).step == 2 and store.last_step(run_id, 5) is None
    first = next(store.steps(run_id))
    assert first == _record(run_id, 0, 0, 1, [ModelCall(model="scripted", prompt_tokens=10,
                                                        completion_tokens=2, cost_usd=0.001)])
    calls = list(store.model_calls(run_id))
    assert len(calls) == 6 and calls[0][2].prompt_tokens == 10
    sessions = store.sessions(run_id)
    assert [(s.session_index, s.seed, s.status, s.n_steps) for s in sessions] == [(0, 100, "done", 3), (1, 101, "done", 3)]
    info = store.run(run_id)
    assert (info.n_sessions, info.sessions_done, info.n_steps) == (2, 2, 6)


def test_each_step_is_committed_at_once():
    store = RunStore("s.db")
    run_id = store.start_run({"name": "t", "seed": 0})
    store.start_session(run_id, 0, seed=1)
    store.add_step(_record(run_id, 0, 0))
    # another connection (another process, a crash later) sees the step already
    with sqlite3.connect("s.db") as other:
        assert other.execute("SELECT COUNT(*) FROM steps").fetchone()[0] == 1


def test_a_step_cannot_be_written_twice():
    store = RunStore("s.db")
    run_id = store.start_run({"name": "t", "seed": 0})
    store.start_session(run_id, 0, seed=1)
    store.add_step(_record(run_id, 0, 0))
    with pytest.raises(sqlite3.IntegrityError):
        store.add_step(_record(run_id, 0, 0, calls=[ModelCall(model="m")]))
    assert len(list(store.steps(run_id))) == 1 and list(store.model_calls(run_id)) == []


def test_steps_need_a_session():
    store = RunStore("s.db")
    run_id = store.start_run({"name": "t", "seed": 0})
    with pytest.raises(sqlite3.IntegrityError):
        store.add_step(_record(run_id, 0, 0))


def test_session_failure_is_recorded_and_restart_clears_it():
    store = RunStore("s.db")
    run_id = store.start_run({"name": "t", "seed": 0})
    store.start_session(run_id, 0, seed=1)
    store.finish_session(run_id, 0, "failed", "backend down")
    assert store.sessions(run_id)[0].error == "backend down"
    store.start_session(run_id, 0, seed=1)
    s = store.sessions(run_id)[0]
    assert (s.status, s.error) == ("running", None)


def test_runs_latest_and_unknown():
    store = RunStore("s.db")
    cfg = ExperimentConfig(policy="random")
    a = store.start_run(cfg)
    b = store.start_run(cfg)
    store.start_run(ExperimentConfig(policy="random", seed=3))
    assert [r.run_id for r in store.runs()][:2] == [a, b]
    assert store.latest_run(cfg).run_id == b
    assert store.latest_run(ExperimentConfig(policy="oracle")) is None
    store.set_run_status(a, "done")
    assert store.run(a).status == "done" and store.run(a).finished
    with pytest.raises(UserError, match="no run 'nope'"):
        store.run("nope")


def test_steps_stream_in_constant_memory():
    store = RunStore("s.db")
    run_id = store.start_run({"name": "t", "seed": 0})
    n = 0
    for s in range(40):
        store.start_session(run_id, s, seed=s)
        for i in range(10):
            store.add_step(_record(run_id, s, i))
            n += 1
    size = store.execute("SELECT SUM(LENGTH(record)) FROM steps").fetchone()[0]
    tracemalloc.start()
    count = sum(1 for _ in store.steps(run_id))
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert count == n
    # a list of all records would hold several times the JSON size; a stream holds a batch
    assert peak < size / 2, (peak, size)


def test_bench_results_are_unique_per_key():
    store = RunStore("s.db")
    key = dict(bench_id="sphere-top-v1", suite="affordance", item_id="i1", model="m", variant="tower")
    assert store.add_bench_result(**key, raw_response="1", choice_index=1, score={"correct": True})
    assert not store.add_bench_result(**key, raw_response="2", choice_index=2, score={"correct": False})
    assert store.add_bench_result(**key, sample_index=1, parse_error="no number", score={})
    rows = store.bench_results("sphere-top-v1")
    assert [(r["sample_index"], r["choice_index"], r["score"]) for r in rows] == [(0, 1, {"correct": True}), (1, None, {})]
    assert store.bench_results(suite="other") == []


def test_response_cache_lives_in_the_same_file():
    from llmscaffold.backends import Completion

    store = RunStore("s.db")
    cache = store.response_cache()
    msgs = [{"role": "user", "content": "hi"}]
    cache.put("m", msgs, {"temperature": 0}, 0, Completion(text="Selected action is : 2", model="m"))
    cache.close()
    with sqlite3.connect("s.db") as other:  # the same file as the run store
        assert other.execute("SELECT COUNT(*) FROM llm_responses").fetchone()[0] == 1
    hit = RunStore("s.db").response_cache().get("m", msgs, {"temperature": 0}, 0)
    assert hit is not None and hit.cached and hit.text == "Selected action is : 2"


def _bench_row(item: str, k: int = 0, **over):
    row = dict(bench_id="b1", suite="s", item_id=item, model="m", variant="tower", sample_index=k,
               raw_response=f"answer {item}", choice_index=1, parse_error=None, score={"hit": True, "z": [1]})
    return {**row, **over}


def test_add_bench_results_matches_the_per_row_path():
    one, many = RunStore("one.db"), RunStore("many.db")
    rows = [_bench_row("i1"), _bench_row("i1", 1, choice_index=None, parse_error="no number", score={}),
            _bench_row("i2", raw_response=None), _bench_row("i1", raw_response="dup")]  # last repeats the first key
    flags_one = [one.add_bench_result(**r) for r in rows]
    flags_many = many.add_bench_results(rows)
    assert flags_one == flags_many == [True, True, True, False]

    def strip(rs):
        return [{k: v for k, v in r.items() if k != "created"} for r in rs]

    assert strip(one.bench_results("b1")) == strip(many.bench_results("b1"))
    assert many.bench_results("b1")[0]["raw_response"] == "answer i1"  # the repeat wrote nothing
    assert many.bench_keys("b1") == {("i1", "m", "tower", 0), ("i1", "m", "tower", 1), ("i2", "m", "tower", 0)}
    assert many.bench_keys("other") == set() and many.add_bench_results([]) == []


def test_add_bench_results_resumes_and_is_one_transaction():
    store = RunStore("s.db")
    store.add_bench_results([_bench_row(f"i{i}") for i in range(0, 10, 2)])
    log: list[str] = []
    store._conn.set_trace_callback(log.append)
    flags = store.add_bench_results([_bench_row(f"i{i}") for i in range(10)])
    assert flags == [i % 2 == 1 for i in range(10)]  # stored rows are skipped, new ones written
    assert [s for s in log if s.split()[0] in ("BEGIN", "COMMIT")] == ["BEGIN IMMEDIATE", "COMMIT"]
    assert len(store.bench_results("b1")) == 10


def test_bad_bench_rows_are_clear_and_write_nothing():
    store = RunStore("s.db")
    bad = {k: v for k, v in _bench_row("i2", colour="red").items() if k != "variant"}
    with pytest.raises(UserError, match=r"row 1: unknown field\(s\) colour; missing variant"):
        store.add_bench_results([_bench_row("i1"), bad])
    with pytest.raises(UserError, match="row 0: expected a dict"):
        store.add_bench_results(["i1"])
    assert store.bench_results() == []


def test_a_run_id_never_starts_with_a_dash():
    with RunStore("s.db") as store:
        assert not store.start_run({"name": "", "seed": 0}).startswith("-")
        assert not store.start_run({"name": "--x", "seed": 0}).startswith("-")
