"""Score a chosen action by its consequence: height gained, stability, affordances, no-op.

Each candidate of an item is scored once by the symbolic effect model; a model's answer is
then a lookup. With physics verification the chosen action is re-executed in PyBullet
(kinematic mode) from the frozen poses, memoised per (state, action).
"""

from __future__ import annotations

from typing import Any, Callable

from llmscaffold.core.base.types import Action, SceneState

from llmscaffold.symbolic.affordance import (  # noqa: F401  (their home is symbolic; names kept here)
    NOOP_PENALTY, VIOLATION_PENALTY, affordance_violation, utility,
)

Consequence = dict[str, Any]


def label_utility(height_before: int, label: dict[str, Any]) -> float:
    """The utility of a candidate by its physics label (generated suites)."""
    phys = label["physics"]
    return utility(phys["height_after"] - height_before, label.get("affordance"), bool(phys["noop"]))


def _effect_model(displacement: float | None = None):
    from llmscaffold.symbolic import EffectModel

    return EffectModel() if displacement is None else EffectModel(displacement=displacement)


def consequence(state: SceneState, action: Action, model: Any = None) -> Consequence:
    """What the action does by the symbolic effect model (a JSON-ready dict)."""
    from llmscaffold.symbolic import tower_height

    model = model or _effect_model()
    before = tower_height(state)
    pred = model.predict(state, action)
    after = int(pred.heights)  # the tallest tower standing afterwards
    violation = affordance_violation(state, action, pred.state_after, getattr(model, "beliefs", None))
    value = utility(after - before, violation, bool(pred.noop))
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
        "utility": value,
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


class LabelledScorer(ItemScorer):
    """The scorer of a generated item: consequences from its physics labels (the symbolic
    prediction kept beside them), best by physics utility, the item's disagreement flag."""

    def __init__(self, state: SceneState, candidates: tuple[Action, ...] | list[Action], meta: dict[str, Any]):
        self.state = state
        self.candidates = tuple(candidates)
        before = int(meta["height_before"])
        self.consequences = [_labelled(before, lab) for lab in meta["labels"]]
        self.best_utility = max(c["utility"] for c in self.consequences)
        self.best = tuple(i + 1 for i, c in enumerate(self.consequences) if c["utility"] == self.best_utility)
        self.extra = {"category": meta.get("category"), "disagreement": bool(meta.get("disagreement")),
                      "difficulty": meta.get("difficulty")}

    def score(self, choice_index: int | None) -> dict[str, Any]:
        return {**super().score(choice_index), **self.extra}


def _labelled(before: int, label: dict[str, Any]) -> Consequence:
    phys, sym = label["physics"], label["symbolic"]
    violation = label.get("affordance")
    return {
        "height_before": before,
        "height_after": phys["height_after"],
        "height_gain": phys["height_after"] - before,
        "fell": phys["fell"],
        "stable": not phys["fell"],
        "noop": phys["noop"],
        "status": phys["status"],
        "affordance": violation,
        "affordance_violation": violation is not None,
        "utility": label_utility(before, label),
        "symbolic": {"height_after": sym["height_after"], "fell": sym["fell"], "agrees": label["agrees"]},
    }


def scorer_for(state: SceneState, candidates: tuple[Action, ...], meta: dict[str, Any], model: Any = None) -> ItemScorer:
    """A LabelledScorer for an item with physics labels, else the symbolic ItemScorer."""
    if meta.get("labels") and len(meta["labels"]) == len(candidates):
        return LabelledScorer(state, candidates, meta)
    return ItemScorer(state, candidates, model)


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



MIN_REASONING_WORDS = 3  # fewer words than this is no stated reasoning
_POSITION_WORDS = {"top": ("on top", "onto", "on the", "stack", "on it"), "next": ("next to", "beside"),
                   "front": ("in front",)}


def _colours_named(text: str) -> set[str]:
    """Colour names in the text, longest first, so 'light green' is not also 'green'."""
    import re

    from llmscaffold.core.base.types import COLORS

    low, found = text.lower(), set()
    for colour in sorted(COLORS, key=len, reverse=True):
        pattern = re.compile(rf"(?<![a-z]){re.escape(colour)}(?![a-z])")
        if pattern.search(low):
            found.add(colour)
            low = pattern.sub(" ", low)
    return found


def reasoning_fields(text: str, state: SceneState, shown: list[Action] | tuple[Action, ...],
                     shown_index: int | None) -> dict[str, Any]:
    """Does the answer's stated reasoning name the chosen action's objects and position?

    A simple reading: the reasoning (inside <reasoning> tags, else the text besides the
    selection line) names the source's and the target's colours and a phrase of the position.
    None where the answer has no reasoning (under MIN_REASONING_WORDS words) or no choice.
    """
    from llmscaffold.core.parsing import extract_reasoning

    import json
    import re

    try:  # a structured answer: {"reasoning": ..., "selected_action": n}
        data = json.loads(text or "")
    except ValueError:
        data = None
    if isinstance(data, dict) and isinstance(data.get("reasoning"), str):
        reasoning = data["reasoning"]
    else:
        reasoning = extract_reasoning(text or "")
    reasoning = "\n".join(ln for ln in reasoning.splitlines() if not re.search(r"selected\s+action", ln, re.I))
    if shown_index is None or not 1 <= shown_index <= len(shown) or len(reasoning.split()) < MIN_REASONING_WORDS:
        return {"has_reasoning": bool(reasoning.split()), "reasoning_agrees": None}
    action = shown[shown_index - 1]
    named = _colours_named(reasoning)
    src, tgt = state.objects[action.source].color, state.objects[action.target].color
    position = any(w in reasoning.lower() for w in _POSITION_WORDS[action.position])
    return {"has_reasoning": True, "reasoning_agrees": src in named and tgt in named and position}
