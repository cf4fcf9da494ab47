"""The effect-model learner and its protocol: it learns, fairly, deterministically, on disjoint data."""

from __future__ import annotations

import pytest

pytest.importorskip("sklearn")

from llmscaffold.core import RunStore, get_preset, make_config, run_experiment  # noqa: E402
from llmscaffold.core.base.types import Action, make_objects  # noqa: E402
from llmscaffold.evals.learning import (  # noqa: E402
    EffectLearner, Majority, SymbolicCeiling, generate, load_runs, score,
)
from llmscaffold.evals.learning.protocol import Options, _mcnemar, run_protocol  # noqa: E402
from llmscaffold.symbolic.learned.features import Scene, category, true_effect  # noqa: E402
from llmscaffold.symbolic.learned.model import all_right  # noqa: E402

CUBES = make_objects(["cube"] * 5)
POSITIONS = ("top", "next", "front")


@pytest.fixture(scope="module")
def store_path(tmp_path_factory):
    """exp3 in symbolic mode: a random and an oracle run of 8 sessions x 10 steps."""
    path = tmp_path_factory.mktemp("learn") / "runs.db"
    with RunStore(path) as store:
        for policy in ("random", "oracle"):
            config = make_config(get_preset("exp3").config, policy=policy, sessions=8, mode="symbolic")
            run_experiment(config, store, workers=1)
    return path


@pytest.fixture(scope="module")
def runs(store_path):
    with RunStore(store_path) as store:
        return {r.label: r for r in load_runs(store, [i.run_id for i in store.runs()])}


@pytest.fixture(scope="module")
def test_set():
    return generate(CUBES, POSITIONS, seed=3, per_cell=12, starts=12)


def test_test_set_covers_every_height_and_is_seeded(test_set):
    heights = {h for h, _ in test_set.cells}
    assert heights == {1, 2, 3, 4, 5}
    assert {c for _, c in test_set.cells} >= {"stack_on_cube", "beside", "same_stack"}
    again = generate(CUBES, POSITIONS, seed=3, per_cell=12, starts=12)
    assert [t.key for t in again.transitions] == [t.key for t in test_set.transitions]
    other = generate(CUBES, POSITIONS, seed=4, per_cell=12, starts=12)
    assert [t.key for t in other.transitions] != [t.key for t in test_set.transitions]


def test_symbolic_ceiling_is_exact_on_symbolic_labels(test_set):
    truth = [true_effect(t) for t in test_set.transitions]
    assert score(truth, SymbolicCeiling().predict(test_set.transitions))["all"] == 1.0


def test_learner_beats_majority_by_more_than_chance(runs, test_set):
    truth = [true_effect(t) for t in test_set.transitions]
    train = runs["random"].first(80, 0)
    learned = EffectLearner(seed=0).fit(train).predict(test_set.transitions)
    majority = Majority().fit(train).predict(test_set.transitions)
    a, b = all_right(truth, learned), all_right(truth, majority)
    assert a.mean() > b.mean() + 0.3
    assert _mcnemar(a, b) < 1e-6


def test_tall_states_learned_from_oracle_and_random_data(runs, test_set):
    import numpy as np

    truth = [true_effect(t) for t in test_set.transitions]
    tall = np.array([h >= 4 for h, _ in test_set.cells])
    scores = {}
    for label in ("oracle", "random"):
        train = runs[label].first(80, 0)
        scores[label] = score(truth, EffectLearner(seed=0).fit(train).predict(test_set.transitions), tall)
        nothing = score(truth, Majority().fit(train).predict(test_set.transitions), tall)
        assert scores[label]["height_after"] > nothing["height_after"] + 0.2
    # the oracle builds the tower in a few steps and then holds it with no-ops: narrow data, which
    # teaches less about tall states than random exploration's varied placements do
    assert scores["random"]["all"] > scores["oracle"]["all"] + 0.2


def test_same_seed_same_predictions(runs, test_set):
    train = runs["random"].first(60, 2)
    assert train == runs["random"].first(60, 2)
    assert train != runs["random"].first(60, 1)  # the seed draws the session order
    p1 = EffectLearner(seed=2).fit(train).predict(test_set.transitions)
    p2 = EffectLearner(seed=2).fit(train).predict(test_set.transitions)
    assert p1 == p2


def test_first_n_takes_whole_sessions_in_step_order(runs):
    run = runs["random"]
    first = run.first(25, 0)
    assert first == run.sessions[0] + run.sessions[1] + run.sessions[2][:5]


def test_categories():
    from tests.evals.steps_factory import state

    s = state(["cube", "cube", "sphere", "cube"], [[0, 1], [2], [3]])
    scene = Scene(s, (("on", 1, 0),))
    assert category(scene, Action(source=3, target=0, position="top")) == "stack_on_cube"
    assert category(scene, Action(source=3, target=2, position="top")) == "stack_on_sphere"
    assert category(scene, Action(source=2, target=3, position="top")) == "sphere_on_cube"
    assert category(scene, Action(source=0, target=1, position="top")) == "same_stack"
    assert category(scene, Action(source=0, target=1, position="next")) == "beside"


def test_protocol_is_fair_disjoint_and_deterministic(store_path):
    opts = Options(sizes=[30, 60], seeds=2, test_seed=1, per_cell=6)
    with RunStore(store_path) as store:
        first = run_protocol(store, opts)
        second = run_protocol(store, opts)
        runs = load_runs(store, [c.run_id for c in first.curves])
    train_keys = {t.key for r in runs for s in r.sessions for t in s}
    assert not train_keys & {t.key for t in first.test.transitions}
    assert [c.label for c in first.curves] == ["random", "oracle"]
    for c1, c2 in zip(first.curves, second.curves):
        assert c1.learner == c2.learner and c1.majority == c2.majority
        assert set(c1.learner) == {30, 60} and all(len(v) == 2 for v in c1.learner.values())
    assert first.ceiling["status"] == 1.0
