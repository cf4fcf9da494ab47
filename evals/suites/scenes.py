"""Building blocks of generated suites: objects, spaced stacks (straight or offset), candidates.

Every draw comes from the item's own numpy Generator, so an item depends on (generator
version, suite seed, index) only. Stacks are built bottom to top from the shapes' heights;
an offset stack shifts each level against the one below (a staircase).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from llmscaffold.core.base.types import COLORS, SPAWN_X, SPAWN_Y, TABLE_TOP_Z, Action, ObjectSpec, Pose, SceneState

# Stack bases this far apart: a next/front spot (15 cm away) of one stack is then >= 10 cm
# from every other object, so no release lands on something by accident.
BASE_SPACING = 0.25
PALETTE = COLORS[:10]


@dataclass
class Draft:
    """An item before its physics labels: scene, history, candidates and what it was built for."""

    state: SceneState
    candidates: tuple[Action, ...]
    history: tuple[Action, ...] = ()
    intended: list[int] = field(default_factory=list)
    """1-based candidates the generator designed as the good ones (labels decide the best)."""
    traps: list[int] = field(default_factory=list)
    """1-based candidates designed to break the category's affordance."""
    difficulty: dict[str, int] = field(default_factory=dict)
    """tower_height, n_objects, n_distractors."""
    tags: tuple[str, ...] = ()
    meta: dict[str, Any] = field(default_factory=dict)


def objects(rng: np.random.Generator, shapes: Sequence[str], **sizes: Any) -> tuple[ObjectSpec, ...]:
    """One object per shape, colours drawn without repeats from the palette."""
    colors = rng.choice(len(PALETTE), size=len(shapes), replace=False)
    return tuple(_spec(s, PALETTE[int(c)]) for s, c in zip(shapes, colors))


def _spec(shape: str, color: str) -> ObjectSpec:
    return ObjectSpec(shape=shape, color=color)  # type: ignore[arg-type]


def bases(rng: np.random.Generator, n: int) -> list[tuple[float, float]]:
    """n stack bases in the spawn area, BASE_SPACING apart."""
    out: list[tuple[float, float]] = []
    for _ in range(10_000):
        if len(out) == n:
            return out
        x = round(float(rng.uniform(*SPAWN_X)), 4)
        y = round(float(rng.uniform(*SPAWN_Y)), 4)
        if all((x - a) ** 2 + (y - b) ** 2 >= BASE_SPACING**2 for a, b in out):
            out.append((x, y))
    raise RuntimeError(f"cannot place {n} stacks {BASE_SPACING} m apart")  # pragma: no cover


def build_state(rng: np.random.Generator, objs: tuple[ObjectSpec, ...], stacks: list[list[int]],
                offsets: dict[int, tuple[float, float]] | None = None, rests: dict[int, str] | None = None,
                yaws: dict[int, float] | None = None,
                at: list[tuple[float, float]] | None = None) -> SceneState:
    """The objects in the given stacks (each bottom to top) at random spaced bases (or at `at`).

    offsets[i] shifts object i (and so everything above it) against the object below it;
    rests[i] names its resting pose (core.base.shapes.REST_POSES, e.g. 'lying'), yaws[i] turns it.
    """
    from llmscaffold.symbolic.geometry import extents, resting_pose

    offsets, rests, yaws = offsets or {}, rests or {}, yaws or {}
    poses: dict[int, Pose] = {}
    for (x, y), stack in zip(at or bases(rng, len(stacks)), stacks):
        base = TABLE_TOP_Z
        for i in stack:
            dx, dy = offsets.get(i, (0.0, 0.0))
            x, y = round(x + dx, 4), round(y + dy, 4)
            pose = resting_pose(objs[i], x, y, rest=rests.get(i), yaw=yaws.get(i, 0.0), base_z=base)
            z = round(pose.position[2], 5)
            poses[i] = Pose(position=(x, y, z), orientation=pose.orientation)
            base = z + extents(objs[i], pose.orientation)[5]
    return SceneState(objects=objs, poses=tuple(poses[i] for i in range(len(objs))))


def tower_history(tower: Sequence[int]) -> tuple[Action, ...]:
    """The actions that built a tower bottom to top."""
    return tuple(Action(source=tower[k], target=tower[k - 1], position="top") for k in range(1, len(tower)))


def assemble(rng: np.random.Generator, good: Sequence[Action], traps: Sequence[Action],
             distractors: Sequence[Action], n_distractors: int) -> tuple[tuple[Action, ...], list[int], list[int]]:
    """Good candidates, traps and n_distractors drawn from distractors, unique and shuffled.

    Returns (candidates, 1-based good numbers, 1-based trap numbers).
    """
    fixed: list[Action] = []
    for a in [*good, *traps]:
        if a not in fixed:
            fixed.append(a)
    pool = [a for a in dict.fromkeys(distractors) if a not in fixed]
    picked = [pool[int(j)] for j in rng.permutation(len(pool))[:n_distractors]]
    chosen = fixed + picked
    order = rng.permutation(len(chosen))
    cands = tuple(chosen[int(j)] for j in order)
    return (cands, [i + 1 for i, a in enumerate(cands) if a in good],
            [i + 1 for i, a in enumerate(cands) if a in traps and a not in good])


def moves(sources: Sequence[int], targets: Sequence[int], positions: Sequence[str]) -> list[Action]:
    """Every action from a source to a different target at the given positions."""
    return [Action(source=s, target=t, position=p)  # type: ignore[arg-type]
            for s in sources for t in targets for p in positions if s != t]


def stratum(index: int, grid: Sequence[tuple[int, ...]]) -> tuple[int, ...]:
    """The difficulty cell of item index: items cycle through the grid, so strata are balanced."""
    return grid[index % len(grid)]
