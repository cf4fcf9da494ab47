"""The action sampler and candidate modes."""

from __future__ import annotations

from collections import Counter
from types import SimpleNamespace

import numpy as np
import pytest

from llmscaffold.core.base.types import Action, Pose, SceneState, UserError, make_objects
from llmscaffold.core.candidates import (
    ActionSampler, check_weights, make_candidates, order_candidates, parse_weights,
)


def _state(n=5) -> SceneState:
    objs = make_objects(["cube"] * n)
    return SceneState(objects=objs, poses=tuple(Pose(position=(0.5 + 0.1 * i, 0.0, 0.425)) for i in range(n)))


def test_paper_default_weights_two_thirds_top():
    probs = ActionSampler().position_probs()
    assert probs == pytest.approx({"top": 2 / 3, "next": 1 / 3})
    three = ActionSampler(positions=("top", "next", "front")).position_probs()
    assert three == pytest.approx({"top": 1 / 3, "next": 1 / 3, "front": 1 / 3})


def test_number_of_actions():
    s3 = ActionSampler(positions=("top", "next", "front"))
    assert s3.n_actions(5) == 60
    actions = s3.all_actions(5)
    assert len(actions) == len(set(actions)) == 60
    assert all(a.source != a.target for a in actions)
    assert ActionSampler().n_actions(4) == 24


def test_probabilities_exact_and_match_sampling():
    sampler = ActionSampler(positions=("top", "next", "front"), weights={"top": 3, "next": 1, "front": 2})
    probs = sampler.probabilities(4)
    assert sum(probs.values()) == pytest.approx(1.0)
    assert probs[Action(source=0, target=1, position="top")] == pytest.approx(1 / 12 * 3 / 6)
    assert probs[Action(source=2, target=3, position="front")] == pytest.approx(1 / 12 * 2 / 6)
    rng = np.random.default_rng(7)
    n = 40_000
    counts = Counter(sampler.sample(rng, 4) for _ in range(n))
    assert len(counts) == 36  # every action, front included, is drawn
    for action, p in probs.items():
        # 5 standard deviations of a binomial count
        assert abs(counts[action] - n * p) <= 5 * np.sqrt(n * p * (1 - p)) + 1, action


def test_sampling_deterministic_per_seed():
    s = ActionSampler()
    a = [s.sample(np.random.default_rng(3), 5) for _ in range(3)]
    b = [s.sample(np.random.default_rng(3), 5) for _ in range(3)]
    assert a == b
    seq1 = make_candidates(np.random.default_rng(11), _state(), s, k=10)
    seq2 = make_candidates(np.random.default_rng(11), _state(), s, k=10)
    assert seq1 == seq2


@pytest.mark.parametrize("kwargs,match", [
    ({"positions": ()}, "non-empty"),
    ({"positions": ("top", "top")}, "distinct"),
    ({"positions": ("up",)}, "unknown position"),
    ({"weights": {"top": 1, "front": 1}}, "not in use: the positions are"),
    ({"positions": ("top", "next", "front"), "weights": {"top": 2, "next": 1}}, "no weight for"),
    ({"weights": {"top": 0, "next": 0}}, "> 0"),
    ({"weights": {"top": 1, "next": 0}}, "'next' must be a finite number > 0"),
    ({"weights": {"top": -1, "next": 2}}, "'top' must be a finite number > 0"),
    ({"weights": {"top": float("inf"), "next": 2}}, "> 0"),
    ({"weights": {"top": float("nan"), "next": 2}}, "> 0"),
])
def test_bad_sampler_is_user_error(kwargs, match):
    with pytest.raises(UserError, match=match):
        ActionSampler(**kwargs)


def test_parse_weights():
    assert parse_weights("top=2, next=1") == {"top": 2.0, "next": 1.0}
    assert parse_weights("front=0.5,") == {"front": 0.5}  # which positions need one: check_weights


