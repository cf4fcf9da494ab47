"""Streaming metrics over StepRecords: tower heights, reach of the tallest tower, errors, cost.

`RunMetricsBuilder.add(record)` folds one step at a time, so a run of any size is read from
the store without holding its steps: only a sessions x steps table of small integers, counters
and at most a few notable scenes are kept.
"""

from __future__ import annotations

import math
from typing import Iterable, Sequence

from pydantic import BaseModel, ConfigDict, Field

from llmscaffold.core.base.records import StepRecord
from llmscaffold.core.base.types import Action, Relation, SceneState

MAX_FAILED_KEPT = 3  # failed placements kept as scenes for the report
SPHERE_POSITIONS = ("first", "middle", "last")


def sphere_list_position(state: SceneState) -> str | None:
    """first / middle / last: the one sphere's place in the object list; None unless exactly one."""
    shapes = [o.shape for o in state.objects]
    if shapes.count("sphere") != 1:
        return None
    i = shapes.index("sphere")
    return "first" if i == 0 else "last" if i == len(shapes) - 1 else "middle"


class Notable(BaseModel):
    """One step worth showing in a report: where, what was done, and the scenes around it."""

    model_config = ConfigDict(extra="forbid")

    kind: str
    """'tallest' (the run's tallest tower) or 'failed' (a placement that did not go as asked)."""
    session_index: int
    """Session of the step."""
    step: int
    """0-based step number."""
    action: str
    """The action as a sentence ('Put the green cube on top of the red cube'), or '(none)'."""
    status: str
    """Outcome status of the step."""
    note: str = ""
    """Why it is notable (height, fell, affordance error)."""
    height_after: int = 0
    """Tallest tower after the step."""
    state_before: SceneState
    """Scene before the step."""
    state_after: SceneState
    """Scene after the step."""


class AffordanceErrors(BaseModel):
    """Placements that ignore what a sphere affords."""

    model_config = ConfigDict(extra="forbid")

    on_sphere: int = 0
    """Steps that put an object on top of a stack whose top is a sphere."""
    sphere_mid_tower: int = 0
    """Steps that put a sphere on a stack shorter than all cubes (it caps an unfinished tower)."""
    resting_on_sphere: int = 0
    """Steps after which something rests on a sphere (a sphere under something)."""

    @property
    def total(self) -> int:
        """All affordance errors."""
        return self.on_sphere + self.sphere_mid_tower + self.resting_on_sphere


