"""Reach curves of the random baseline: exact where the column chain applies, labelled Monte Carlo elsewhere."""

from __future__ import annotations

import pytest

from llmscaffold.core.base.types import TABLE_TOP_Z, Pose, SceneState, make_objects
from llmscaffold.core.candidates import ActionSampler
from llmscaffold.evals.experiments.reach_curves import monte_carlo_curve, reach_curve

Z1 = TABLE_TOP_Z + 0.025
XY = [(0.55, -0.40), (0.90, -0.10), (0.62, 0.22), (0.95, 0.42), (0.70, -0.05)]
SAMPLER = ActionSampler(("top", "next"))


def spread(shapes):
    return SceneState(objects=make_objects(shapes),
                      poses=tuple(Pose(position=(x, y, Z1)) for x, y in XY[: len(shapes)]))


def test_monte_carlo_of_the_real_draw_agrees_with_the_exact_curve_within_its_se():
    state = spread(["cube"] * 4)
    exact = reach_curve([state], SAMPLER, 8)
    assert exact.method == "exact" and exact.se == [0.0] * 8 and exact.label() == "exact"
    mc, se = monte_carlo_curve([state], SAMPLER, 8, sessions=2000, seed=3)
    for t in range(8):  # every step within 4 standard errors (and the SE is not zero where it matters)
        assert abs(mc[t] - exact.values[t]) <= 4 * max(se[t], 1e-9), (t, mc, exact.values)
    assert exact.values[-1] > 0.15 and se[-1] > 0.005
    # the check has power: a sampler drawing top less often is several SEs away
    even = reach_curve([state], ActionSampler(("top", "next"), {"top": 1.0, "next": 1.0}), 8)
    assert abs(mc[-1] - even.values[-1]) > 4 * se[-1]


def test_a_sphere_gets_a_monte_carlo_estimate_named_as_such():
    state = spread(["cube", "cube", "cube", "sphere"])
    curve = reach_curve([state], ActionSampler(("top", "next", "front")), 4, mc_sessions=300)
    assert curve.method == "monte carlo" and curve.sessions == 300
    assert curve.label() == "Monte Carlo (300 sessions)" and "identical cubes" in curve.why
    assert all(s >= 0 for s in curve.se) and curve.values == sorted(curve.values)
    again = reach_curve([state], ActionSampler(("top", "next", "front")), 4, mc_sessions=300)
    assert again.values == curve.values  # seeded: the same estimate every time


def test_curves_are_shared_between_scenes_and_runs():
    state = spread(["cube"] * 5)
    first = reach_curve([state, state], SAMPLER, 6)
    assert first.method == "exact" and first.scenes == 2 and first.distinct == 1
    second = reach_curve([state], SAMPLER, 6)
    assert second.values == first.values and second.seconds < first.seconds
    assert 0.0 < first.values[-1] < 0.1  # 5 cubes: the random policy rarely stacks them all in 6 steps
