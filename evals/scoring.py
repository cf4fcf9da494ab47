"""Score a chosen action by its consequence: height gained, stability, affordances, no-op.

Each candidate of an item is scored once by the symbolic effect model; a model's answer is
then a lookup. With physics verification the chosen action is re-executed in PyBullet
(kinematic mode) from the frozen poses, memoised per (state, action).
"""

from __future__ import annotations

from typing import Any, Callable

from llmscaffold.core.types import Action, SceneState

# Utility used to decide which candidates are "best": height gained, minus a penalty for an
# affordance violation (it costs the tower later even when it adds height now) and a small
# one for doing nothing.
VIOLATION_PENALTY = 2.0
NOOP_PENALTY = 0.5

Consequence = dict[str, Any]


def _effect_model(displacement: float | None = None):
    from llmscaffold.symbolic import EffectModel

    return EffectModel() if displacement is None else EffectModel(displacement=displacement)


def _stacks_after(state: SceneState) -> list[list[int]]:
    from llmscaffold.symbolic import SceneGraph

    return SceneGraph.from_state(state).stacks()


def affordance_violation(state: SceneState, action: Action, state_after: SceneState) -> str | None:
    """'on_sphere' (something put on a sphere), 'sphere_mid_tower' (a sphere capping a tower
    while cubes are left outside it, so it ends up mid-tower or blocks the tallest one), or None."""
    from llmscaffold.symbolic import SceneGraph

    graph = SceneGraph.from_state(state)
    moving = graph.top_of(action.source)
    if action.position != "top":
        return None
    landing = graph.top_of(action.target)
    if landing == moving:
        return None
    if state.objects[landing].shape == "sphere":
        return "on_sphere"
    if state.objects[moving].shape == "sphere":
        for stack in _stacks_after(state_after):
            if moving in stack and len(stack) > 1:
                outside = [i for i, o in enumerate(state.objects) if o.shape == "cube" and i not in stack]
                if outside:
                    return "sphere_mid_tower"
    return None


def consequence(state: SceneState, action: Action, model: Any = None) -> Consequence:
    """What the action does by the symbolic effect model (a JSON-ready dict)."""
    from llmscaffold.symbolic import tower_height

    model = model or _effect_model()
    before = tower_height(state)
    pred = model.predict(state, action)
    after = int(pred.heights)  # the tallest tower standing afterwards
    violation = affordance_violation(state, action, pred.state_after)
    utility = (after - before) - (VIOLATION_PENALTY if violation else 0.0) - (NOOP_PENALTY if pred.noop else 0.0)
    status = getattr(pred.status, "value", pred.status)
    return {
        "height_before": before,
        "height_after": after,
        "height_gain": after - before,
        "fell": bool(pred.fell),
        "stable": not bool(pred.fell),
        "noop": bool(pred.noop),
        "status": str(status),
        "affordance": violation,
        "affordance_violation": violation is not None,
        "utility": utility,
    }


class ItemScorer:
    """Consequences of every candidate of one item; scores a 1-based choice by lookup."""

    def __init__(self, state: SceneState, candidates: tuple[Action, ...] | list[Action], model: Any = None):
        self.state = state
        self.candidates = tuple(candidates)
        model = model or _effect_model()
        self.consequences = [consequence(state, a, model) for a in self.candidates]
        self.best_utility = max(c["utility"] for c in self.consequences)
        self.best = tuple(i + 1 for i, c in enumerate(self.consequences) if c["utility"] == self.best_utility)
        """1-based numbers of the candidates with the best utility."""

    def score(self, choice_index: int | None) -> dict[str, Any]:
        """The score of choosing candidate `choice_index` (1-based); None = no parsable choice."""
        if choice_index is None or not 1 <= choice_index <= len(self.candidates):
            return {"parse_ok": False, "choice_index": choice_index, "best": list(self.best)}
        c = self.consequences[choice_index - 1]
        return {
            "parse_ok": True,
            "choice_index": choice_index,
            "action": self.candidates[choice_index - 1].model_dump(),
            **c,
            "best_utility": self.best_utility,
            "regret": self.best_utility - c["utility"],
            "hit": choice_index in self.best,
            "best": list(self.best),
        }


class PhysicsVerifier:
    """Re-executes actions in PyBullet (kinematic mode) from frozen poses; memoised.

    One world is kept and rebuilt for each state: a fresh PyBullet client per state costs
    about as much again as the rebuild and the action together, and the outcome is the same
    (tests/evals/test_scoring.py compares both ways).
    """

    def __init__(self, mode: str = "kinematic", world_factory: Callable[[SceneState], Any] | None = None,
                 reuse: bool = True):
        self.mode = mode
        self._factory = world_factory
        self._reuse = reuse and world_factory is None
        self._world: Any = None
        self._memo: dict[tuple[str, str], dict[str, Any]] = {}
        self.executed = 0

    def _execute(self, state: SceneState, action: Action) -> Any:
        if self._factory is not None or not self._reuse:
            if self._factory is not None:
                world = self._factory(state)
            else:
                from llmscaffold.physics import World

                world = World.from_state(state)
            try:
                return world.execute(action, self.mode)
            finally:
                world.close()
        if self._world is None:
            from llmscaffold.physics import World

            self._world = World.from_state(state)
        else:
            self._world.load(state)
        return self._world.execute(action, self.mode)

    def verify(self, state: SceneState, action: Action, symbolic: Consequence | None = None) -> dict[str, Any]:
        """Physics outcome of the action, and whether it agrees with the symbolic prediction."""
        key = (state.state_id, action.model_dump_json())
        if key not in self._memo:
            from llmscaffold.symbolic import tower_height

            outcome = self._execute(state, action)
            self.executed += 1
            before = tower_height(state)
            after = tower_height(outcome.state_after)
            self._memo[key] = {
                "status": str(getattr(outcome.status, "value", outcome.status)),
                "height_after": after,
                "height_gain": after - before,
                "fell": bool(outcome.fell),
                "stable": not bool(outcome.fell),
            }
        out = dict(self._memo[key])
        if symbolic is not None:
            out["agrees"] = out["height_after"] == symbolic.get("height_after") and out["fell"] == symbolic.get("fell")
        return out

    def close(self) -> None:
        """Release the PyBullet client, if one was started."""
        if self._world is not None:
            self._world.close()
            self._world = None

    def __enter__(self) -> "PhysicsVerifier":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

