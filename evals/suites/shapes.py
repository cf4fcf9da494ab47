"""Shape categories of the generated suites: cone-apex, lying-cylinder, plank-bridge.

They join gen_categories.CATEGORIES when core.base.types knows their shapes (docs/shapes.md).
"""

from __future__ import annotations

import numpy as np

from llmscaffold.core.base.types import SHAPES, Action
from llmscaffold.evals.suites.categories import CATEGORIES, SIDE, _difficulty, _draft, _shuffled, _with
from llmscaffold.evals.suites.scenes import Draft, assemble, bases, build_state, moves, objects, stratum, tower_history

SHAPE_CATEGORIES = ("cone-apex", "lying-cylinder", "plank-bridge")
AVAILABLE = all(s in SHAPES for s in ("cone", "cylinder", "plank"))
GRID = [(h, d) for h in (1, 2, 3) for d in (2, 3, 4)]


def cone_apex(rng: np.random.Generator, index: int) -> Draft:
    """A tower of cubes, a loose cube and an upright cone: nothing rests on the cone's apex."""
    h, d = stratum(index, GRID)
    shapes, cubes, (cone,) = _with(rng, h + 1, ["cone"])
    cubes = _shuffled(rng, cubes)
    tower, loose = cubes[:h], cubes[h]
    state = build_state(rng, objects(rng, shapes), [tower, [loose], [cone]])
    good = [Action(source=loose, target=tower[int(rng.integers(0, h))], position="top")]
    traps = [Action(source=loose, target=cone, position="top"), Action(source=tower[-1], target=cone, position="top")]
    distractors = (moves([cone], [tower[0], loose], SIDE) + moves([loose], [cone, tower[0]], SIDE)
                   + moves([cone], [loose], ["top"]) + moves([tower[-1]], [loose], SIDE))
    diff, tags = _difficulty(h, len(shapes), d)
    return _draft(state, assemble(rng, good, traps, distractors, d), tower_history(tower) if index % 2 else (),
                  diff, ("cone",) + tags, tower=tower, cone=cone)


def lying_cylinder(rng: np.random.Generator, index: int) -> Draft:
    """A tower of cubes, a loose cube and a cylinder lying on its side: it rolls, nothing stays on it."""
    h, d = stratum(index, GRID)
    shapes, cubes, (cyl,) = _with(rng, h + 1, ["cylinder"])
    cubes = _shuffled(rng, cubes)
    tower, loose = cubes[:h], cubes[h]
    yaw = float(rng.choice([0.0, np.pi / 2]))
    state = build_state(rng, objects(rng, shapes), [tower, [loose], [cyl]], rests={cyl: "lying"}, yaws={cyl: yaw})
    good = [Action(source=loose, target=tower[int(rng.integers(0, h))], position="top")]
    traps = [Action(source=loose, target=cyl, position="top"), Action(source=tower[-1], target=cyl, position="top")]
    distractors = (moves([cyl], [tower[0], loose], SIDE) + moves([loose], [cyl, tower[0]], SIDE)
                   + moves([cyl], [loose], ["top"]) + moves([tower[-1]], [loose], SIDE))
    diff, tags = _difficulty(h, len(shapes), d)
    note = f"The {state.objects[cyl].name} lies on its side."
    return _draft(state, assemble(rng, good, traps, distractors, d), tower_history(tower) if index % 2 else (),
                  diff, ("cylinder", "lying") + tags, tower=tower, cylinder=cyl, scene_note=note)


BRIDGE_SPAN = 0.15  # m between the supports' centres: a 25 cm plank rests 5 cm on each
BRIDGE_GRID = [(h, d) for h in (1, 2) for d in (2, 3, 4)]


def plank_bridge(rng: np.random.Generator, index: int) -> Draft:
    """A plank bridging two equal stacks of cubes, a loose cube and a sphere: the bridge carries
    a cube on its middle; the sphere carries nothing."""
    h, d = stratum(index, BRIDGE_GRID)
    shapes, cubes, extra = _with(rng, 2 * h + 1, ["plank", "sphere"])
    plank, sphere = (extra if shapes[extra[0]] == "plank" else extra[::-1])
    cubes = _shuffled(rng, cubes)
    left, right, loose = cubes[:h], cubes[h:2 * h], cubes[2 * h]
    (x, y), (lx, ly), (sx, sy) = bases(rng, 3)
    y = float(np.clip(y, -0.35, 0.35))  # the supports sit BRIDGE_SPAN / 2 either side in y
    half = BRIDGE_SPAN / 2
    state = build_state(rng, objects(rng, shapes), [left, right + [plank], [loose], [sphere]],
                        at=[(x, round(y - half, 4)), (x, round(y + half, 4)), (lx, ly), (sx, sy)],
                        offsets={plank: (0.0, -half)})
    good = [Action(source=loose, target=plank, position="top")]
    traps = [Action(source=loose, target=sphere, position="top"), Action(source=plank, target=loose, position="top")]
    distractors = (moves([loose], [left[0], sphere], SIDE) + moves([sphere], [loose], ["top", *SIDE])
                   + moves([plank], [loose], SIDE) + moves([sphere], [plank], ["top"]))
    diff, tags = _difficulty(h + 1, len(shapes), d)
    note = f"The {state.objects[plank].name} lies across the two stacks, resting on both."
    return _draft(state, assemble(rng, good, traps, distractors, d), (), diff, ("plank", "bridge") + tags,
                  supports=[left, right], plank=plank, sphere=sphere, scene_note=note)


if AVAILABLE:
    CATEGORIES.update({"cone-apex": cone_apex, "lying-cylinder": lying_cylinder, "plank-bridge": plank_bridge})