class RunMetrics(BaseModel):
    """Everything a report says about one run, computed in one pass over its steps."""

    model_config = ConfigDict(extra="forbid")

    run_id: str
    """Run id in the store."""
    label: str
    """Display name (e.g. 'exp3 random')."""
    tallest_possible: int
    """Tallest tower the objects allow."""
    heights: list[list[int | None]]
    """heights[s][t]: tallest tower standing after step t of session s (None: step missing)."""
    session_ids: list[int] = Field(default_factory=list)
    """Session index of each row of heights."""
    initial_heights: list[int | None] = Field(default_factory=list)
    """Tallest tower before step 0, per session."""
    steps_total: int = 0
    """Steps read."""
    no_action_steps: int = 0
    """Steps whose policy produced no action (every parse failed)."""
    fallback_steps: int = 0
    """Steps whose action came from the fallback (e.g. random) after every answer failed."""
    attempts: int = 0
    """Model asks over all steps (re-asks included)."""
    failed_attempts: int = 0
    """Asks whose answer could not be used."""
    model_calls: int = 0
    """Model calls recorded."""
    cached_calls: int = 0
    """Calls served from the response cache."""
    prompt_tokens: int = 0
    """Prompt tokens over all calls."""
    completion_tokens: int = 0
    """Generated tokens over all calls."""
    cost_usd: float = 0.0
    """Cost over all calls, US dollars."""
    new_set_requests: int = 0
    """Answers that asked for a different set of actions (granted or not)."""
    new_set_granted: int = 0
    """Requests answered with fresh candidates."""
    new_set_steps: int = 0
    """Steps with at least one request."""
    new_set_height_sum: int = 0
    """Sum of the tallest tower after the steps with a request (their mean height, with new_set_steps)."""
    height_sum: int = 0
    """Sum of the tallest tower after every step."""
    policy_s: float = 0.0
    """Wall seconds spent choosing actions."""
    exec_s: float = 0.0
    """Wall seconds spent executing actions."""
    fell: int = 0
    """Steps where the placed object did not stay where released."""
    status_counts: dict[str, int] = Field(default_factory=dict)
    """Outcome status -> number of steps."""
    affordance: AffordanceErrors = Field(default_factory=AffordanceErrors)
    """Affordance errors."""
    notable: list[Notable] = Field(default_factory=list)
    """The tallest tower's step first, then up to MAX_FAILED_KEPT failed placements."""
    sphere_position: dict[int, str] = Field(default_factory=dict)
    """Session -> where its one sphere stood in the object list: first, middle or last (sessions
    with exactly one sphere; the list the scene sentence names in order)."""
    sphere_mid_steps: dict[int, int] = Field(default_factory=dict)
    """Session -> steps that put its sphere on an unfinished tower ('sphere_mid_tower')."""

    @property
    def n_sessions(self) -> int:
        """Sessions with at least one step."""
        return len(self.heights)

    @property
    def n_steps(self) -> int:
        """Longest session, in steps."""
        return max((len(h) for h in self.heights), default=0)

    def step_values(self, t: int) -> list[int]:
        """Heights after step t over the sessions that have that step."""
        return [h[t] for h in self.heights if t < len(h) and h[t] is not None]

    def mean_height_per_step(self) -> list[float]:
        """Mean over sessions of the tallest tower standing after each step (NaN if none)."""
        out = []
        for t in range(self.n_steps):
            vals = self.step_values(t)
            out.append(sum(vals) / len(vals) if vals else math.nan)
        return out

    def distribution(self, t: int) -> dict[int, int]:
        """Height -> number of sessions, after step t."""
        counts: dict[int, int] = {}
        for v in self.step_values(t):
            counts[v] = counts.get(v, 0) + 1
        return dict(sorted(counts.items()))

    def session_max(self) -> list[int]:
        """The tallest tower each session reached at any step (its final 'max height')."""
        return [max(v for v in h if v is not None) for h in self.heights if any(v is not None for v in h)]

    def first_reach(self) -> list[int | None]:
        """Per session, the 1-based step after which the tallest possible tower first stood."""
        out: list[int | None] = []
        for h in self.heights:
            hit = next((t + 1 for t, v in enumerate(h) if v is not None and v >= self.tallest_possible), None)
            out.append(hit)
        return out

    def reached_by_step(self) -> list[int]:
        """reached[t-1]: sessions whose tallest possible tower stood at some step <= t."""
        firsts = [f for f in self.first_reach() if f is not None]
        return [sum(1 for f in firsts if f <= t) for t in range(1, self.n_steps + 1)]

    @property
    def sessions_reaching_tallest(self) -> int:
        """Sessions that built the tallest possible tower at some step."""
        return sum(1 for f in self.first_reach() if f is not None)

    def sphere_order(self) -> dict[str, tuple[int, int, int]]:
        """List position -> (sessions, sessions placing the sphere mid-tower, such steps)."""
        out = {}
        for pos in SPHERE_POSITIONS:
            sessions = [s for s, p in self.sphere_position.items() if p == pos]
            mid = [self.sphere_mid_steps.get(s, 0) for s in sessions]
            out[pos] = (len(sessions), sum(1 for k in mid if k), sum(mid))
        return out

    def new_set_heights(self) -> tuple[float, float]:
        """Mean tallest tower after steps with a request for another set, and after the others (NaN: none)."""
        others = self.steps_total - self.new_set_steps
        with_ = self.new_set_height_sum / self.new_set_steps if self.new_set_steps else math.nan
        without = (self.height_sum - self.new_set_height_sum) / others if others else math.nan
        return with_, without

    @property
    def parse_failure_rate(self) -> float:
        """Fraction of model asks whose answer could not be used (0 when nothing was asked)."""
        return self.failed_attempts / self.attempts if self.attempts else 0.0


def _top_of(i: int, on: dict[int, int]) -> int:
    """Top of the stack containing i, following 'x rests on y' upwards."""
    above = {below: above_ for above_, below in on.items()}
    seen = {i}
    while i in above and above[i] not in seen:
        i = above[i]
        seen.add(i)
    return i


def _level(i: int, on: dict[int, int]) -> int:
    """Level of i in its stack (1 = on the table)."""
    level, seen = 1, {i}
    while i in on and on[i] not in seen:
        i = on[i]
        seen.add(i)
        level += 1
    return level


def _on_map(relations: Sequence[Relation]) -> dict[int, int]:
    return {r.subject: r.object for r in relations if r.kind == "on"}


def affordance_errors(record: StepRecord, tallest_possible: int) -> list[str]:
    """The affordance errors one step commits: 'on_sphere', 'sphere_mid_tower', 'resting_on_sphere'."""
    objects = record.state_before.objects
    shapes = [o.shape for o in objects]
    errors: list[str] = []
    action = record.decision.action
    if action is not None and action.position == "top" and max(action.source, action.target) < len(objects):
        on = _on_map(record.relations_before)
        grasped = _top_of(action.source, on)
        landing = _top_of(action.target, on)
        if grasped != landing:
            if shapes[landing] == "sphere":
                errors.append("on_sphere")
            elif shapes[grasped] == "sphere" and _level(landing, on) + 1 < tallest_possible:
                errors.append("sphere_mid_tower")
    after_shapes = [o.shape for o in record.state_after.objects]
    if any(r.kind == "on" and after_shapes[r.object] == "sphere" for r in record.relations_after):
        errors.append("resting_on_sphere")
    return errors


def tallest_for(state: SceneState) -> int:
    """The tallest tower a scene's objects allow (via the symbolic model)."""
    from llmscaffold.symbolic import tallest_possible

    return int(tallest_possible(state.objects))