@pytest.mark.parametrize("text, match", [
    ("top", "cannot read position weights 'top'"),
    ("up=1", "cannot read position weights 'up=1'"),
    ("", "cannot read position weights ''"),
    (" , ", "cannot read position weights"),
    ("top=x", "position weight for 'top' must be a number, got 'x'"),
    ("top=1,top=2", "'top' twice"),
])
def test_parse_weights_refuses_with_one_line(text, match):
    with pytest.raises(UserError, match=match) as info:
        parse_weights(text)
    assert "\n" not in str(info.value)


def test_check_weights_is_the_one_rule():
    assert check_weights(("next", "top"), {"top": 2, "next": 1}) == {"next": 1.0, "top": 2.0}
    assert list(check_weights(("next", "top"), {"top": 2, "next": 1})) == ["next", "top"]
    with pytest.raises(UserError, match=r"no weight for \['front'\].*every one of the positions"):
        check_weights(("top", "next", "front"), {"top": 2, "next": 1})
    with pytest.raises(UserError, match=r"name \['front'\], not in use: the positions are"):
        check_weights(("top", "next"), {"top": 2, "next": 1, "front": 1})
    with pytest.raises(UserError, match="'front' must be a finite number > 0"):
        check_weights(("top", "next", "front"), {"top": 2, "next": 1, "front": 0})
    with pytest.raises(UserError, match="'top' must be a number"):
        check_weights(("top",), {"top": "lots"})  # type: ignore[dict-item]


