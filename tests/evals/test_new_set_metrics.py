"""Requests for another set of actions in the metrics and the report's table."""

from __future__ import annotations

import math

from llmscaffold.core.base.records import NewSetRequest
from llmscaffold.core.base.types import Action
from llmscaffold.evals.experiments.metrics import compute_metrics
from llmscaffold.evals.report.sections import LoadedRun, new_set_table

from steps_factory import record

CUBES = ["cube"] * 4


def _steps():
    a = Action(source=1, target=0, position="top")
    asked = record(0, 0, CUBES, [[0], [1], [2], [3]], [[0, 1], [2], [3]], action=a, llm=True, attempts=3)
    asked.decision.new_sets = [NewSetRequest(attempt=1, raw_response="new set", phrase="new set"),
                               NewSetRequest(attempt=2, raw_response="new set", phrase="new set", granted=False)]
    plain = record(0, 1, CUBES, [[0, 1], [2], [3]], [[0, 1], [2], [3]],
                   action=Action(source=2, target=3, position="next"), llm=True)
    return [asked, plain]


def test_requests_counted_with_heights():
    m = compute_metrics(_steps(), run_id="r1", tallest_possible=4)
    assert (m.new_set_requests, m.new_set_granted, m.new_set_steps) == (2, 1, 1)
    assert m.new_set_heights() == (2.0, 2.0)
    assert m.attempts == 4
    empty = compute_metrics([], run_id="r0", tallest_possible=4)
    assert all(math.isnan(v) for v in empty.new_set_heights())


def test_table_lists_runs_that_ask():
    m = compute_metrics(_steps(), run_id="r1", label="exp6a-ask llm scripted", tallest_possible=4)
    run = LoadedRun(run_id="r1", experiment="exp6a-ask", policy="llm", model="scripted", variant="tower_ask_new_set",
                    mode="symbolic", objects="4 cubes", positions="top, next", config=None, metrics=m)
    table = new_set_table([run])
    assert table is not None and table.rows[0][3] == 2 and table.rows[0][4] == "50.0%"
    other = LoadedRun(**{**run.__dict__, "variant": "tower",
                         "metrics": compute_metrics(_steps()[1:], run_id="r2", tallest_possible=4)})
    assert new_set_table([other]) is None
