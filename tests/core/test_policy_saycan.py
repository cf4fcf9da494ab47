"""SayCan and score mode in the llm policy: P_model x P_feasible, the distribution recorded, the CLI."""

from __future__ import annotations

import json
import re

import pytest

from llmscaffold.backends import LLMClient, LoopbackServer
from llmscaffold.backends.loopback import positions
from llmscaffold.backends.types import Scores
from llmscaffold.core.base.records import Observation
from llmscaffold.core.base.types import Pose, SceneState, UserError, make_objects
from llmscaffold.core.cli.main import main
from llmscaffold.core.runtime.policies import make_policy
from llmscaffold.core.runtime.policy_saycan import is_feasible
from llmscaffold.core.store import RunStore
from llmscaffold.symbolic import EffectModel


def _state() -> SceneState:
    objs = make_objects(["cube", "cube", "sphere", "cube"])
    return SceneState(objects=objs, poses=tuple(Pose(position=(0.5 + 0.12 * i, -0.3 + 0.15 * (i % 2), 0.425))
                                              for i in range(4)))


class SphereLover:
    """A scoring fake: 0.9 on the first candidate that puts something on the sphere, the rest spread."""

    prefers_structured = False

    def __init__(self) -> None:
        self.asked: list[str] = []

    def complete(self, messages, params):  # pragma: no cover - score mode never generates
        raise AssertionError("score mode must not generate")

    def score(self, messages, options):
        text = messages[-1]["content"]
        self.asked.append(options.prefix)
        lines = re.findall(r"^(\d+) \) (.*)$", text, re.M)
        on_sphere = [int(i) for i, s in lines if s.endswith("sphere")]
        probs = [0.1 / options.n] * options.n
        probs[on_sphere[0] - 1] += 0.9 * 0.5  # mass 0.55: the rest is no number
        return Scores(probs=probs, model="fake")


def _policy(name: str, **opts):
    fake = SphereLover()
    client = LLMClient("fake", backend=fake)
    return make_policy(name, client=client, candidate_mode="all", positions=("top",), **opts), fake


def test_score_mode_takes_the_argmax_and_records_the_distribution():
    policy, fake = _policy("llm", choice="score")
    d = policy.choose(Observation(state=_state(), seed=3))
    assert d.action is not None and d.action.target == 2 and d.scores is not None  # onto the sphere
    assert d.scores.chosen == d.choice.index and d.candidates[d.scores.chosen - 1] == d.action
    assert sum(d.scores.dist) == pytest.approx(1.0) and d.scores.mass == pytest.approx(0.55)
    assert d.scores.entropy > 0 and not d.scores.sampled and fake.asked == ["Selected action is : "]
    assert d.raw_response == f"Selected action is : {d.scores.chosen}" and len(d.calls) == 1


def test_saycan_weighs_the_model_by_feasibility():
    policy, _ = _policy("saycan")
    state = _state()
    d = policy.choose(Observation(state=state, seed=3))
    model = EffectModel()
    assert is_feasible(state, d.action, model)  # the model's favourite is infeasible: SayCan avoids it
    feas = d.scores.feasibility
    assert feas is not None and set(feas) == {1.0, 0.01} and 0.01 in feas
    products = [p * f for p, f in zip(d.scores.dist, feas)]
    assert d.scores.chosen == products.index(max(products)) + 1
    assert all(f == (1.0 if is_feasible(state, a, model) else 0.01) for a, f in zip(d.candidates, feas))


def test_saycan_with_floor_one_is_score_mode():
    saycan, _ = _policy("saycan", floor=1.0)
    score, _ = _policy("llm", choice="score")
    obs = Observation(state=_state(), seed=5)
    assert saycan.choose(obs).action == score.choose(obs).action


def test_score_mode_samples_deterministically_at_temperature():
    policy, _ = _policy("llm", choice="score", temperature=1.0)
    picks = [policy.choose(Observation(state=_state(), seed=s)).scores for s in range(12)]
    again = [policy.choose(Observation(state=_state(), seed=s)).scores for s in range(12)]
    assert [p.chosen for p in picks] == [p.chosen for p in again] and all(p.sampled for p in picks)
    assert len({p.chosen for p in picks}) > 1  # 45% on one candidate: twelve draws are not all it


def test_saycan_options_are_checked():
    with pytest.raises(UserError, match="floor"):
        _policy("saycan", floor=2)
    with pytest.raises(UserError, match="--choice"):
        _policy("saycan", choice="generate")


def test_a_model_that_cannot_score_is_refused_before_a_step():
    from llmscaffold.backends import BackendError, ScriptedBackend

    policy = make_policy("llm", client=LLMClient("scripted", backend=ScriptedBackend(["1"])), choice="score")
    with pytest.raises(BackendError, match="cannot score"):
        policy.choose(Observation(state=_state(), seed=0))


# ---------------------------------------------------------------- the run CLI, over a logprobs server

def _content(messages):
    return positions({"2": 0.6, "1": 0.3, "3": 0.05}, {"\n": 1.0})


def test_run_policy_saycan_and_choice_score_through_the_cli(capsys):
    with LoopbackServer(reply="2", logprobs=_content) as server:
        for policy in (["--policy", "saycan"], ["--choice", "score"]):
            argv = ["run", "--objects", "cube,cube,sphere,cube", "--mode", "symbolic", "--sessions", "1", "--steps",
                    "2", "--model", "openai/loop", "--api-base", server.url, "--no-progress", "--json", *policy]
            assert main(argv) == 0
            summary = json.loads(capsys.readouterr().out)
            with RunStore("llmscaffold.db") as store:
                steps = list(store.steps(summary["run_id"]))
            assert len(steps) == 2 and all(s.decision.scores is not None for s in steps)
            if policy[0] == "--policy":
                assert all(s.decision.scores.feasibility for s in steps)
            else:
                assert all(s.decision.scores.feasibility is None for s in steps)
        assert all(r["logprobs"] for r in server.requests)


def test_run_choice_score_is_refused_for_a_model_without_scores(capsys):
    code = main(["run", "--mode", "symbolic", "--sessions", "1", "--steps", "1", "--model", "scripted",
                 "--choice", "score", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and "cannot score candidates" in err and "Traceback" not in err
    with RunStore("llmscaffold.db") as store:
        assert all(r.n_steps == 0 for r in store.runs())
    code = main(["run", "--mode", "symbolic", "--policy", "random", "--choice", "score", "--no-progress"])
    assert code == 2 and "--choice" in capsys.readouterr().err
