"""Selecting frozen states from recorded runs: by run, experiment, step and condition."""

import pytest

from llmscaffold.core.base.records import Decision, StepRecord
from llmscaffold.core.base.types import Choice, OutcomeStatus, UserError
from llmscaffold.core.store import RunStore
from llmscaffold.evals.experiments.frozen import freeze, parse_condition, select_states
from llmscaffold.evals.suites.catalog import load_suite
from llmscaffold.evals.suites.curated import build_suite
from llmscaffold.symbolic import EffectModel, relations, tower_height


def record_run(store, name="exp6b", policy="llm", sessions=2, steps=3, with_candidates=True):
    """A run whose sessions walk a curated item's state by its first candidates."""
    run_id = store.start_run({"name": name, "policy": policy, "model": "scripted", "variant": "tower", "seed": 0})
    model = EffectModel()
    for s in range(sessions):
        item = build_suite("tower-continue-v1")[s]
        state = item.state
        store.start_session(run_id, s, seed=s)
        for t in range(steps):
            action = item.candidates[t]
            pred = model.predict(state, action)
            decision = Decision(action=action, candidates=list(item.candidates) if with_candidates else [],
                                choice=Choice(index=t + 1) if with_candidates else None)
            store.add_step(StepRecord(
                run_id=run_id, session_index=s, step=t, state_before=state, relations_before=relations(state),
                height_before=tower_height(state), decision=decision, status=OutcomeStatus.ok,
                state_after=pred.state_after, relations_after=relations(pred.state_after),
                height_after=pred.heights, fell=pred.fell, mode="symbolic",
            ))
            state = pred.state_after
        store.finish_session(run_id, s)
    return run_id


def test_select_by_run_keeps_history_and_candidates():
    with RunStore("r.db") as store:
        run_id = record_run(store)
        items = select_states(store, run_id=run_id)
    assert len(items) == 6
    by_id = {i.id: i for i in items}
    third = by_id[f"{run_id}/s1/t2"]
    source = build_suite("tower-continue-v1")[1]
    assert third.history == source.candidates[:2]  # the two actions executed before step 2
    assert third.candidates == source.candidates
    assert third.meta["recorded_choice"] == 3 and third.meta["policy"] == "llm"
    assert by_id[f"{run_id}/s0/t0"].state == build_suite("tower-continue-v1")[0].state
    assert by_id[f"{run_id}/s0/t0"].history == ()


def test_select_by_experiment_step_and_condition():
    with RunStore("r.db") as store:
        record_run(store, name="exp6b")
        record_run(store, name="exp6b")
        record_run(store, name="exp3")
        assert len(select_states(store, experiment="exp6b")) == 12
        assert {i.meta["step"] for i in select_states(store, experiment="exp6b", step=[1, 2])} == {1, 2}
        tall = select_states(store, experiment="exp6b", condition="height>=3")
        assert tall and all(tower_height(i.state) >= 3 for i in tall)
        assert len(select_states(store, experiment="exp6b", condition="policy=llm,variant=tower", limit=5)) == 5
        with pytest.raises(UserError, match="no recorded step matches"):
            select_states(store, experiment="exp6b", condition="policy=random")
        with pytest.raises(UserError, match="no runs of experiment 'exp9'.*exp3"):
            select_states(store, experiment="exp9")
        with pytest.raises(UserError, match="a run"):
            select_states(store)


def test_steps_without_candidates_are_skipped():
    with RunStore("r.db") as store:
        run_id = record_run(store, policy="random", with_candidates=False)
        with pytest.raises(UserError, match="llm policy"):
            select_states(store, run_id=run_id)


def test_freeze_writes_a_loadable_suite(tmp_path):
    with RunStore("r.db") as store:
        run_id = record_run(store)
        path, n = freeze(store, tmp_path / "frozen.jsonl", run_id=run_id, step=0)
    suite = load_suite(path)
    assert n == len(suite) == 2 and suite.name == "frozen"


def test_condition_parsing():
    assert len(parse_condition("policy=llm, height>=2,sphere,fell")) == 4
    assert parse_condition(None) == []
    with pytest.raises(UserError, match="cannot read condition clause 'tall'"):
        parse_condition("tall")


@pytest.mark.parametrize("bad", ["height>=x", "height=>2", "height>=2.5", "heights=2", "height"])
def test_malformed_height_clause_is_refused(bad):
    with pytest.raises(UserError, match="height clause is height>=N"):
        parse_condition(bad)


@pytest.mark.parametrize("bad, key", [("polcy=llm", "polcy"), ("objects=x", "objects"), ("=llm", "")])
def test_unknown_config_key_is_refused_with_the_known_keys(bad, key):
    with pytest.raises(UserError, match=f"unknown run config key '{key}'.*policy, model, variant"):
        parse_condition(bad)


def test_config_clause_needs_a_value_and_compares_numbers_as_numbers():
    with pytest.raises(UserError, match="give a value after '='"):
        parse_condition("policy=")
    (pred,) = parse_condition("temperature=0")
    assert pred(None, {"temperature": 0.0}) and not pred(None, {"temperature": 0.7})
    (pred,) = parse_condition("seed=abc")
    assert not pred(None, {"seed": 0})
    (pred,) = parse_condition(" model = local/smollm2 ")
    assert pred(None, {"model": "local/smollm2"}) and not pred(None, {"model": "gpt-4o"})


@pytest.mark.parametrize("limit", [0, -1])
def test_limit_below_one_is_refused(limit):
    with RunStore("r.db") as store:
        run_id = record_run(store)
        with pytest.raises(UserError, match=f"--limit must be at least 1.*got {limit}"):
            select_states(store, run_id=run_id, limit=limit)
        assert [len(select_states(store, run_id=run_id, limit=n)) for n in (1, 2, 6, 7)] == [1, 2, 6, 6]
