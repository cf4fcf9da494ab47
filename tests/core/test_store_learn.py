"""Learn results in the run store: migration 006, keyed by run, test-set hash, N, seed and learner."""

import sqlite3

import pytest

from llmscaffold.core.base.types import UserError
from llmscaffold.core.config import make_config
from llmscaffold.core.store import MIGRATIONS, RunStore


def _row(run_id, n=50, seed=0, value=0.5, test_hash="abc"):
    return dict(run_id=run_id, test_hash=test_hash, n=n, seed=seed, learner="effect-gbt-v2", test_rows=90,
                test_source="generated: seed 0", scores={"learner": {"all": value}})


def test_an_empty_store_gets_the_table_and_results_round_trip_replacing_a_repeated_key():
    assert MIGRATIONS[-1][0] == "006_learn_results"
    store = RunStore("s.db")
    a = store.start_run(make_config(objects="4 cubes", policy="random", mode="symbolic"))
    b = store.start_run(make_config(objects="4 cubes", policy="oracle", mode="symbolic"))
    assert store.add_learn_results([_row(a), _row(a, n=100), _row(b, value=0.9), _row(b, test_hash="other")]) == 4
    assert store.add_learn_results([_row(a, value=0.7)]) == 1  # the same key again: replaced, not doubled
    mine = store.learn_results(run_ids=[a])
    assert [(r["n"], r["scores"]["learner"]["all"]) for r in mine] == [(50, 0.7), (100, 0.5)]
    assert len(store.learn_results(test_hash="abc")) == 3 and len(store.learn_results()) == 4
    assert store.learn_results(run_ids=[]) == []
    store.close()
    with sqlite3.connect("s.db") as conn:  # a run's results go with it
        conn.execute("PRAGMA foreign_keys = ON")
        conn.execute("DELETE FROM runs WHERE run_id = ?", (b,))
    conn.close()
    assert {r["run_id"] for r in RunStore("s.db").learn_results()} == {a}


def test_a_result_without_its_key_fields_is_refused_and_nothing_is_written():
    store = RunStore("s.db")
    a = store.start_run(make_config(objects="4 cubes", policy="random", mode="symbolic"))
    bad = _row(a)
    del bad["test_hash"]
    with pytest.raises(UserError, match="give exactly the fields run_id, test_hash"):
        store.add_learn_results([_row(a, n=10), bad])
    assert store.learn_results() == []