@pytest.mark.parametrize("weights, match", [
    ("top=2,next=1", "no weight for ['front']"),
    ("top=2,next=1,front=0", "'front' must be a finite number > 0"),
])
def test_describe_uses_the_same_rule(tmp_path, capsys, weights, match):
    from llmscaffold.core.cli.main import main

    state = {"objects": [{"shape": "cube", "color": c, "size": 0.05} for c in ("red", "green", "blue")],
             "poses": [[0.6 + 0.15 * i, 0.0, 0.425, 0, 0, 0, 1] for i in range(3)]}
    (tmp_path / "s.json").write_text(__import__("json").dumps(state))
    argv = ["describe", "s.json", "--positions", "top,next,front", "--candidates", "60"]
    assert main(argv + ["--position-weights", weights]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err
    assert main(argv + ["--position-weights", "top=2,next=1,front=1"]) == 0
    assert "in front of" in capsys.readouterr().out  # front is offered once it has a weight


def test_paper_mode_draws_with_replacement():
    # with 2 objects and one position there is exactly one... two actions: duplicates must occur
    s = ActionSampler(positions=("top",), weights={"top": 1})
    cands = make_candidates(np.random.default_rng(0), _state(2), s, k=10, mode="paper")
    assert len(cands) == 10 and len(set(cands)) == 2


def test_unique_mode_has_no_duplicates_and_caps_at_pool():
    s = ActionSampler()
    cands = make_candidates(np.random.default_rng(0), _state(), s, k=10, mode="unique")
    assert len(cands) == len(set(cands)) == 10
    small = make_candidates(np.random.default_rng(0), _state(2), s, k=10, mode="unique")
    assert sorted(small, key=str) == sorted(s.all_actions(2), key=str)


def test_unique_mode_with_one_position_offers_only_it():
    s = ActionSampler(positions=("top",), weights={"top": 1})
    cands = make_candidates(np.random.default_rng(0), _state(3), s, k=10, mode="unique")
    assert len(cands) == 6 and {a.position for a in cands} == {"top"}


def test_all_mode():
    s = ActionSampler(positions=("top", "next", "front"))
    assert make_candidates(np.random.default_rng(0), _state(), s, mode="all") == s.all_actions(5)


def test_no_noop_mode_uses_effect_model():
    # a stand-in effect model: every action onto object 0 changes nothing
    fake = SimpleNamespace(predict=lambda state, a: SimpleNamespace(noop=a.target == 0))
    s = ActionSampler()
    cands = make_candidates(np.random.default_rng(1), _state(), s, k=10, mode="no_noop", effect_model=fake)
    assert len(cands) == len(set(cands)) == 10
    assert all(a.target != 0 for a in cands)
    allnoop = SimpleNamespace(predict=lambda state, a: SimpleNamespace(noop=True))
    assert len(make_candidates(np.random.default_rng(1), _state(), s, k=10, mode="no_noop",
                               effect_model=allnoop)) == 10


def test_no_noop_mode_with_real_effect_model():
    symbolic = pytest.importorskip("llmscaffold.symbolic")
    if not hasattr(symbolic, "EffectModel"):
        pytest.skip("symbolic.EffectModel not built yet")
    objs = make_objects(["cube"] * 3)
    # green on red; blue alone
    state = SceneState(objects=objs, poses=(Pose(position=(0.6, 0.0, 0.425)), Pose(position=(0.6, 0.0, 0.475)),
                                            Pose(position=(0.8, 0.3, 0.425))))
    s = ActionSampler(positions=("top",), weights={"top": 1})
    cands = make_candidates(np.random.default_rng(0), state, s, k=6, mode="no_noop")
    # putting green on top of red again changes nothing
    assert Action(source=1, target=0, position="top") not in cands
    assert cands


def test_bad_mode_and_k():
    s = ActionSampler()
    with pytest.raises(UserError, match="candidate mode"):
        make_candidates(np.random.default_rng(0), _state(), s, mode="best")
    with pytest.raises(UserError, match="positive integer"):
        make_candidates(np.random.default_rng(0), _state(), s, k=0)
    with pytest.raises(UserError, match="at least two objects"):
        s.sample(np.random.default_rng(0), 1)


def test_order_candidates():
    cands = [Action(source=2, target=0, position="next"), Action(source=0, target=1, position="top"),
             Action(source=1, target=2, position="top")]
    rng = np.random.default_rng(0)
    assert order_candidates(rng, cands, "sampled") == cands
    assert order_candidates(rng, cands, "reversed") == cands[::-1]
    assert order_candidates(rng, cands, "sorted")[0] == Action(source=0, target=1, position="top")
    assert sorted(order_candidates(rng, cands, "shuffled"), key=str) == sorted(cands, key=str)
    with pytest.raises(UserError):
        order_candidates(rng, cands, "random")


def test_candidates_stay_valid_for_new_shapes():
    # putting something on a cone is offered (physics, not the candidates, says it falls)
    from llmscaffold.symbolic.geometry import resting_pose

    objs = make_objects(["cube", "cone", "plank", "cylinder"])
    state = SceneState(objects=objs, poses=tuple(
        resting_pose(o, 0.55 + 0.15 * i, -0.3 + 0.2 * i, rest="lying" if o.shape == "cylinder" else None)
        for i, o in enumerate(objs)))
    sampler = ActionSampler(positions=("top", "next", "front"))
    every = make_candidates(np.random.default_rng(0), state, sampler, mode="all")
    assert len(every) == len(sampler.all_actions(4))
    on_cone = Action(source=0, target=1, position="top")
    assert on_cone in every and on_cone.sentence(objs) == "Put the red cube on top of the green cone"
    from llmscaffold.symbolic import EffectModel

    assert EffectModel().predict(state, on_cone).fell  # it is offered; the cube falls off the apex
    drawn = make_candidates(np.random.default_rng(1), state, sampler, k=10)
    assert all(a.sentence(objs).startswith("Put the ") for a in drawn)


def test_sample_many_draws_what_k_samples_draw():
    sampler = ActionSampler(positions=("top", "next", "front"), weights={"top": 3, "next": 1, "front": 1})
    for seed in range(60):
        allowed = [None, [0, 2, 3], [1, 4]][seed % 3]  # two allowed: the target's draw has one choice
        one, many = np.random.default_rng(seed), np.random.default_rng(seed)
        assert sampler.sample_many(many, 5, 10, allowed) == [sampler.sample(one, 5, allowed) for _ in range(10)]
        assert one.random() == many.random()  # and leaves the generator where they leave it
