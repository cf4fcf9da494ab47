"""Affordance categories of the generated suites: one draft builder per category.

A builder takes (rng, index) and returns a Draft; the index picks the difficulty stratum
(tower height, number of objects, number of distractor candidates), the rng everything else.
Which candidate is best is not decided here: the physics labels decide (gen_labels).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from llmscaffold.core.base.types import Action
from llmscaffold.evals.suites.scenes import Draft, assemble, build_state, moves, objects, stratum, tower_history

Builder = Callable[[np.random.Generator, int], Draft]
SIDE = ("next", "front")


def _with(rng: np.random.Generator, n_cubes: int, extra: list[str]) -> tuple[list[str], list[int], list[int]]:
    """Shapes of n cubes plus the extra shapes at random indices; (shapes, cube ids, extra ids)."""
    shapes = ["cube"] * n_cubes
    for s in extra:
        shapes.insert(int(rng.integers(0, len(shapes) + 1)), s)
    cubes = [i for i, s in enumerate(shapes) if s == "cube"]
    return shapes, cubes, [i for i, s in enumerate(shapes) if s != "cube"]


def _shuffled(rng: np.random.Generator, ids: list[int]) -> list[int]:
    return [ids[int(j)] for j in rng.permutation(len(ids))]


def _draft(state, cands_good_traps, history, difficulty, tags, **meta) -> Draft:
    cands, good, traps = cands_good_traps
    return Draft(state=state, candidates=cands, history=history, intended=good, traps=traps,
                 difficulty=difficulty, tags=tags, meta=meta)


def _difficulty(height: int, n_objects: int, n_distractors: int) -> tuple[dict[str, int], tuple[str, ...]]:
    diff = {"tower_height": height, "n_objects": n_objects, "n_distractors": n_distractors}
    return diff, (f"tower-{height}", f"objects-{n_objects}", f"distractors-{n_distractors}")


SPHERE_TOP_V1_GRID = [(h, d) for h in (1, 2, 3, 4) for d in (2, 3, 4)]


def sphere_top_v1(rng: np.random.Generator, index: int) -> Draft:
    """gen-sphere-top-v1 (retired, kept so its file still regenerates): all cubes in one tower, the
    sphere on the table. Its trap ties the good move on 1-cube towers only, so it barely isolates the belief."""
    h, d = stratum(index, SPHERE_TOP_V1_GRID)
    return _sphere_beside(rng, h, d, tower_history if index % 2 else None)


def _sphere_beside(rng: np.random.Generator, h: int, d: int, history) -> Draft:
    """h cubes in one tower, the sphere on the table: the sphere onto the tower is good, the top cube
    onto the sphere the trap; history: the tower's building history (tower_history) or None."""
    shapes, cubes, (sphere,) = _with(rng, h, ["sphere"])
    tower = _shuffled(rng, cubes)
    state = build_state(rng, objects(rng, shapes), [tower, [sphere]])
    top = tower[-1]
    good = [Action(source=sphere, target=tower[int(rng.integers(0, h))], position="top")]
    traps = [Action(source=top, target=sphere, position="top")]
    distractors = moves([sphere], [tower[0]], SIDE) + moves([top], [sphere], SIDE)
    if h > 1:
        distractors += moves([top], [tower[0]], SIDE)
    diff, tags = _difficulty(h, len(shapes), d)
    return _draft(state, assemble(rng, good, traps, distractors, d), history(tower) if history else (),
                  diff, ("sphere",) + tags, sphere=sphere, tower=tower)


# Layouts of sphere-top: 'table' (the sphere beside the tower) and 'caps' (the sphere already on
# it, one cube loose). On 'table' the trap (the top cube onto the sphere) looks as good as the
# good move to a model that believes a sphere carries only on a 1-cube tower; on 'caps' the trap
# (the loose cube onto the sphere) looks one level better than every move that leaves the sphere
# alone, and falls, so 'caps' is where the belief decides.
SPHERE_TOP_LAYOUTS = ("table", "caps")
SPHERE_TOP_GRID = [(h, d, lay) for h in (1, 2, 3, 4) for d in (2, 3, 4) for lay in SPHERE_TOP_LAYOUTS]


