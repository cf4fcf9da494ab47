"""The session runner: seeds, records, workers, resume after failures and interruptions."""

import os
import sqlite3

import pytest

from llmscaffold.core.base.records import Decision
from llmscaffold.core.base.types import OutcomeStatus, UserError
from llmscaffold.core.config import ExperimentConfig
from llmscaffold.core.runtime.experiment import run_experiment
from llmscaffold.core.runtime.policies import make_policy
from llmscaffold.core.runtime.stepping import session_seed, step_seed
from llmscaffold.core.store import RunStore, run_summary
from llmscaffold.symbolic import relations, tower_height

CFG = ExperimentConfig(objects="4 cubes", policy="random", mode="symbolic", sessions=3, steps=5, seed=11)


def _trace(store, run_id):
    """What must not depend on workers or resuming: states, actions, outcomes per step."""
    return [
        (r.session_index, r.step, r.state_before.state_id, r.decision.action, r.status, r.state_after.state_id,
         r.height_after)
        for r in store.steps(run_id)
    ]


def _full_trace(store, run_id):
    """The trace with the relations before and after each step."""
    return [(*t, tuple(r.relations_before), tuple(r.relations_after))
            for t, r in zip(_trace(store, run_id), store.steps(run_id))]


class FlakyPolicy:
    """Random actions, but raises at (session seed, step) while the marker file exists."""

    name = "flaky"

    def __init__(self, config, marker, fail_at, exc):
        self.inner = make_policy("random", positions=config.positions, weights=config.weights())
        self.marker, self.fail_at, self.exc = marker, fail_at, exc

    def choose(self, obs):
        if os.path.exists(self.marker) and (obs.seed, obs.step) == self.fail_at:
            raise self.exc("the backend is down (injected)")
        return self.inner.choose(obs)


def _flaky_factory(exc, session=1, step=3):
    fail_at = (step_seed(session_seed(CFG.seed, session), step), step)
    return lambda config, store: FlakyPolicy(config, os.path.abspath("marker"), fail_at, exc)


def test_seeds_are_deterministic_and_distinct():
    seeds = [session_seed(0, i) for i in range(100)]
    assert seeds == [session_seed(0, i) for i in range(100)] and len(set(seeds)) == 100
    assert session_seed(1, 0) != session_seed(0, 0)
    assert step_seed(5, 0) != step_seed(5, 1) and step_seed(5, 1) == step_seed(5, 1)


def test_run_records_every_step_consistently():
    store = RunStore("r.db")
    run_id = run_experiment(CFG, store, progress=False)
    recs = list(store.steps(run_id))
    assert len(recs) == CFG.sessions * CFG.steps
    assert store.run(run_id).status == "done"
    assert [s.seed for s in store.sessions(run_id)] == [session_seed(CFG.seed, i) for i in range(3)]
    for prev, rec in zip(recs, recs[1:]):
        if rec.session_index == prev.session_index:
            assert rec.step == prev.step + 1 and rec.state_before == prev.state_after
    for rec in recs:
        assert rec.height_after == tower_height(rec.state_after) and rec.relations_before == relations(rec.state_before)
        assert rec.mode == "symbolic" and rec.status == OutcomeStatus.ok and rec.decision.action is not None
    # sessions start from different scenes; the same seed gives the same scenes
    starts = [r.state_before.state_id for r in recs if r.step == 0]
    assert len(set(starts)) == 3


def test_same_seed_same_records_other_seed_differs():
    a = RunStore("a.db")
    b = RunStore("b.db")
    ra, rb = run_experiment(CFG, a, progress=False), run_experiment(CFG, b, progress=False)
    assert _trace(a, ra) == _trace(b, rb)
    rc = run_experiment(CFG.model_copy(update={"seed": 12}), b, progress=False)
    assert _trace(b, rc) != _trace(a, ra)


def test_workers_do_not_change_the_records():
    one, two = RunStore("one.db"), RunStore("two.db")
    r1 = run_experiment(CFG, one, workers=1, progress=False)
    r2 = run_experiment(CFG, two, workers=2, progress=False)
    assert _trace(one, r1) == _trace(two, r2)
    assert two.run(r2).status == "done"


