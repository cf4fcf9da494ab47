"""The tallest possible tower, the oracle's plans and exact reach statistics."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from llmscaffold.core.base.types import Action, UserError, make_objects
from llmscaffold.symbolic import (
    EffectModel, SceneGraph, oracle_plan, plan_states, reach_probability, tallest_possible,
)
from llmscaffold.symbolic import search

from symbolic_helpers import Z1, level, scene, spread

MODEL = EffectModel()


def all_actions(n, positions):
    return [Action(source=s, target=t, position=p) for p in positions for s in range(n) for t in range(n) if s != t]


def bfs_depth(state, positions, goal, limit):
    """Shortest number of actions to a tower of `goal`, by brute force over predicted states."""
    def key(st):
        return tuple(round(c, 4) for pose in st.poses for c in pose.position)

    frontier = [state]
    seen = {key(state)}
    for depth in range(1, limit + 1):
        nxt = []
        for s in frontier:
            for a in all_actions(len(s.objects), positions):
                p = MODEL.predict(s, a)
                if p.tower_height >= goal:
                    return depth
                k = key(p.state_after)
                if k not in seen:
                    seen.add(k)
                    nxt.append(p.state_after)
        frontier = nxt
    return None


def test_tallest_possible_counts_cubes_and_one_sphere():
    assert tallest_possible(make_objects(["cube"] * 5)) == 5
    assert tallest_possible(make_objects(["cube"] * 4 + ["sphere"])) == 5
    assert tallest_possible(make_objects(["cube"] * 3 + ["sphere"] * 2)) == 4
    assert tallest_possible(make_objects(["sphere"] * 2)) == 1


@pytest.mark.parametrize("case", ["spread", "sphere_on_cube", "wrong_tower"])
def test_oracle_plans_are_shortest(case):
    if case == "spread":
        s = spread(["cube", "cube", "sphere"])
    elif case == "sphere_on_cube":
        s = scene(["cube", "sphere", "cube"], [(0.7, 0.0, Z1), (0.7, 0.0, level(2)), (0.95, 0.3, Z1)])
    else:  # a sphere between two cubes cannot be: a sphere crowns a two-cube tower, one cube aside
        s = scene(["cube", "cube", "sphere", "cube"],
                  [(0.7, 0.0, Z1), (0.7, 0.0, level(2)), (0.7, 0.0, level(3)), (0.95, 0.3, Z1)])
    goal = tallest_possible(s.objects)
    plan = oracle_plan(s, ("top", "next"))
    states = plan_states(s, plan)
    assert SceneGraph.from_state(states[-1]).tower_height() == goal
    assert len(plan) == bfs_depth(s, ("top", "next"), goal, limit=len(plan))


def test_oracle_on_the_goal_is_empty_and_bad_positions_fail():
    s = scene(["cube", "cube"], [(0.7, 0.0, Z1), (0.7, 0.0, level(2))])
    assert oracle_plan(s) == []
    with pytest.raises(UserError, match="unknown position"):
        oracle_plan(spread(["cube", "cube"]), ("above",))


def test_oracle_sphere_goes_last():
    s = spread(["sphere", "cube", "cube", "cube"])
    plan = oracle_plan(s)
    assert len(plan) == 3
    assert plan[-1].source == 0  # the sphere crowns the tower


def uniform(n, weights):
    acts = all_actions(n, tuple(weights))
    total = sum(weights[a.position] for a in acts)
    return {a: weights[a.position] / total for a in acts}


def test_reach_two_cubes_by_hand():
    # top with 2/3 stacks at once; next (1/3) leaves two lone cubes: P(t) = 1 - (1/3)^t
    probs = uniform(2, {"top": 2 / 3, "next": 1 / 3})
    got = reach_probability(spread(["cube", "cube"]), probs, 3)
    assert got == pytest.approx([2 / 3, 8 / 9, 26 / 27], abs=1e-12)


def test_reach_cube_and_sphere_by_hand():
    # the cube put on the sphere falls beside it; the sphere put on the cube stands: 1 - 2^-t
    probs = uniform(2, {"top": 1.0})
    got = reach_probability(spread(["cube", "sphere"]), probs, 3)
    assert got == pytest.approx([0.5, 0.75, 0.875], abs=1e-12)


def test_reach_already_there_and_zero_steps():
    s = scene(["cube", "cube"], [(0.7, 0.0, Z1), (0.7, 0.0, level(2))])
    assert reach_probability(s, uniform(2, {"top": 1.0}), 2) == [1.0, 1.0]
    assert reach_probability(spread(["cube", "cube"]), uniform(2, {"top": 1.0}), 0) == []


def test_reach_matches_monte_carlo_of_the_effect_model():
    s = spread(["cube", "cube", "sphere"])
    probs = uniform(3, {"top": 0.5, "next": 0.25, "front": 0.25})
    steps = 4
    exact = reach_probability(s, probs, steps)
    rng = np.random.default_rng(0)
    acts, weights = list(probs), np.array(list(probs.values()))
    runs = 1500
    hits = np.zeros(steps)
    for _ in range(runs):
        cur = s
        for t in range(steps):
            p = MODEL.predict(cur, acts[rng.choice(len(acts), p=weights)])
            cur = p.state_after
            if p.tower_height >= 3:
                hits[t:] += 1
                break
    mc = hits / runs
    sigma = np.sqrt(np.maximum(np.array(exact) * (1 - np.array(exact)), 1e-4) / runs)
    assert np.all(np.abs(mc - exact) < 4 * sigma + 1e-9), (mc, exact)
    assert exact[0] == 0.0 and all(a <= b for a, b in zip(exact, exact[1:]))


def test_lumping_identical_cubes_changes_nothing(monkeypatch):
    s = spread(["cube", "cube", "cube"])
    probs = uniform(3, {"top": 2 / 3, "next": 1 / 3})
    lumped = reach_probability(s, probs, 4)
    monkeypatch.setattr(search, "_symmetric", lambda *a: False)
    plain = reach_probability(s, probs, 4)
    assert lumped == pytest.approx(plain, abs=1e-12)


def test_reach_lower_target_and_bad_input():
    s = spread(["cube", "cube", "cube"])
    probs = uniform(3, {"top": 1.0})
    assert reach_probability(s, probs, 1, target_height=2) == pytest.approx([1.0])
    with pytest.raises(UserError, match="sum to 1"):
        reach_probability(s, {a: 0.1 for a in probs}, 2)
    with pytest.raises(UserError, match="steps"):
        reach_probability(s, probs, -1)
    with pytest.raises(UserError, match="target height"):
        reach_probability(s, probs, 2, target_height=7)
    with pytest.raises(UserError, match="out of range"):
        reach_probability(s, {Action(source=0, target=5, position="top"): 1.0}, 2)


def test_asymmetric_probabilities_are_not_lumped():
    s = spread(["cube", "cube", "cube"])
    acts = all_actions(3, ("top",))
    probs = {a: (0.5 if (a.source, a.target) == (0, 1) else 0.1) for a in acts}
    got = reach_probability(s, probs, 2, target_height=3)
    # height 3 needs two stacking moves onto one column; check step 2 by enumeration
    expect = 0.0
    for a, b in itertools.product(acts, acts):
        p1 = MODEL.predict(s, a)
        p2 = MODEL.predict(p1.state_after, b)
        if p2.tower_height >= 3:
            expect += probs[a] * probs[b]
    assert got == pytest.approx([0.0, expect], abs=1e-12)


def test_reach_accepts_the_core_sampler():
    from llmscaffold.core.candidates import ActionSampler

    sampler = ActionSampler(positions=("top", "next"), weights={"top": 2.0, "next": 1.0})
    s = spread(["cube", "cube"])
    assert reach_probability(s, sampler, 2) == pytest.approx(reach_probability(s, sampler.probabilities(2), 2))
    assert reach_probability(s, sampler, 2) == pytest.approx([2 / 3, 8 / 9])
