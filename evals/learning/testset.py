"""The shared held-out test set: (state, action) pairs stratified over tower heights and
affordance categories, from a seed.

Random exploration rarely builds tall towers, so the states come from oracle plans (symbolic
A* to the tallest tower) from random spawns, each plan state also followed by one random detour
(other shapes of the same height); every action of every state falls into a cell (height before,
category) and each cell gives up to per_cell items. The labels come from the symbolic effect
model (mode symbolic) or from PyBullet (mode kinematic), where the symbolic ceiling is a real
ceiling rather than a tautology.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from llmscaffold.core.base.types import Action, ObjectSpec, SceneState, UserError

from llmscaffold.symbolic.learned.features import Scene, Transition, category

MODES = ("symbolic", "kinematic")


@dataclass
class TestSet:
    """The held-out transitions, their cells and the exported rows (export's format)."""

    transitions: list[Transition]
    cells: list[tuple[int, str]]
    """(tower height before, affordance category) of each transition."""
    rows: list[dict[str, Any]] = field(default_factory=list)
    """The transitions as core.store.export rows (empty when read from a file)."""
    source: str = ""
    """How it was made (generator and seed, or the file)."""
    dropped: int = 0
    """Items left out because a training run holds the same (state, action)."""


def test_hash(test: TestSet) -> str:
    """A content hash of the test items and their labels (what learn results are keyed by)."""
    import hashlib
    import json

    from llmscaffold.symbolic.learned.features import true_effect

    items = []
    for t in test.transitions:
        e = true_effect(t)
        items.append([list(t.key), e.status, e.fell, e.height_after, e.level_change, sorted(e.relations)])
    return hashlib.sha256(json.dumps(items, separators=(",", ":")).encode()).hexdigest()[:16]


def cells_of(ts: Sequence[Transition]) -> list[tuple[int, str]]:
    """(height before, category) of each transition."""
    out = []
    for t in ts:
        scene = Scene(t.state, t.relations)
        out.append((max(scene.level), category(scene, t.action)))
    return out


def _states(objects: Sequence[ObjectSpec], positions: Sequence[str], object_order: str,
            rng: np.random.Generator, starts: int, displacement: float) -> list[SceneState]:
    from llmscaffold.core.base.types import session_objects
    from llmscaffold.physics.scene import spawn_poses
    from llmscaffold.symbolic import EffectModel, oracle_plan, plan_states

    model = EffectModel(displacement)
    n = len(objects)
    actions = [Action(source=s, target=t, position=p) for s in range(n) for t in range(n) if s != t
               for p in positions]
    out: list[SceneState] = []
    for _ in range(starts):
        objs = tuple(objects)
        if object_order == "random":
            objs = session_objects(objects, [int(i) for i in rng.permutation(n)])
        s0 = SceneState(objects=objs, poses=spawn_poses(rng, objs, 0.15))
        for state in plan_states(s0, oracle_plan(s0, positions, displacement=displacement), displacement):
            out.append(state)
            detour = model.predict(state, actions[int(rng.integers(len(actions)))])
            if detour.status.value == "ok":
                out.append(detour.state_after)
    return out


def generate(objects: Sequence[ObjectSpec], positions: Sequence[str], seed: int = 0, per_cell: int = 30,
             starts: int = 40, mode: str = "symbolic", object_order: str = "fixed",
             displacement: float = 0.15) -> TestSet:
    """A test set stratified over (tower height before, affordance category), drawn from seed."""
    from llmscaffold.symbolic import SceneGraph

    if mode not in MODES:
        raise UserError(f"--test-mode {mode!r}: use one of {', '.join(MODES)}")
    if per_cell < 1:
        raise UserError(f"the test set needs at least 1 item per cell, got {per_cell}")
    rng = np.random.default_rng([seed, 14])
    pool: dict[tuple[int, str], dict[tuple, tuple[SceneState, tuple, Action]]] = defaultdict(dict)
    for state in _states(objects, positions, object_order, rng, starts, displacement):
        rels = SceneGraph.from_state(state).relation_triples()
        scene = Scene(state, rels)
        height = max(scene.level)
        for s in range(scene.n):
            for t in range(scene.n):
                for p in positions if s != t else ():
                    a = Action(source=s, target=t, position=p)
                    pool[(height, category(scene, a))].setdefault((state.state_id, s, t, p), (state, rels, a))
    chosen = []
    for cell in sorted(pool):
        items = list(pool[cell].values())
        picks = rng.permutation(len(items))[:per_cell]
        chosen.extend((cell, items[int(i)]) for i in sorted(picks))
    label = _label_symbolic if mode == "symbolic" else _label_kinematic
    transitions, cells, rows = [], [], []
    for k, t, row in label([c for _, c in chosen], displacement, seed):
        transitions.append(t)
        cells.append(chosen[k][0])
        rows.append(row)
    return TestSet(transitions, cells, rows, f"generated: seed {seed}, {mode} labels, up to {per_cell} per cell")


def _row(k: int, state: SceneState, rels, action: Action, status: str, after: SceneState, fell: bool,
         moved, mode: str) -> tuple[Transition, dict[str, Any]]:
    from llmscaffold.core.base.records import Decision, StepRecord
    from llmscaffold.core.base.types import OutcomeStatus, Relation
    from llmscaffold.core.store.export import step_row
    from llmscaffold.symbolic import relations, tower_height

    after_rels = relations(after)
    rec = StepRecord(
        run_id="test-set", session_index=k, step=0, state_before=state,
        relations_before=[Relation(kind=r[0], subject=r[1], object=r[2]) for r in rels],
        height_before=tower_height(state), decision=Decision(action=action), status=OutcomeStatus(status),
        state_after=after, relations_after=after_rels, height_after=tower_height(after), fell=fell,
        moved=list(moved), mode=mode,
    )
    t = Transition(state, tuple(rels), action, status, fell, rec.height_after,
                   frozenset((r.kind, r.subject, r.object) for r in after_rels), state.state_id)
    return t, step_row(rec)


def _label_symbolic(items, displacement: float, seed: int):
    from llmscaffold.symbolic import EffectModel

    model = EffectModel(displacement)
    for k, (state, rels, action) in enumerate(items):
        pred = model.predict(state, action)
        yield k, *_row(k, state, rels, action, pred.status.value, pred.state_after, bool(pred.fell),
                       pred.moved, "symbolic")


def _label_kinematic(items, displacement: float, seed: int):
    from llmscaffold.core.base.types import WorldConfig
    from llmscaffold.physics import World

    world = World(WorldConfig(objects=items[0][0].objects, displacement=displacement)) if items else None
    try:
        for k, (state, rels, action) in enumerate(items):
            world.load(state)
            out = world.execute(action, mode="kinematic", seed=int(np.random.SeedSequence([seed, k]).generate_state(1)[0]))
            try:
                yield k, *_row(k, state, rels, action, out.status.value, out.state_after, out.fell, out.moved,
                               "kinematic")
            except UserError:
                continue  # a settled scene the symbolic reading rejects (an object on the floor)
    finally:
        if world is not None:
            world.close()
