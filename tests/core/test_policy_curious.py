"""The curious policies: what they choose and why, that they never ask the symbolic model, and options."""

import re

import pytest

pytest.importorskip("sklearn")

from llmscaffold.core.base.records import Observation, seen_of  # noqa: E402
from llmscaffold.core.base.types import UserError  # noqa: E402
from llmscaffold.core.config import make_config  # noqa: E402
from llmscaffold.core.runtime.experiment import run_experiment
from llmscaffold.core.runtime.policies import CURIOUS_POLICIES, make_policy, policy_names  # noqa: E402
from llmscaffold.core.runtime.stepping import default_policy, policy_options  # noqa: E402
from llmscaffold.core.store import RunStore  # noqa: E402

CFG = make_config(objects="4 cubes + 1 sphere", positions=("top", "next", "front"), policy="random",
                  mode="symbolic", sessions=3, steps=10, seed=3)


def _seen(policy="random", cfg=CFG):
    store = RunStore("seen.db")
    run_id = run_experiment(cfg.model_copy(update={"policy": policy}), store, progress=False)
    records = list(store.steps(run_id))
    store.close()
    return records, [seen_of(r) for r in records]


def _obs(records, seen, k, seed=None):
    """The observation of step k as the runner builds it (everything before k seen)."""
    r = records[k]
    return Observation(state=r.state_before, step=r.step, seed=seed if seed is not None else 1000 + k,
                       seen=seen[:k])


def test_registered_with_the_candidate_options_and_their_own():
    assert set(CURIOUS_POLICIES) <= set(policy_names())
    cfg = CFG.model_copy(update={"policy": "uncertainty", "policy_options": {"refit": 5}})
    opts = policy_options(cfg)
    assert opts["k"] == cfg.candidates and opts["positions"] == cfg.positions and opts["refit"] == 5
    policy = default_policy(cfg)
    assert policy.refit == 5 and policy.learns_from_run


@pytest.mark.parametrize("name, opts, match", [
    ("novelty", {"refit": 3}, "unknown option 'refit'"),
    ("uncertainty", {"refit": 0}, "refit must be a whole number >= 1"),
    ("uncertainty", {"warmup": "ten"}, "warmup must be"),
    ("progress", {"epsilon": 1.5}, "epsilon must be a number from 0 to 1"),
    ("progress", {"window": True}, "window must be"),
])
def test_bad_options_are_one_line(name, opts, match):
    with pytest.raises(UserError, match=match):
        make_policy(name, **opts)


@pytest.mark.parametrize("name", CURIOUS_POLICIES)
def test_they_choose_from_what_was_seen_never_from_the_symbolic_model(name, monkeypatch):
    records, seen = _seen()
    import llmscaffold.symbolic as symbolic
    from llmscaffold.symbolic.effect import EffectModel

    def refuse(*_a, **_k):
        raise AssertionError("a curious policy asked the symbolic model what an action would do")

    monkeypatch.setattr(EffectModel, "predict", refuse)
    monkeypatch.setattr(symbolic, "oracle_plan", refuse)
    first, again = make_policy(name), make_policy(name)
    late = [first.choose(_obs(records, seen, k)) for k in (3, 15)]
    assert [d.action for d in late] == [again.choose(_obs(records, seen, k)).action for k in (3, 15)]
    for d in late:
        assert d.action in d.candidates and len(d.candidates) == CFG.candidates
        assert d.raw_response.startswith(f"curious:{name} chose ")


def test_novelty_prefers_a_kind_never_tried():
    from llmscaffold.core.runtime.policy_curious import transition_of
    from llmscaffold.symbolic.learned.outcomes import action_kind

    records, seen = _seen()
    tops = [s for s in seen if s.action.position == "top"]
    assert len(tops) < len(seen)  # the run tried other positions too: left out below
    tried = {action_kind(t.state, t.relations, t.action) for t in map(transition_of, tops)}
    policy = make_policy("novelty", positions=("top", "next", "front"))
    state = records[-1].state_after
    rels = [(r.kind, r.subject, r.object) for r in records[-1].relations_after]
    chosen_new = 0
    for k in range(20):
        d = policy.choose(Observation(state=state, seed=k, seen=tops))
        if any(c.position != "top" for c in d.candidates):  # a kind never tried is on offer
            assert action_kind(state, rels, d.action) not in tried and "seen 0 times" in d.raw_response
            chosen_new += 1
    assert chosen_new


def test_uncertainty_is_random_until_warmup_then_takes_the_most_uncertain_candidate():
    from llmscaffold.core.runtime.policy_curious import transition_of
    from llmscaffold.symbolic.learned.features import Transition
    from llmscaffold.symbolic.learned.model import EffectLearner

    records, seen = _seen()
    policy = make_policy("uncertainty")
    assert "random: 9 of 10" in policy.choose(_obs(records, seen, 9)).raw_response
    d = policy.choose(_obs(records, seen, 25))
    assert "learner fit on 20" in d.raw_response
    learner = EffectLearner(seed=0).fit([transition_of(s) for s in seen[:20]])
    rels = tuple(sorted((r.kind, r.subject, r.object) for r in records[25].relations_before))
    entropy = learner.entropy([Transition(records[25].state_before, rels, a, "", False, 0, frozenset())
                               for a in d.candidates])
    assert entropy.max() > entropy.min()  # the learner tells the candidates apart: a real choice
    assert entropy[d.candidates.index(d.action)] == pytest.approx(entropy.max())


def test_progress_goes_where_there_is_still_something_to_learn():
    records, seen = _seen()
    policy = make_policy("progress", epsilon=0.0)
    errors = policy.errors(seen)
    assert all(e[0] == 1 for e in errors.values())  # a group's first try is never predicted
    learned = {g for g, e in errors.items() if len(e) >= 2 * policy.window}
    assert learned  # some groups have two full windows: their progress is measured
    from llmscaffold.symbolic.learned.outcomes import shape_kind

    for k in range(10):
        obs = Observation(state=records[-1].state_after, seed=k, seen=seen)
        d = policy.choose(obs)
        rels = [(r.kind, r.subject, r.object) for r in records[-1].relations_after]
        groups = [shape_kind(obs.state, rels, a) for a in d.candidates]
        values = [policy.progress(errors.get(g, [])) for g in groups]
        assert policy.progress(errors.get(shape_kind(obs.state, rels, d.action), [])) == max(values)


def test_sessions_run_in_order_whatever_the_workers_and_each_learns_from_the_ones_before():
    cfg = CFG.model_copy(update={"policy": "novelty", "sessions": 3, "steps": 4})
    one, two = RunStore("one.db"), RunStore("two.db")
    a = list(one.steps(run_experiment(cfg, one, workers=1, progress=False)))
    b = list(two.steps(run_experiment(cfg, two, workers=2, progress=False)))
    assert [(r.state_before, r.decision.action, r.state_after) for r in a] == \
        [(r.state_before, r.decision.action, r.state_after) for r in b]
    # session 1's first step counts what session 0 showed
    assert "(0 classes seen)" in a[0].decision.raw_response
    assert int(re.search(r"\((\d+) classes seen\)", a[4].decision.raw_response).group(1)) >= 1