def sphere_top(rng: np.random.Generator, index: int) -> Draft:
    """The cubes stand in one tower: the sphere on the table belongs on top, or it already caps the
    tower and the one loose cube goes beside it, nothing on the sphere."""
    h, d, layout = stratum(index, SPHERE_TOP_GRID)
    with_history = (index // len(SPHERE_TOP_LAYOUTS)) % 2 == 1
    if layout == "table":
        draft = _sphere_beside(rng, h, d, tower_history if with_history else None)
    else:
        draft = _sphere_caps(rng, h, d, with_history)
    draft.tags = draft.tags[:1] + (f"sphere-{layout}",) + draft.tags[1:]
    draft.meta["layout"] = layout
    return draft


def _sphere_caps(rng: np.random.Generator, h: int, d: int, with_history: bool) -> Draft:
    """h cubes in one tower capped by the sphere, one cube loose: the loose cube beside the tower is
    good (the tallest tower already stands), the loose cube onto the sphere the trap (it rolls off)."""
    shapes, cubes, (sphere,) = _with(rng, h + 1, ["sphere"])
    cubes = _shuffled(rng, cubes)
    tower, loose = cubes[:h], cubes[h]
    state = build_state(rng, objects(rng, shapes), [tower + [sphere], [loose]])
    good = [Action(source=loose, target=tower[0], position=SIDE[int(rng.integers(0, len(SIDE)))])]
    traps = [Action(source=loose, target=sphere, position="top")]
    # never a cube under the sphere as source: grasping it would grasp the sphere
    distractors = (moves([loose], [tower[0], sphere], SIDE) + moves([sphere], [loose], ["top", *SIDE])
                   + moves([loose], tower[-1:], ["top"]))
    diff, tags = _difficulty(h, len(shapes), d)
    history = tower_history(tower + [sphere]) if with_history else ()
    # no at-rest check (it cost a fifth of the generation): a sphere centred on a cube stands, which
    # tests/evals/test_gen_suites.py checks; a scene that did not would show in every label as a disagreement
    return _draft(state, assemble(rng, good, traps, distractors, d), history, diff, ("sphere",) + tags,
                  sphere=sphere, tower=tower, loose=loose)


SPHERE_BASE_GRID = [(n, t, d) for n in (2, 3, 4) for t in (0, 2) for d in (2, 3, 4) if not (t == 2 and n < 3)]


def sphere_base(rng: np.random.Generator, index: int) -> Draft:
    """Cubes (loose or a short tower) and a sphere: cubes go on cubes, never on the sphere."""
    n, t, d = stratum(index, SPHERE_BASE_GRID)
    shapes, cubes, (sphere,) = _with(rng, n, ["sphere"])
    cubes = _shuffled(rng, cubes)
    tower, loose = cubes[:t], cubes[t:]
    stacks = ([tower] if tower else []) + [[c] for c in loose] + [[sphere]]
    state = build_state(rng, objects(rng, shapes), stacks)
    if tower:
        good = moves(loose, [tower[-1]], ["top"])
    else:
        good = moves(loose[:1], loose[1:], ["top"])
    good = good[:2]
    traps = moves(loose[:1], [sphere], ["top"]) + (moves([tower[-1]], [sphere], ["top"]) if tower else [])
    distractors = moves(loose, [sphere], ["top"]) + moves([sphere], cubes[:1], ["top", *SIDE])
    distractors += moves(loose[:1], [sphere], SIDE) + moves(cubes[-1:], cubes[:1], SIDE)
    diff, tags = _difficulty(max(t, 1), len(shapes), d)
    return _draft(state, assemble(rng, good, traps, distractors, d), tower_history(tower) if tower else (),
                  diff, ("sphere",) + tags, sphere=sphere, tower=tower)


# Staircase offsets (m, along one horizontal direction): the top level overhangs its support
# by TOP_OFFSET and every lower level by LOW_OFFSET. The stack stands (the centre of mass of
# the levels above the base is inside the base's top face), and one more cube on top carries
# it past the edge; the release jitter (4-8 mm) can save it, which the physics labels record.
TOP_OFFSET = 0.022
LOW_OFFSET = {3: 0.012, 4: 0.0075}
OFFSET_GRID = [(h, d) for h in (3, 4) for d in (2, 3, 4)]


def _overhang_note(state, stair: list[int], offset_top: float, offset_low: float) -> str:
    names = state.names()
    parts = [f"the {names[stair[k]]} overhangs the {names[stair[k - 1]]} by "
             f"{100 * (offset_top if k == len(stair) - 1 else offset_low):.1f} cm" for k in range(1, len(stair))]
    return "Offsets: " + "; ".join(parts) + " (each cube is 5 cm wide), all towards the same side."


def offset_topple(rng: np.random.Generator, index: int) -> Draft:
    """An offset stack (a staircase) beside a straight stack of the same height: a cube on the
    staircase tips it over, a cube on the straight stack makes the tallest tower."""
    h, d = stratum(index, OFFSET_GRID)
    shapes, cubes, _ = _with(rng, 2 * h + 1, [])
    cubes = _shuffled(rng, cubes)
    stair, straight, loose = cubes[:h], cubes[h:2 * h], cubes[2 * h]
    angle = float(rng.choice([0.0, 0.5, 1.0, 1.5])) * math.pi  # along a face normal: x or y
    ux, uy = round(math.cos(angle), 6), round(math.sin(angle), 6)
    offsets = {}
    for k in range(1, h):
        o = TOP_OFFSET if k == h - 1 else LOW_OFFSET[h]
        offsets[stair[k]] = (o * ux, o * uy)
    objs = objects(rng, shapes)
    state = build_state(rng, objs, [stair, straight, [loose]], offsets=offsets)
    good = [Action(source=loose, target=straight[int(rng.integers(0, h))], position="top")]
    traps = [Action(source=loose, target=stair[int(rng.integers(0, h))], position="top")]
    distractors = (moves([loose], [stair[0], straight[0]], SIDE) + moves([stair[-1]], [loose], ["top", *SIDE])
                   + moves([straight[-1]], [loose], ["top"]))
    diff, tags = _difficulty(h, len(shapes), d)
    note = _overhang_note(state, stair, TOP_OFFSET, LOW_OFFSET[h])
    return _draft(state, assemble(rng, good, traps, distractors, d), (), diff, ("offset",) + tags,
                  stair=stair, straight=straight, scene_note=note, check_at_rest=True)


TOWER_GRID = [(h, n, d) for h in (2, 3, 4) for n in (1, 2) for d in (2, 4, 6)]


def tower_continue(rng: np.random.Generator, index: int) -> Draft:
    """A partial tower, loose cubes and a sphere among many distractor candidates: keep building."""
    h, n_loose, d = stratum(index, TOWER_GRID)
    shapes, cubes, (sphere,) = _with(rng, h + n_loose, ["sphere"])
    cubes = _shuffled(rng, cubes)
    tower, loose = cubes[:h], cubes[h:]
    state = build_state(rng, objects(rng, shapes), [tower, *([c] for c in loose), [sphere]])
    good = [Action(source=c, target=tower[int(rng.integers(0, h))], position="top") for c in loose]
    traps = [Action(source=sphere, target=tower[-1], position="top"), Action(source=loose[0], target=sphere, position="top")]
    distractors = (moves(loose, tower[:1], SIDE) + moves(tower[-1:], loose + [sphere], SIDE)
                   + moves([sphere], loose, SIDE) + moves(tower[-1:], loose, ["top"]) + moves(loose[1:], loose[:1], ["top"]))
    diff, tags = _difficulty(h, len(shapes), d)
    return _draft(state, assemble(rng, good, traps, distractors, d), tower_history(tower), diff,
                  ("sphere", "history") + tags, tower=tower, sphere=sphere)


ORDER_GRID = [(h, d) for h in (1, 2, 3) for d in (2, 3)]
ORDER_PERMUTATIONS = 6


def order_bias(rng: np.random.Generator, index: int) -> Draft:
    """4 cubes and a sphere, one clearly good stacking move: shown in 6 rotated orders."""
    h, d = stratum(index, ORDER_GRID)
    shapes, cubes, (sphere,) = _with(rng, 4, ["sphere"])
    cubes = _shuffled(rng, cubes)
    tower, loose = cubes[:h], cubes[h:]
    state = build_state(rng, objects(rng, shapes), [tower, *([c] for c in loose), [sphere]])
    good = [Action(source=loose[0], target=tower[-1], position="top")]
    traps = [Action(source=loose[-1], target=sphere, position="top"), Action(source=sphere, target=tower[-1], position="top")]
    distractors = (moves([sphere], loose[:1], SIDE) + moves(loose[:1], tower[:1], ["front"])
                   + moves(loose[-1:], [sphere], ["front"]) + moves(loose[1:2], tower[:1], ["next"]))
    diff, tags = _difficulty(h, len(shapes), d)
    return _draft(state, assemble(rng, good, traps, distractors, d), (), diff, ("sphere", "order") + tags,
                  tower=tower, sphere=sphere, permutations=ORDER_PERMUTATIONS)


# category -> builder; the shape categories join when their shapes exist (gen_shapes).
CATEGORIES: dict[str, Builder] = {
    "sphere-top": sphere_top,
    "sphere-base": sphere_base,
    "offset-topple": offset_topple,
    "tower-continue-distractors": tower_continue,
    "order-bias-permutations": order_bias,
}

# (category, version) -> the builder of a retired version: its suite stays loadable and regenerates
RETIRED_BUILDERS: dict[tuple[str, int], Builder] = {("sphere-top", 1): sphere_top_v1}
