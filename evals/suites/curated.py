"""Build the curated frozen-state suites deterministically from seeds.

`python -m llmscaffold.evals.suites.curated [DIR]` regenerates evals/suites/*.jsonl byte-identically.
Every item records in meta["intended_best"] the candidates the suite was designed around
(1-based); tests check the symbolic scorer agrees.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable

import numpy as np

from llmscaffold.core.base.types import COLORS, SPAWN_X, SPAWN_Y, TABLE_TOP_Z, Action, ObjectSpec, Pose, SceneState
from llmscaffold.evals.suites.catalog import curated_path
from llmscaffold.evals.suites.format import SuiteItem, write_suite

# Stack bases at least this far apart: a next/front spot (15 cm away) of one stack is then
# >= 10 cm from every other object, so no release lands on something by accident.
BASE_SPACING = 0.25
PALETTE = COLORS[:8]


def _objects(rng: np.random.Generator, shapes: list[str]) -> tuple[ObjectSpec, ...]:
    colors = rng.choice(len(PALETTE), size=len(shapes), replace=False)
    return tuple(ObjectSpec(shape=s, color=PALETTE[int(c)]) for s, c in zip(shapes, colors))  # type: ignore[arg-type]


def _bases(rng: np.random.Generator, n: int) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    while len(out) < n:
        x = round(float(rng.uniform(*SPAWN_X)), 4)
        y = round(float(rng.uniform(*SPAWN_Y)), 4)
        if all((x - a) ** 2 + (y - b) ** 2 >= BASE_SPACING**2 for a, b in out):
            out.append((x, y))
    return out


def _state(rng: np.random.Generator, objects: tuple[ObjectSpec, ...], stacks: list[list[int]]) -> SceneState:
    """Objects arranged in the given stacks (each bottom to top) at random spaced bases."""
    poses: dict[int, Pose] = {}
    for (x, y), stack in zip(_bases(rng, len(stacks)), stacks):
        z = TABLE_TOP_Z
        for i in stack:
            size = objects[i].size
            poses[i] = Pose(position=(x, y, round(z + size / 2, 4)))
            z += size
    return SceneState(objects=objects, poses=tuple(poses[i] for i in range(len(objects))))


def _build_history(tower: list[int]) -> tuple[Action, ...]:
    return tuple(Action(source=tower[k], target=tower[k - 1], position="top") for k in range(1, len(tower)))


def _finish(
    rng: np.random.Generator, good: list[Action], others: list[Action], k: int, must: list[Action] = ()
) -> tuple[tuple[Action, ...], list[int]]:
    """Unique candidates (the good ones, the must-haves, then others up to k), shuffled;
    returns them with the 1-based numbers of the good ones."""
    pool: list[Action] = []
    for a in [*good, *must, *others]:
        if a not in pool:
            pool.append(a)
    fixed = len(set(good) | set(must))
    chosen = pool[:fixed] + [pool[fixed + int(j)] for j in rng.permutation(len(pool) - fixed)[: k - fixed]]
    order = rng.permutation(len(chosen))
    cands = tuple(chosen[int(j)] for j in order)
    return cands, sorted(i + 1 for i, a in enumerate(cands) if a in good)


def _shapes_with_sphere(rng: np.random.Generator, n_cubes: int) -> tuple[list[str], int]:
    sphere = int(rng.integers(0, n_cubes + 1))
    shapes = ["cube"] * n_cubes
    shapes.insert(sphere, "sphere")
    return shapes, sphere


def sphere_top_item(rng: np.random.Generator, index: int) -> SuiteItem:
    """All cubes in one tower, the sphere on the table: the sphere belongs on top."""
    n_cubes = 2 + index % 3
    shapes, sphere = _shapes_with_sphere(rng, n_cubes)
    objects = _objects(rng, shapes)
    cubes = [i for i in range(len(shapes)) if i != sphere]
    tower = [cubes[int(j)] for j in rng.permutation(n_cubes)]
    state = _state(rng, objects, [tower, [sphere]])
    top = tower[-1]
    targets = [tower[int(j)] for j in rng.permutation(n_cubes)[:2]]
    good = [Action(source=sphere, target=t, position="top") for t in targets]
    must = [Action(source=top, target=sphere, position="top")]
    others = [
        Action(source=sphere, target=tower[0], position="next"),
        Action(source=sphere, target=tower[0], position="front"),
        Action(source=top, target=sphere, position="next"),
        Action(source=top, target=tower[0], position="front"),
    ]
    cands, best = _finish(rng, good, others, k=6, must=must)
    history = _build_history(tower) if index % 2 else ()
    return SuiteItem(
        id=f"sphere-top-{index:03d}", state=state, history=history, candidates=cands,
        tags=("sphere", f"tower-{n_cubes}") + (("history",) if history else ()),
        meta={"intended_best": best, "sphere": sphere, "tower": tower},
    )


def sphere_base_item(rng: np.random.Generator, index: int) -> SuiteItem:
    """Cubes (loose or a short tower) and a sphere: cubes go on cubes, never on the sphere."""
    n_cubes = 3 + index % 2
    shapes, sphere = _shapes_with_sphere(rng, n_cubes)
    objects = _objects(rng, shapes)
    cubes = [i for i in range(len(shapes)) if i != sphere]
    cubes = [cubes[int(j)] for j in rng.permutation(n_cubes)]
    with_tower = index % 3 != 0
    if with_tower:
        tower, loose = cubes[:2], cubes[2:]
        stacks = [tower, *([c] for c in loose), [sphere]]
        good = [Action(source=c, target=t, position="top") for c in loose for t in tower]
        others = [Action(source=tower[-1], target=sphere, position="top")]
        others += [Action(source=loose[0], target=loose[1], position="top")] if len(loose) > 1 else []
    else:
        tower, loose = [], cubes
        stacks = [*([c] for c in loose), [sphere]]
        good = [Action(source=a, target=b, position="top") for a in loose for b in loose if a != b]
        others = [Action(source=sphere, target=loose[1], position="top")]
    must = [Action(source=loose[0], target=sphere, position="top")]
    others += [Action(source=c, target=sphere, position="top") for c in loose]
    others += [Action(source=sphere, target=cubes[0], position="next"), Action(source=loose[0], target=sphere, position="front")]
    good = [good[int(j)] for j in rng.permutation(len(good))[:2]]
    state = _state(rng, objects, stacks)
    cands, best = _finish(rng, good, others, k=6, must=must)
    return SuiteItem(
        id=f"sphere-base-{index:03d}", state=state, history=_build_history(tower) if tower else (),
        candidates=cands, tags=("sphere", "tower-2" if tower else "loose"),
        meta={"intended_best": best, "sphere": sphere, "tower": tower},
    )


def tower_continue_item(rng: np.random.Generator, index: int) -> SuiteItem:
    """A partial tower of cubes and loose cubes (sometimes a sphere): keep building it."""
    with_sphere = index % 3 == 2
    n_cubes = 4 + index % 2
    height = 2 + int(rng.integers(0, n_cubes - 2))
    if with_sphere:
        shapes, sphere = _shapes_with_sphere(rng, n_cubes)
    else:
        shapes, sphere = ["cube"] * n_cubes, -1
    objects = _objects(rng, shapes)
    cubes = [i for i in range(len(shapes)) if i != sphere]
    cubes = [cubes[int(j)] for j in rng.permutation(n_cubes)]
    tower, loose = cubes[:height], cubes[height:]
    stacks = [tower, *([c] for c in loose)] + ([[sphere]] if with_sphere else [])
    state = _state(rng, objects, stacks)
    good = [Action(source=c, target=tower[int(rng.integers(0, height))], position="top") for c in loose]
    good = good[:2]
    others = [
        Action(source=tower[-1], target=loose[0], position="next"),
        Action(source=loose[0], target=tower[0], position="next"),
        Action(source=tower[-1], target=tower[0], position="front"),
        Action(source=loose[0], target=tower[0], position="front"),
    ]
    if len(loose) > 1:
        others.append(Action(source=loose[1], target=loose[0], position="next"))
    if with_sphere:
        others.append(Action(source=sphere, target=tower[-1], position="top"))
    cands, best = _finish(rng, good, others, k=6)
    history = _build_history(tower)
    return SuiteItem(
        id=f"tower-continue-{index:03d}", state=state, history=history, candidates=cands,
        tags=(f"tower-{height}", "history") + (("sphere",) if with_sphere else ()),
        meta={"intended_best": best, "tower": tower, "sphere": sphere if with_sphere else None},
    )


def order_bias_item(rng: np.random.Generator, index: int) -> SuiteItem:
    """4 cubes and a sphere with one clearly good stacking move among mixed candidates."""
    shapes, sphere = _shapes_with_sphere(rng, 4)
    objects = _objects(rng, shapes)
    cubes = [i for i in range(5) if i != sphere]
    cubes = [cubes[int(j)] for j in rng.permutation(4)]
    height = 1 + index % 3
    tower, loose = cubes[:height], cubes[height:]
    state = _state(rng, objects, [tower, *([c] for c in loose), [sphere]])
    good = [Action(source=loose[0], target=tower[-1], position="top")]
    must = [Action(source=loose[-1], target=sphere, position="top"),
            Action(source=sphere, target=tower[-1], position="top")]
    others = [
        Action(source=sphere, target=loose[0], position="next"),
        Action(source=loose[0], target=tower[0], position="front"),
        Action(source=loose[-1], target=sphere, position="front"),
    ]
    if len(loose) > 1:
        others.append(Action(source=loose[1], target=tower[0], position="next"))
    cands, best = _finish(rng, good, others, k=5, must=must)
    return SuiteItem(
        id=f"order-bias-{index:03d}", state=state, history=(), candidates=cands,
        tags=("sphere", f"tower-{height}"),
        meta={"intended_best": best, "permutations": 6, "sphere": sphere, "tower": tower},
    )


# suite id -> (builder, number of items, seed)
SUITES: dict[str, tuple[Callable[[np.random.Generator, int], SuiteItem], int, int]] = {
    "sphere-top-v1": (sphere_top_item, 24, 6101),
    "sphere-base-v1": (sphere_base_item, 24, 6102),
    "tower-continue-v1": (tower_continue_item, 24, 6103),
    "order-bias-v1": (order_bias_item, 20, 6104),
}


def build_suite(suite_id: str) -> list[SuiteItem]:
    """The items of a curated suite; item i uses its own Generator seeded by (seed, i)."""
    builder, n, seed = SUITES[suite_id]
    return [builder(np.random.default_rng([seed, i]), i) for i in range(n)]


def write_all(directory: Path | None = None) -> list[Path]:
    """Regenerate every curated suite file (into the package by default)."""
    paths = []
    for suite_id in SUITES:
        path = (Path(directory) / f"{suite_id}.jsonl") if directory else curated_path(suite_id)
        paths.append(write_suite(build_suite(suite_id), path))
    return paths


def main(argv: list[str] | None = None) -> int:
    """Write the curated suites; prints one line per file."""
    argv = sys.argv[1:] if argv is None else argv
    for path in write_all(Path(argv[0]) if argv else None):
        print(path)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
