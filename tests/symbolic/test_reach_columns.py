"""The exact column chain of the random policy against brute force over every action sequence."""

from __future__ import annotations

import pytest

from llmscaffold.core.candidates import ActionSampler
from llmscaffold.symbolic import EffectModel, reach_probability, tallest_possible, tower_height
from llmscaffold.symbolic.reach_columns import ColumnChain, NotColumnar
from llmscaffold.symbolic.reach_vector import chain_reach, column_reach, vector_reach

from symbolic_helpers import Z1, scene, spread

TOP_NEXT = ActionSampler(("top", "next"))  # the paper's 2 : 1
ALL = ActionSampler(("top", "next", "front"))


def brute_force(state, sampler, steps):
    """P(tallest tower by step t), t = 1..steps, summed over every sequence of the sampler's actions
    through the real EffectModel (no merging of states, no lumping of cubes)."""
    model = EffectModel()
    probs = list(sampler.probabilities(len(state.objects)).items())
    goal = tallest_possible(state.objects)
    out = [0.0] * steps

    def walk(s, depth, mass):
        for action, p in probs:
            after = model.predict(s, action)
            if after.tower_height >= goal:
                for t in range(depth, steps):
                    out[t] += mass * p
            elif depth + 1 < steps:
                walk(after.state_after, depth + 1, mass * p)

    walk(state, 0, 1.0)
    return out


# Three cubes: apart (every move a centred one); a next that lands 1.5 cm off centre on a cube
# (states off centre), and one 3 cm off that slides off; four, one that would slide onto a cube
# (the effect model drops it beside the column); a column site whose third level is out of the
# arm's reach (1.0, 0.83), and releases off the table.
APART = [(0.60, -0.30, Z1), (0.80, 0.00, Z1), (0.70, 0.30, Z1)]
NEAR = [(0.60, 0.00, Z1), (0.615, 0.16, Z1), (0.645, 0.31, Z1)]
CROWDED = [(0.60, 0.00, Z1), (0.60, 0.00, Z1 + 0.05), (0.63, 0.15, Z1), (0.545, 0.16, Z1)]
EDGE = [(1.00, 0.68, Z1), (0.70, 0.00, Z1), (0.80, 0.84, Z1)]


@pytest.mark.parametrize("xyz, sampler, steps", [
    (APART, TOP_NEXT, 4), (NEAR, TOP_NEXT, 4), (CROWDED, TOP_NEXT, 3), (EDGE, TOP_NEXT, 4), (NEAR, ALL, 3),
    (EDGE, ALL, 3),
])
def test_column_chain_equals_brute_force(xyz, sampler, steps):
    state = scene(["cube"] * len(xyz), xyz)
    chain = ColumnChain(state, sampler.position_probs())
    got = chain_reach(chain, steps)
    want = brute_force(state, sampler, steps)
    assert got == pytest.approx(want, abs=1e-12)
    # the array steps give the same curve
    assert vector_reach(ColumnChain(state, sampler.position_probs()), steps) == pytest.approx(want, abs=1e-12)
    assert 0.05 < want[-1] < 0.95  # a curve that could be wrong: neither sure nor impossible
    if xyz is NEAR:  # cubes rested off centre
        assert any(k.__class__ is tuple for k in chain.succ)
    if xyz is CROWDED:  # the effect model was asked where a cube fell beside a column
        assert chain.fallbacks > 0
    if xyz is APART:
        assert chain.fallbacks == 0


def test_column_chain_equals_the_symbolic_search_on_four_cubes():
    state = spread(["cube"] * 4)
    want = reach_probability(state, TOP_NEXT, 5)
    assert column_reach(state, TOP_NEXT.position_probs(), 5) == pytest.approx(want, abs=1e-12)
    assert vector_reach(ColumnChain(state, TOP_NEXT.position_probs()), 5) == pytest.approx(want, abs=1e-12)
    assert want[-1] > 0.05


def test_unequal_weights_change_the_curve():
    state = scene(["cube"] * 3, APART)
    even = column_reach(state, ActionSampler(("top", "next"), {"top": 1.0, "next": 1.0}).position_probs(), 4)
    paper = column_reach(state, TOP_NEXT.position_probs(), 4)
    assert paper[-1] > even[-1] + 0.05


def test_scenes_it_cannot_do_exactly_are_refused():
    with pytest.raises(NotColumnar, match="identical cubes"):
        ColumnChain(spread(["cube", "cube", "sphere"]), TOP_NEXT.position_probs())
    with pytest.raises(NotColumnar, match="column states"):
        column_reach(spread(["cube"] * 5), ALL.position_probs(), 6, max_states=1000)
    stacked = scene(["cube"] * 3, [(0.6, 0.0, Z1), (0.6, 0.0, Z1 + 0.05), (0.9, 0.2, Z1)])
    assert tower_height(stacked) == 2
    assert column_reach(stacked, TOP_NEXT.position_probs(), 1)[0] == pytest.approx(
        brute_force(stacked, TOP_NEXT, 1)[0])
