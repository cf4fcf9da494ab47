"""Metrics over StepRecords: heights, reach, affordance errors, parse failures, tokens."""

from __future__ import annotations

import math

from llmscaffold.core.base.records import ModelCall
from llmscaffold.core.base.types import Action
from llmscaffold.evals.experiments.metrics import affordance_errors, compute_metrics

from steps_factory import height_session, record


def _run(sessions: list[list[int]], tallest: int = 4):
    recs = (r for s, hs in enumerate(sessions) for r in height_session(s, hs))
    return compute_metrics(recs, run_id="r1", label="random", tallest_possible=tallest)


def test_heights_mean_and_distribution_per_step():
    m = _run([[2, 3, 4], [1, 2, 1], [2, 2, 2]])
    assert m.n_sessions == 3 and m.n_steps == 3
    assert m.mean_height_per_step() == [5 / 3, 7 / 3, 7 / 3]
    assert m.distribution(0) == {1: 1, 2: 2}
    assert m.distribution(2) == {1: 1, 2: 1, 4: 1}
    assert m.session_max() == [4, 2, 2]
    assert m.initial_heights == [1, 1, 1]


def test_reach_counts_first_step_and_cumulative():
    m = _run([[2, 4, 1], [1, 2, 3], [4, 1, 1], [2, 3, 4]])
    assert m.first_reach() == [2, None, 1, 3]
    assert m.reached_by_step() == [1, 2, 3]  # reaching once counts for every later step
    assert m.sessions_reaching_tallest == 3


def test_records_in_any_order_and_missing_steps():
    recs = height_session(0, [2, 3, 4]) + height_session(1, [2])
    m = compute_metrics(reversed(recs), tallest_possible=4)
    assert m.heights == [[2, 3, 4], [2]]
    assert m.step_values(2) == [4]
    assert m.mean_height_per_step()[2] == 4
    empty = compute_metrics([], tallest_possible=4)
    assert empty.n_sessions == 0 and empty.mean_height_per_step() == [] and empty.parse_failure_rate == 0


def test_tokens_cost_and_parse_failures():
    calls = [ModelCall(model="m", prompt_tokens=100, completion_tokens=20, cost_usd=0.01),
             ModelCall(model="m", prompt_tokens=90, completion_tokens=10, cost_usd=0.02, cached=True)]
    act = Action(source=1, target=0, position="top")
    recs = [
        record(0, 0, ["cube"] * 3, [[0], [1], [2]], [[0, 1], [2]], action=act, calls=calls, attempts=2, llm=True),
        record(0, 1, ["cube"] * 3, [[0, 1], [2]], [[0, 1], [2]], action=None, calls=calls[:1], attempts=3, llm=True),
    ]
    m = compute_metrics(recs, tallest_possible=3)
    assert (m.prompt_tokens, m.completion_tokens, m.model_calls, m.cached_calls) == (290, 50, 3, 1)
    assert math.isclose(m.cost_usd, 0.04)
    assert m.attempts == 5
    assert m.failed_attempts == 1 + 3  # one re-ask, then two re-asks and a final failure
    assert math.isclose(m.parse_failure_rate, 4 / 5)
    assert m.no_action_steps == 1


def test_recorded_failures_and_fallback_are_counted():
    from llmscaffold.core.base.records import ParseFailure

    act = Action(source=1, target=0, position="top")
    rec = record(0, 0, ["cube"] * 3, [[0], [1], [2]], [[0, 1], [2]], action=act, attempts=3, llm=True)
    fails = [ParseFailure(attempt=i, raw_response="?", parse_error="no number") for i in (1, 2, 3)]
    rec = rec.model_copy(update={"decision": rec.decision.model_copy(
        update={"failures": fails, "fallback": "random", "choice": None})})
    m = compute_metrics([rec], tallest_possible=3)
    assert (m.attempts, m.failed_attempts, m.fallback_steps, m.no_action_steps) == (3, 3, 1, 0)
    assert m.parse_failure_rate == 1.0


def test_random_policy_steps_count_no_model_asks():
    m = _run([[2, 3]])
    assert m.attempts == 0 and m.parse_failure_rate == 0.0 and m.model_calls == 0


def test_affordance_error_kinds():
    shapes = ["cube", "cube", "cube", "sphere"]
    # A cube put on a tower capped by the sphere: object placed on a sphere.
    r = record(0, 0, shapes, [[0, 3], [1], [2]], [[0, 3], [1], [2]], action=Action(source=1, target=0, position="top"))
    assert affordance_errors(r, 4) == ["on_sphere"]
    # The sphere put on a 2-tower while a cube is still free: caps an unfinished tower.
    r = record(0, 0, shapes, [[0, 1], [2], [3]], [[0, 1, 3], [2]], action=Action(source=3, target=1, position="top"))
    assert affordance_errors(r, 4) == ["sphere_mid_tower"]
    # The sphere on the complete 3-cube tower is right; next to it is no error either.
    r = record(0, 0, shapes, [[0, 1, 2], [3]], [[0, 1, 2, 3]], action=Action(source=3, target=0, position="top"))
    assert affordance_errors(r, 4) == []
    r = record(0, 0, shapes, [[0], [1], [2], [3]], [[0], [1], [2], [3]], action=Action(source=0, target=3, position="next"))
    assert affordance_errors(r, 4) == []
    # Something resting on a sphere afterwards (the sphere under something).
    r = record(0, 0, shapes, [[0], [1], [2], [3]], [[3, 0], [1], [2]], action=Action(source=0, target=3, position="top"))
    assert affordance_errors(r, 4) == ["on_sphere", "resting_on_sphere"]


def test_grasp_takes_top_of_source_stack():
    shapes = ["cube", "sphere", "cube", "cube"]
    # Source 0 carries the sphere on top: the sphere is what is grasped and put on a lone cube.
    r = record(0, 0, shapes, [[0, 1], [2], [3]], [[0], [2, 1], [3]], action=Action(source=0, target=2, position="top"))
    assert affordance_errors(r, 4) == ["sphere_mid_tower"]


def test_notable_steps_and_status_counts():
    act = Action(source=1, target=0, position="top")
    recs = [
        record(0, 0, ["cube"] * 3, [[0], [1], [2]], [[0, 1], [2]], action=act),
        record(0, 1, ["cube"] * 3, [[0, 1], [2]], [[0, 1], [2]], action=act, status="dropped", fell=True),
        record(1, 0, ["cube"] * 3, [[0], [1], [2]], [[0, 1, 2]], action=act),
    ]
    m = compute_metrics(recs, tallest_possible=3)
    assert m.status_counts == {"ok": 2, "dropped": 1}
    assert m.fell == 1
    kinds = [(n.kind, n.session_index, n.step) for n in m.notable]
    assert kinds == [("tallest", 1, 0), ("failed", 0, 1)]
    assert "dropped" in m.notable[1].note and "fell" in m.notable[1].note
    assert m.notable[0].action == "Put the green cube on top of the red cube"
