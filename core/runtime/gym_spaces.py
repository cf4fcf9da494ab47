"""The Tabletop env's spaces, observations and reward rules (Gymnasium extra `gym`).

Observation (a Dict): `poses` (n, 7) float64, each object's [x, y, z, qx, qy, qz, qw] as the
SceneState holds it; `relations` (3, n, n) MultiBinary, relations[k, s, o] = 1 when "s <kind k> o"
holds, kinds in RELATION_KINDS order (on, next, front), as the prompt states them; `height`, the
tallest tower standing (Discrete(n + 1)). Actions: MultiDiscrete([n, n, n_positions]), (source,
target, position index into the env's positions), or Discrete(K) over the candidates the paper's
prompt numbers.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from gymnasium import spaces

from llmscaffold.core.base.types import Action, SceneState, UserError

RELATION_KINDS: tuple[str, ...] = ("on", "next", "front")
"""The adjacency planes of the `relations` observation, in order."""
_KIND_INDEX = {k: i for i, k in enumerate(RELATION_KINDS)}

REWARDS: dict[str, str] = {
    "height": "the tallest tower's height after the step minus before it (objects; negative when a tower falls)",
    "novelty": "1 when the relation graph after the step was never seen before in this episode (the start "
               "counts as seen), else 0: a count-based novelty bonus over the on/next/front relations",
}
"""Reward rules by name, with what each pays."""

TERMINATIONS: dict[str, str] = {
    "never": "episodes end only by truncation at max_steps, as the paper's sessions of 10 actions",
    "tallest": "terminated once the tallest tower the objects allow stands (symbolic.tallest_possible)",
}
"""Termination rules by name."""

ACTION_TYPES: dict[str, str] = {
    "triples": "MultiDiscrete([n, n, n_positions]): source, target and position index",
    "candidates": "Discrete(K): the number (0-based) of one of the K candidates the prompt offers (info['candidates'])",
}
"""Action spaces by name."""

POSITION_BOUND = 10.0
"""Metres: the box the pose observations live in (objects never leave the room the table is in)."""


def check_choice(kind: str, value: str, known: dict[str, str]) -> str:
    """value if it names one of known, else UserError listing them."""
    if value not in known:
        raise UserError(f"unknown {kind} {value!r}; use one of: {', '.join(known)}")
    return value


def observation_space(n: int) -> spaces.Dict:
    """The Dict space of an n-object scene."""
    low = np.tile(np.array([-POSITION_BOUND] * 3 + [-1.0] * 4), (n, 1))
    return spaces.Dict({
        "poses": spaces.Box(low=low, high=-low, shape=(n, 7), dtype=np.float64),
        "relations": spaces.MultiBinary((len(RELATION_KINDS), n, n)),
        "height": spaces.Discrete(n + 1),
    })


def action_space(action_type: str, n: int, n_positions: int, k: int) -> spaces.Space:
    """The action space: triples or K candidates."""
    if action_type == "candidates":
        return spaces.Discrete(k)
    return spaces.MultiDiscrete([n, n, n_positions])


def observe(state: SceneState, triples: Sequence[tuple[str, int, int]], height: int) -> dict[str, np.ndarray]:
    """The observation of a state from its relation triples and tower height (fresh arrays every call)."""
    n = len(state.poses)
    rel = np.zeros((len(RELATION_KINDS), n, n), dtype=np.int8)
    for kind, s, o in triples:
        rel[_KIND_INDEX[kind], s, o] = 1
    poses = np.array([(*p.position, *p.orientation) for p in state.poses], dtype=np.float64)
    return {"poses": poses, "relations": rel, "height": np.int64(height)}


def encode_actions(actions: Sequence[Action], positions: Sequence[str]) -> np.ndarray:
    """Actions as rows of (source, target, position index): each row is a valid triples action."""
    index = {p: i for i, p in enumerate(positions)}
    rows = [(a.source, a.target, index[a.position]) for a in actions]
    return np.array(rows, dtype=np.int64).reshape(len(rows), 3)
