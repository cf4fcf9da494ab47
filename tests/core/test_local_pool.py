"""The local pool: the driver is the store's one writer; a killed worker loses and repeats nothing."""

from __future__ import annotations

import os
import signal

import pytest

from llmscaffold.core.base.types import UserError
from llmscaffold.core.config import ExperimentConfig
from llmscaffold.core.runtime.experiment import run_experiment
from llmscaffold.core.runtime.policies import make_policy
from llmscaffold.core.runtime.stepping import session_seed, step_seed
from llmscaffold.core.store import RunStore
from record_helpers import strip_timings

CFG = ExperimentConfig(objects="4 cubes", policy="random", mode="symbolic", sessions=4, steps=4, seed=3)




def _records(store, run_id):
    """Every field of every step but ids and timings."""
    return [strip_timings(r.model_dump(mode="json")) for r in store.steps(run_id)]


class _KillsItsWorker:
    """Random actions; at one (session seed, step), SIGKILLs its own process while the marker exists."""

    def __init__(self, config, marker, at, driver):
        self.inner = make_policy("random", positions=config.positions, weights=config.weights())
        self.marker, self.at, self.driver = marker, at, driver

    def choose(self, obs):
        if (obs.seed, obs.step) == self.at and os.path.exists(self.marker) and os.getpid() != self.driver:
            os.remove(self.marker)  # once: the retried session goes through
            os.kill(os.getpid(), signal.SIGKILL)
        return self.inner.choose(obs)


def test_only_the_driver_writes_the_store(monkeypatch, tmp_path):
    writers = tmp_path / "writers"
    for name in ("add_step", "start_session", "finish_session", "set_run_status"):
        real = getattr(RunStore, name)

        def spy(self, *a, _real=real, **kw):
            with open(writers, "a") as fh:  # forked workers inherit the spy: any write of theirs shows
                fh.write(f"{os.getpid()}\n")
            return _real(self, *a, **kw)

        monkeypatch.setattr(RunStore, name, spy)
    with RunStore("p.db") as store:
        run_id = run_experiment(CFG, store, workers=2, progress=False)
        assert store.run(run_id).status == "done" and store.run(run_id).n_steps == 16
        pooled = _records(store, run_id)
    assert set(writers.read_text().split()) == {str(os.getpid())}
    with RunStore("one.db") as store:
        assert _records(store, run_experiment(CFG, store, progress=False)) == pooled


def test_a_worker_killed_mid_session_is_replaced_and_the_records_are_unchanged():
    marker = os.path.abspath("kill-once")
    open(marker, "w").close()
    at = (step_seed(session_seed(CFG.seed, 1), 2), 2)  # session 1, after its first two steps
    driver = os.getpid()
    with RunStore("k.db") as store:
        run_id = run_experiment(CFG, store, workers=2, progress=False,
                                policy_factory=lambda c, s: _KillsItsWorker(c, marker, at, driver))
        killed = _records(store, run_id)
        assert [(s.status, s.n_steps) for s in store.sessions(run_id)] == [("done", 4)] * 4
    assert not os.path.exists(marker)  # the worker really died there
    with RunStore("one.db") as store:
        assert _records(store, run_experiment(CFG, store, progress=False)) == killed


def test_a_worker_that_always_dies_fails_the_session_with_one_line():
    class Dies:
        def choose(self, obs):
            os.kill(os.getpid(), signal.SIGKILL)

    driver = os.getpid()
    factory = (lambda c, s: Dies() if os.getpid() != driver else make_policy("random"))
    with RunStore("d.db") as store:
        with pytest.raises(UserError, match="session [01] failed at step 0: its worker process died 4 times"):
            run_experiment(CFG.model_copy(update={"sessions": 2}), store, workers=2, progress=False,
                           policy_factory=factory)
        (run,) = store.runs()
        assert run.status == "failed"