def test_resume_after_a_backend_failure_continues_without_duplicates(tmp_path):
    from llmscaffold.backends import BackendError

    open("marker", "w").close()
    store = RunStore("r.db")
    factory = _flaky_factory(BackendError)
    with pytest.raises(UserError, match="session 1 failed at step 3.*backend is down.*--resume"):
        run_experiment(CFG, store, progress=False, policy_factory=factory)
    (run,) = store.runs()
    assert run.status == "failed"
    sessions = store.sessions(run.run_id)
    assert [(s.status, s.n_steps) for s in sessions] == [("done", 5), ("failed", 3)]
    assert "backend is down" in sessions[1].error

    os.remove("marker")  # the user fixes the backend
    again = run_experiment(CFG, store, resume=True, progress=False, policy_factory=factory)
    assert again == run.run_id and store.run(again).status == "done"
    clean = RunStore("clean.db")
    ref = run_experiment(CFG, clean, progress=False)
    assert _trace(store, again) == _trace(clean, ref)
    n = sqlite3.connect("r.db").execute("SELECT COUNT(*), COUNT(DISTINCT session_index || '-' || step) FROM steps").fetchone()
    assert n == (15, 15)


def test_resume_after_interrupt_by_run_id_with_workers():
    open("marker", "w").close()
    store = RunStore("r.db")
    factory = _flaky_factory(KeyboardInterrupt, session=0, step=2)
    with pytest.raises(KeyboardInterrupt):
        run_experiment(CFG, store, progress=False, policy_factory=factory)
    (run,) = store.runs()
    assert run.status == "interrupted"
    assert [(s.status, s.n_steps) for s in store.sessions(run.run_id)] == [("running", 2)]
    os.remove("marker")
    again = run_experiment(None, store, run_id=run.run_id, workers=2, progress=False, policy_factory=factory)
    assert again == run.run_id
    ref_store = RunStore("clean.db")
    assert _trace(store, again) == _trace(ref_store, run_experiment(CFG, ref_store, progress=False))


def test_resume_of_a_finished_run_does_nothing_and_no_run_starts_one():
    store = RunStore("r.db")
    first = run_experiment(CFG, store, resume=True, progress=False)  # nothing to resume: a new run
    assert store.run(first).n_steps == 15
    assert run_experiment(CFG, store, resume=True, progress=False) == first
    assert len(store.runs()) == 1 and store.run(first).n_steps == 15
    # a different config is a different run
    other = run_experiment(CFG.model_copy(update={"steps": 2}), store, resume=True, progress=False)
    assert other != first and len(store.runs()) == 2


def test_unknown_policy_writes_nothing():
    store = RunStore("r.db")
    with pytest.raises(UserError, match="unknown policy 'clever'"):
        run_experiment(CFG.model_copy(update={"policy": "clever"}), store, progress=False)
    assert store.runs() == []


def test_failing_backend_marks_the_session_failed():
    cfg = CFG.model_copy(update={"policy": "llm", "model": "failing", "policy_options": {
        "client_options": {"kind": "auth", "retries": 0}}})
    store = RunStore("r.db")
    with pytest.raises(UserError, match="session 0 failed at step 0.*credentials"):
        run_experiment(cfg, store, progress=False)
    (run,) = store.runs()
    (s,) = store.sessions(run.run_id)
    assert (run.status, s.status, s.n_steps) == ("failed", "failed", 0) and "credentials" in s.error


def test_llm_policy_records_calls_and_replays_from_the_cache():
    cfg = CFG.model_copy(update={"policy": "llm", "model": "scripted", "sessions": 2, "steps": 3, "policy_options": {
        "client_options": {"replies": ["<reasoning>stack</reasoning>\nSelected action is : 2"], "cycle": True}}})
    store = RunStore("r.db")
    first = run_experiment(cfg, store, progress=False)
    recs = list(store.steps(first))
    assert all(r.decision.action == r.decision.candidates[1] for r in recs)
    assert all(r.decision.raw_response.endswith(": 2") and r.decision.messages for r in recs)
    s1 = run_summary(store, first)
    assert s1["model_calls"] == 6 and s1["cached_calls"] == 0 and s1["prompt_tokens"] > 0
    second = run_experiment(cfg.model_copy(update={"name": "again"}), store, progress=False)
    assert run_summary(store, second)["cached_calls"] == 6
    assert [t[2:] for t in _trace(store, first)] == [t[2:] for t in _trace(store, second)]


def test_a_decision_without_action_changes_nothing():
    class Undecided:
        name = "undecided"

        def choose(self, obs):
            return Decision(action=None, parse_error="no number")

    store = RunStore("r.db")
    run_id = run_experiment(CFG.model_copy(update={"sessions": 1, "steps": 2}), store, progress=False,
                            policy_factory=lambda c, s: Undecided())
    recs = list(store.steps(run_id))
    assert [r.status for r in recs] == [OutcomeStatus.invalid] * 2
    assert all(r.state_after == r.state_before for r in recs)


def test_oracle_reaches_the_tallest_tower_and_summary_counts_it():
    cfg = CFG.model_copy(update={"policy": "oracle", "sessions": 2, "steps": 4})
    store = RunStore("r.db")
    s = run_summary(store, run_experiment(cfg, store, progress=False))
    assert s["tallest_possible"] == 4 and s["sessions_reaching_tallest"] == 2
    assert s["mean_max_height_per_step"][-1] == 4.0
    assert len(s["mean_max_height_per_step"]) == 4 and s["steps_recorded"] == 8


