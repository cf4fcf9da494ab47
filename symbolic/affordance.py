"""What "best" maximises: a candidate's utility and the affordance it breaks, under the model's beliefs.

Moved below the policies (evals.scoring re-exports them) so the reference policies in core can
rank candidates the way the bench scores them.
"""

from __future__ import annotations

from typing import Any

from llmscaffold.core.base.types import Action, SceneState

from .beliefs import DEFAULT_BELIEFS, Beliefs

# Utility used to decide which candidates are "best": height gained, minus a penalty for an
# affordance violation (it costs the tower later even when it adds height now) and a small
# one for doing nothing.
VIOLATION_PENALTY = 2.0
NOOP_PENALTY = 0.5


def utility(gain: float, violation: str | None, noop: bool) -> float:
    """Height gained, less the violation and no-op penalties (what "best" maximises)."""
    return gain - (VIOLATION_PENALTY if violation else 0.0) - (NOOP_PENALTY if noop else 0.0)


def _stacks_after(state: SceneState) -> list[list[int]]:
    from .graph import SceneGraph

    return SceneGraph.from_state(state).stacks()


def affordance_violation(state: SceneState, action: Action, state_after: SceneState,
                         beliefs: Beliefs | None = None) -> str | None:
    """'on_sphere' (something put on a sphere), 'on_cone_apex' / 'on_lying_cone' /
    'on_lying_cylinder' (on a shape with no flat top), 'sphere_mid_tower' (a sphere capping a
    tower while cubes are left outside it, so it ends up mid-tower or blocks the tallest one), or None.

    A model that believes a shape carries (beliefs) sees no violation in putting things on it."""
    from .graph import SceneGraph

    beliefs = beliefs or DEFAULT_BELIEFS
    graph = SceneGraph.from_state(state)
    moving = graph.top_of(action.source)
    if action.position != "top":
        return None
    landing = graph.top_of(action.target)
    if landing == moving:
        return None
    if state.objects[landing].shape == "sphere":
        return None if beliefs.sphere_carries else "on_sphere"
    kind = _no_rest(state, landing)
    if kind and not ((kind == "on_cone_apex" and beliefs.cone_apex_carries)
                     or (kind == "on_lying_cylinder" and beliefs.lying_cylinder_carries)):
        return kind
    if state.objects[moving].shape == "sphere" and not beliefs.sphere_carries:
        for stack in _stacks_after(state_after):
            if moving in stack and len(stack) > 1:
                outside = [i for i, o in enumerate(state.objects) if o.shape == "cube" and i not in stack]
                if outside:
                    return "sphere_mid_tower"
    return None


def _no_rest(state: SceneState, i: int) -> str | None:
    """'on_cone_apex' or 'on_lying_cylinder' when object i offers no flat top, else None."""
    shape = state.objects[i].shape
    if shape not in ("cone", "cylinder"):
        return None
    from .geometry import rest_name

    rest = rest_name(state.objects[i], state.poses[i].orientation)
    if shape == "cone" and rest in ("upright", "side"):
        return "on_cone_apex" if rest == "upright" else "on_lying_cone"
    if shape == "cylinder" and rest == "lying":
        return "on_lying_cylinder"
    return None


def predicted_utility(model: Any, state: SceneState, action: Action) -> float:
    """The utility of an action by the effect model's prediction and its beliefs."""
    from .graph import tower_height

    pred = model.predict(state, action)
    violation = affordance_violation(state, action, pred.state_after, getattr(model, "beliefs", None))
    return utility(int(pred.heights) - tower_height(state), violation, bool(pred.noop))
