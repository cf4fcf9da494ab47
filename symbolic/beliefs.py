"""Beliefs of the effect model: the affordance rules it holds, one switch each, for knowledge ablations.

EffectModel() holds every rule (DEFAULT_BELIEFS) and predicts exactly as before. An ablated
model (EffectModel(beliefs=ABLATIONS["sphere"])) predicts the same except where its switched
rule decides a top placement; there it believes:

- sphere_carries: a sphere carries what is put on it (it stays on top, centred);
- cone_apex_carries: an upright cone's apex carries what is put on it;
- lying_cylinder_carries: a cylinder lying on its side is a stable base;
- bridge_carries False: a plank (a bridge) carries nothing (what is put on it falls beside);
- offsets_topple False: nothing put on a flat top topples or tips off (offset stacks never fall);
- tallest_carries False: a tallest stack takes nothing more (what is put on it falls beside),
  so the oracle over this model never builds on the tallest stack.

The believed outcome is one of two: the placed object stays on the landing object's top, or it
falls to the table beside the column (the same spot rule as symbolic/falls.py). Everything else
(grasp, reach, next/front, what is not switched) is the full model's own prediction.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from llmscaffold.core.base.types import Action, OutcomeStatus, Pose, SceneState


@dataclass(frozen=True)
class Beliefs:
    """Which affordance rules the effect model holds (the defaults: all of them, as physics has it)."""

    sphere_carries: bool = False
    """Believe a sphere carries what is put on it (physics: it rolls off)."""
    cone_apex_carries: bool = False
    """Believe an upright cone's apex carries what is put on it."""
    lying_cylinder_carries: bool = False
    """Believe a lying cylinder is a stable base."""
    bridge_carries: bool = True
    """Believe a plank lying across supports carries what is put on it (False: it carries nothing)."""
    offsets_topple: bool = True
    """Believe an offset stack topples and an edge placement tips off (False: nothing topples)."""
    tallest_carries: bool = True
    """Believe a tallest stack takes one more object (False: it takes nothing more)."""

    def key(self) -> tuple[bool, ...]:
        """The switches as a tuple (hashable, for cache keys and records)."""
        return tuple(getattr(self, f.name) for f in fields(self))

    def describe(self) -> str:
        """'default', or the switched rules by name."""
        changed = [f.name for f in fields(self) if getattr(self, f.name) != f.default]
        return ", ".join(f"{n}={getattr(self, n)}" for n in changed) or "default"


DEFAULT_BELIEFS = Beliefs()

ABLATIONS: dict[str, Beliefs] = {
    "sphere": Beliefs(sphere_carries=True),
    "cone": Beliefs(cone_apex_carries=True),
    "lying": Beliefs(lying_cylinder_carries=True),
    "bridge": Beliefs(bridge_carries=False),
    "topple": Beliefs(offsets_topple=False),
    "order": Beliefs(tallest_carries=False),
}
"""Knowledge ablations by name: the full beliefs with one rule switched (oracle-no-<name>)."""

_FLAT = ("cube", "tallbox", "plank")


def _rest(state: SceneState, i: int) -> str | None:
    from .geometry import rest_name

    return rest_name(state.objects[i], state.poses[i].orientation)


def believed(model: Any, state: SceneState, action: Action, pred: Any) -> Any:
    """The prediction of an ablated model: `pred` (the full model's), or the believed outcome
    where the model's switched rule decides this top placement."""
    b = model.beliefs
    if action.position != "top" or pred.status is not OutcomeStatus.ok:
        return pred
    from .graph import SceneGraph

    graph = SceneGraph.from_state(state, model.displacement)
    g, land = graph.top_of(action.source), graph.top_of(action.target)
    if land == g:
        return pred
    shape = state.objects[land].shape
    carried = ((b.sphere_carries and shape == "sphere")
               or (b.cone_apex_carries and shape == "cone" and _rest(state, land) == "upright")
               or (b.lying_cylinder_carries and shape == "cylinder" and _rest(state, land) == "lying"))
    flat = shape in _FLAT or (shape == "cylinder" and _rest(state, land) != "lying")
    if (carried or (not b.offsets_topple and flat)) and pred.fell:
        return _stays(model, state, action, g, land)
    if not b.bridge_carries and shape == "plank" and len(_supports(graph, land)) > 1:
        return _falls(model, state, g, land)
    if not b.tallest_carries and graph.heights()[land] == graph.tower_height():
        return _falls(model, state, g, land)
    return pred


def _supports(graph: Any, i: int) -> list[int]:
    """What object i rests on (a bridge rests on two)."""
    return [r.object for r in graph.relations() if r.kind == "on" and r.subject == i]


def _prediction(model: Any, state: SceneState, after: SceneState, g: int, fell: bool) -> Any:
    from .cache import read
    from .prediction import Prediction

    d = model.displacement
    before = read(state, d)[1]
    return Prediction(after, (g,), fell, OutcomeStatus.ok, g, before, read(after, d)[1], displacement=d)


def _stays(model: Any, state: SceneState, action: Action, g: int, land: int) -> Any:
    """g rests on land's top at the release point (the target's centre), nothing else moves."""
    from .geometry import extents

    lp, tp, gp = state.poses[land], state.poses[action.target], state.poses[g]
    top = lp.position[2] + extents(state.objects[land], lp.orientation)[5]
    z = top + extents(state.objects[g], gp.orientation)[4] + 1e-4
    poses = list(state.poses)
    poses[g] = Pose(position=(tp.position[0], tp.position[1], z), orientation=gp.orientation)
    return _prediction(model, state, SceneState(objects=state.objects, poses=tuple(poses)), g, False)


def _falls(model: Any, state: SceneState, g: int, land: int) -> Any:
    """g falls to the table beside land's column (where falls.py puts what falls off a sphere)."""
    from .cache import read
    from .falls import _drop_beside

    lay, ana = read(state, model.displacement)
    nx, ny, nz = list(lay.x), list(lay.y), list(lay.z)
    column = ana.base_of(land)
    _drop_beside(lay, [g], lay.x[column], lay.y[column], 0.0, 0.0, nx, ny, nz, model.displacement)
    poses = list(state.poses)
    poses[g] = Pose(position=(nx[g], ny[g], nz[g]), orientation=state.poses[g].orientation)
    return _prediction(model, state, SceneState(objects=state.objects, poses=tuple(poses)), g, True)