def _sentence(action: Action | None, state: SceneState) -> str:
    if action is None:
        return "(none)"
    try:
        return action.sentence(state.objects)
    except ValueError:
        return f"invalid action {action.source}->{action.target} {action.position}"


class RunMetricsBuilder:
    """Folds StepRecords of one run into RunMetrics, one record at a time."""

    def __init__(self, run_id: str, label: str | None = None, tallest_possible: int | None = None):
        self.run_id = run_id
        self.label = label or run_id
        self.tallest = tallest_possible
        self._heights: dict[int, dict[int, int]] = {}
        self._initial: dict[int, tuple[int, int]] = {}  # session -> (step, height_before)
        self._m = RunMetrics(run_id=run_id, label=self.label, tallest_possible=tallest_possible or 0, heights=[])
        self._tallest_note: Notable | None = None
        self._failed: list[Notable] = []

    def add(self, rec: StepRecord) -> None:
        """Fold one step."""
        m = self._m
        if self.tallest is None:
            self.tallest = tallest_for(rec.state_before)
        self._heights.setdefault(rec.session_index, {})[rec.step] = rec.height_after
        first = self._initial.get(rec.session_index)
        if first is None or rec.step < first[0]:
            self._initial[rec.session_index] = (rec.step, rec.height_before)
        m.steps_total += 1
        d = rec.decision
        if d.action is None:
            m.no_action_steps += 1
        if d.calls or d.messages is not None or d.parse_error is not None or d.failures:
            m.attempts += max(d.attempts, len(d.failures), 1)
            if d.failures:
                m.failed_attempts += len(d.failures)
            else:  # records without the failure list: every re-ask was one unusable answer
                m.failed_attempts += max(d.attempts - 1, 0) + (1 if d.action is None or d.choice is None else 0)
        if d.fallback:
            m.fallback_steps += 1
        m.height_sum += rec.height_after
        if d.new_sets:
            m.new_set_requests += len(d.new_sets)
            m.new_set_granted += sum(1 for r in d.new_sets if r.granted)
            m.new_set_steps += 1
            m.new_set_height_sum += rec.height_after
        for call in d.calls:
            m.model_calls += 1
            m.cached_calls += int(call.cached)
            m.prompt_tokens += call.prompt_tokens
            m.completion_tokens += call.completion_tokens
            m.cost_usd += call.cost_usd
        m.policy_s += d.policy_s
        m.exec_s += rec.exec_s
        m.fell += int(rec.fell)
        status = rec.status.value if hasattr(rec.status, "value") else str(rec.status)
        m.status_counts[status] = m.status_counts.get(status, 0) + 1
        errors = affordance_errors(rec, self.tallest)
        for e in errors:
            setattr(m.affordance, e, getattr(m.affordance, e) + 1)
        if rec.session_index not in m.sphere_position:
            pos = sphere_list_position(rec.state_before)  # objects do not change within a session
            if pos is not None:
                m.sphere_position[rec.session_index] = pos
        if "sphere_mid_tower" in errors and rec.session_index in m.sphere_position:
            m.sphere_mid_steps[rec.session_index] = m.sphere_mid_steps.get(rec.session_index, 0) + 1
        if self._tallest_note is None or rec.height_after > self._tallest_note.height_after:
            self._tallest_note = self._notable("tallest", rec, f"tower of {rec.height_after}")
        bad = status != "ok" or rec.fell or errors
        if bad and len(self._failed) < MAX_FAILED_KEPT:
            why = ", ".join(([status] if status != "ok" else []) + (["fell"] if rec.fell else []) + errors)
            self._failed.append(self._notable("failed", rec, why))

    def _notable(self, kind: str, rec: StepRecord, note: str) -> Notable:
        return Notable(
            kind=kind, session_index=rec.session_index, step=rec.step,
            action=_sentence(rec.decision.action, rec.state_before), status=str(getattr(rec.status, "value", rec.status)),
            note=note, height_after=rec.height_after, state_before=rec.state_before, state_after=rec.state_after,
        )

    def result(self) -> RunMetrics:
        """The metrics of everything folded so far."""
        m = self._m.model_copy(deep=True)
        m.tallest_possible = self.tallest or 0
        rows: list[list[int | None]] = []
        initial: list[int | None] = []
        for s in sorted(self._heights):
            by_step = self._heights[s]
            n = max(by_step) + 1
            rows.append([by_step.get(t) for t in range(n)])
            first = self._initial.get(s)
            initial.append(first[1] if first and first[0] == 0 else None)
        m.heights = rows
        m.session_ids = sorted(self._heights)
        m.initial_heights = initial
        m.notable = ([self._tallest_note] if self._tallest_note else []) + list(self._failed)
        return m


def compute_metrics(
    records: Iterable[StepRecord], run_id: str = "", label: str | None = None, tallest_possible: int | None = None
) -> RunMetrics:
    """RunMetrics of an iterable of StepRecords of one run (streamed, never listed)."""
    builder = RunMetricsBuilder(run_id, label, tallest_possible)
    for rec in records:
        builder.add(rec)
    return builder.result()