@pytest.mark.slow
def test_kinematic_resume_matches_an_uninterrupted_run():
    cfg = CFG.model_copy(update={"mode": "kinematic", "sessions": 2, "steps": 4})
    open("marker", "w").close()
    store = RunStore("r.db")
    fail_at = (step_seed(session_seed(cfg.seed, 1), 2), 2)
    factory = lambda c, s: FlakyPolicy(c, os.path.abspath("marker"), fail_at, UserError)  # noqa: E731
    with pytest.raises(UserError):
        run_experiment(cfg, store, progress=False, policy_factory=factory)
    os.remove("marker")
    run_id = run_experiment(cfg, store, resume=True, progress=False, policy_factory=factory)
    clean = RunStore("clean.db")
    ref = run_experiment(cfg, clean, progress=False)
    # each physics step runs from its recorded state_before with its own seed: a resumed session
    # gives the same states, relations and heights as an uninterrupted one, not just the same actions
    mine, theirs = _full_trace(store, run_id), _full_trace(clean, ref)
    assert len(mine) == 8 and mine == theirs
    assert any(t[4] == OutcomeStatus.ok and t[-1] for t in mine)  # something was stacked: a real check


@pytest.mark.slow
def test_resuming_a_physics_session_after_deleting_its_last_steps_gives_the_same_records():
    cfg = CFG.model_copy(update={"mode": "kinematic", "sessions": 2, "steps": 5})
    store = RunStore("r.db")
    run_id = run_experiment(cfg, store, progress=False)
    ref, ref_states = _full_trace(store, run_id), [r.state_after for r in store.steps(run_id)]
    store.close()
    with sqlite3.connect("r.db") as conn:  # as if session 0 had stopped after two steps
        conn.execute("DELETE FROM steps WHERE run_id = ? AND session_index = 0 AND step >= 2", (run_id,))
        conn.execute("UPDATE sessions SET status = 'running' WHERE run_id = ? AND session_index = 0", (run_id,))
        conn.execute("UPDATE runs SET status = 'interrupted' WHERE run_id = ?", (run_id,))
    conn.close()
    store = RunStore("r.db")
    assert len(list(store.steps(run_id))) == 7
    assert run_experiment(cfg, store, resume=True, progress=False) == run_id
    assert _full_trace(store, run_id) == ref
    # bit for bit, not only up to the state hash's rounding
    assert [r.state_after for r in store.steps(run_id)] == ref_states


def test_kinematic_records_do_not_depend_on_the_worker_count():
    cfg = CFG.model_copy(update={"mode": "kinematic", "sessions": 2, "steps": 3})
    one, two = RunStore("one.db"), RunStore("two.db")
    r1 = run_experiment(cfg, one, workers=1, progress=False)
    r2 = run_experiment(cfg, two, workers=2, progress=False)
    a, b = list(one.steps(r1)), list(two.steps(r2))
    assert len(a) == 6
    assert [(r.state_before, r.decision.action, r.status, r.state_after, r.relations_after) for r in a] == \
        [(r.state_before, r.decision.action, r.status, r.state_after, r.relations_after) for r in b]


_KILLER = """
import os, signal, sys
from llmscaffold.core.config import ExperimentConfig
from llmscaffold.core.runtime.experiment import run_experiment
from llmscaffold.core.runtime.policies import make_policy
from llmscaffold.core.store import RunStore

cfg = ExperimentConfig.model_validate_json(sys.argv[1])

class Killer:
    name = "killer"
    def __init__(self, config):
        self.inner = make_policy("random", positions=config.positions, weights=config.weights())
        self.calls = 0
    def choose(self, obs):
        self.calls += 1
        if self.calls == 8:  # session 1, step 2 of 5: die hard, as on a power cut or OOM kill
            os.kill(os.getpid(), signal.SIGKILL)
        return self.inner.choose(obs)

run_experiment(cfg, RunStore("k.db"), progress=False, policy_factory=lambda c, s: Killer(c))
"""


def test_resume_after_a_hard_kill_loses_and_duplicates_nothing():
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", _KILLER, CFG.model_dump_json()], capture_output=True, timeout=120)
    assert r.returncode == -9
    store = RunStore("k.db")
    (run,) = store.runs()
    assert run.status == "running" and [(s.status, s.n_steps) for s in store.sessions(run.run_id)] == [("done", 5), ("running", 2)]
    again = run_experiment(CFG, store, resume=True, progress=False)
    assert again == run.run_id
    clean = RunStore("clean.db")
    assert _trace(store, again) == _trace(clean, run_experiment(CFG, clean, progress=False))
