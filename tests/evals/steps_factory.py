"""Build StepRecords directly (no physics, no store) for the evals tests."""

from __future__ import annotations

from llmscaffold.core.base.records import Decision, ModelCall, StepRecord
from llmscaffold.core.base.types import Action, OutcomeStatus, Pose, Relation, SceneState, TABLE_TOP_Z, make_objects


def state(shapes: list[str], stacks: list[list[int]]) -> SceneState:
    """A scene whose objects stand in the given stacks (bottom to top), stacks 20 cm apart."""
    objects = make_objects(shapes)
    poses: list[Pose | None] = [None] * len(objects)
    for k, stack in enumerate(stacks):
        for level, i in enumerate(stack):
            poses[i] = Pose(position=(0.5 + 0.2 * k, 0.0, TABLE_TOP_Z + 0.025 + 0.05 * level))
    assert all(p is not None for p in poses), "every object must be in a stack"
    return SceneState(objects=objects, poses=tuple(poses))  # type: ignore[arg-type]


def on_relations(stacks: list[list[int]]) -> list[Relation]:
    """'on' relations of the stacks."""
    return [Relation(kind="on", subject=s[i + 1], object=s[i]) for s in stacks for i in range(len(s) - 1)]


def record(
    session: int,
    step: int,
    shapes: list[str],
    before: list[list[int]],
    after: list[list[int]],
    action: Action | None = None,
    status: str = "ok",
    fell: bool = False,
    calls: list[ModelCall] | None = None,
    attempts: int = 1,
    llm: bool = False,
    run_id: str = "r1",
) -> StepRecord:
    """One step from stacks before and after (heights follow from the stacks)."""
    decision = Decision(
        action=action, calls=calls or [], attempts=attempts,
        messages=[{"role": "user", "content": "x"}] if llm else None,
        choice=None, parse_error=None if action is not None else ("no number" if llm else None),
    )
    if llm and action is not None:
        from llmscaffold.core.base.types import Choice

        decision.choice = Choice(index=1)
    return StepRecord(
        run_id=run_id, session_index=session, step=step,
        state_before=state(shapes, before), relations_before=on_relations(before),
        height_before=max(len(s) for s in before), decision=decision, status=OutcomeStatus(status),
        state_after=state(shapes, after), relations_after=on_relations(after),
        height_after=max(len(s) for s in after), fell=fell, mode="symbolic",
    )


def height_session(session: int, heights: list[int], n: int = 4, run_id: str = "r1") -> list[StepRecord]:
    """A session of cubes whose tallest tower after each step is given (a single growing stack)."""
    out, prev = [], 1
    for t, h in enumerate(heights):
        def stacks(height: int) -> list[list[int]]:
            return [list(range(height))] + [[i] for i in range(height, n)]
        out.append(record(session, t, ["cube"] * n, stacks(prev), stacks(h),
                          action=Action(source=1, target=0, position="top"), run_id=run_id))
        prev = h
    return out
