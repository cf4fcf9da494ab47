"""Features and targets of one transition, read from its relations and poses (no physics).

Everything is derived from the recorded 'on' relations and the poses, as a learner on a robot
would see them: the same code reads training rows from a store, exported files and the
generated test set, and it never depends on how objects are numbered (the relation model scores
ordered pairs, so one model serves scenes of any size).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from llmscaffold.core.base.types import DEFAULT_DISPLACEMENT, SHAPES, TABLE_X, TABLE_Y, Action, SceneState

KINDS = ("on", "next", "front")
POSITION_CODE = {"top": 0, "next": 1, "front": 2}
# An object overlaps the release spot when its centre is closer than this in x and y (two 5 cm
# footprints touch at 5 cm).
SPOT_OVERLAP = 0.05
CATEGORIES = ("stack_on_cube", "stack_on_sphere", "sphere_on_cube", "beside", "same_stack")


@dataclass(frozen=True)
class Transition:
    """One (state, action, effect, next state) example, with its relations as recorded."""

    state: SceneState
    """The scene before the action."""
    relations: tuple[tuple[str, int, int], ...]
    """Relations before, as (kind, subject, object)."""
    action: Action
    """What was done."""
    status: str
    """Outcome status (ok, off_table, unreachable, ...)."""
    fell: bool
    """True if something placed did not stay where it was released."""
    height_after: int
    """Tallest tower standing afterwards."""
    relations_after: frozenset[tuple[str, int, int]]
    """Relations of the next state."""
    state_id: str = ""
    """The state's content hash (for the train/test disjointness check)."""

    @property
    def key(self) -> tuple[str, int, int, str]:
        """(state hash, source, target, position): what must never be in both train and test."""
        a = self.action
        return (self.state_id or self.state.state_id, a.source, a.target, a.position)


class Scene:
    """Supports, stacks and levels of a state from its 'on' relations."""

    def __init__(self, state: SceneState, relations: Sequence[tuple[str, int, int]]) -> None:
        n = len(state.objects)
        self.n = n
        self.sphere = [o.shape == "sphere" for o in state.objects]
        self.shape = [SHAPES.index(o.shape) for o in state.objects]
        self.xyz = [p.position for p in state.poses]
        self.support, self.child = on_maps(n, relations)
        self.level = levels(self.support)
        self.rel = {(s, o): KINDS.index(k) + 1 for k, s, o in relations}

    def top_of(self, i: int) -> int:
        """The top of the stack above i (what a grasp aimed at i picks up)."""
        seen = 0
        while self.child[i] >= 0 and seen < self.n:
            i, seen = self.child[i], seen + 1
        return i

    def stack(self, i: int) -> list[int]:
        """The objects of i's stack, bottom to top."""
        base, seen = i, 0
        while self.support[base] >= 0 and seen < self.n:
            base, seen = self.support[base], seen + 1
        out = [base]
        while self.child[out[-1]] >= 0 and len(out) < self.n:
            out.append(self.child[out[-1]])
        return out


def on_maps(n: int, relations: Sequence[tuple[str, int, int]]) -> tuple[list[int], list[int]]:
    """(support of each object or -1, object resting on each or -1) from the 'on' relations."""
    support, child = [-1] * n, [-1] * n
    for kind, s, o in relations:
        if kind == "on" and 0 <= s < n and 0 <= o < n:
            support[s], child[o] = o, s
    return support, child


def levels(support: Sequence[int]) -> list[int]:
    """1 on the table, 1 + the support's level otherwise (cycles, impossible in a scene, cut)."""
    n = len(support)
    out = []
    for i in range(n):
        lv, j = 1, support[i]
        while j >= 0 and lv <= n:
            lv, j = lv + 1, support[j]
        out.append(lv)
    return out


def category(scene: Scene, action: Action) -> str:
    """The affordance category of an action: what kind of placement it attempts."""
    if action.position != "top":
        return "beside"
    g, land = scene.top_of(action.source), scene.top_of(action.target)
    if g == land:
        return "same_stack"  # the grasped object goes back where it was
    if scene.sphere[land]:
        return "stack_on_sphere"
    return "sphere_on_cube" if scene.sphere[g] else "stack_on_cube"


def _release(scene: Scene, action: Action, displacement: float) -> tuple[float, float]:
    x, y, _ = scene.xyz[action.target]
    if action.position == "next":
        y += displacement
    elif action.position == "front":
        x += displacement
    return x, y


def _spot(scene: Scene, g: int, rx: float, ry: float) -> tuple[int, float, int]:
    """The object whose stack top is nearest the release point (not g): (index or -1, distance, overlapping)."""
    best, dist, overlap = -1, math.inf, 0
    for i in range(scene.n):
        if i == g or scene.child[i] >= 0:
            continue
        dx, dy = scene.xyz[i][0] - rx, scene.xyz[i][1] - ry
        if abs(dx) < SPOT_OVERLAP and abs(dy) < SPOT_OVERLAP:
            overlap += 1
        d = math.hypot(dx, dy)
        if d < dist:
            best, dist = i, d
    return best, min(dist, 1.0), overlap


class Context:
    """Everything the features of one (state, action) pair are computed from."""

    def __init__(self, t: Transition, displacement: float = DEFAULT_DISPLACEMENT) -> None:
        s = self.scene = Scene(t.state, t.relations)
        a = self.action = t.action
        self.g, self.land = s.top_of(a.source), s.top_of(a.target)
        self.src_stack, self.tgt_stack = set(s.stack(a.source)), set(s.stack(a.target))
        self.rx, self.ry = _release(s, a, displacement)
        self.spot, self.spot_dist, self.spot_overlap = _spot(s, self.g, self.rx, self.ry)

    def vector(self) -> list[float]:
        """The transition's features (see TRANSITION_FEATURES)."""
        s, a, g, land = self.scene, self.action, self.g, self.land
        src, tgt = a.source, a.target
        sx, sy, sz = s.xyz[src]
        tx, ty, tz = s.xyz[tgt]
        gx, gy, _ = s.xyz[g]
        rx, ry = self.rx, self.ry
        pos = POSITION_CODE[a.position]
        spot = self.spot
        margins = (rx - TABLE_X[0], TABLE_X[1] - rx, ry - TABLE_Y[0], TABLE_Y[1] - ry)
        return [
            s.n, sum(s.sphere), max(s.level),
            pos == 0, pos == 1, pos == 2,
            s.sphere[src], s.sphere[tgt], s.sphere[g], s.sphere[land],
            s.level[src], s.level[tgt], s.level[g], s.level[land],
            s.level[g] - s.level[src], s.level[land] - s.level[tgt],
            len(self.src_stack), len(self.tgt_stack),
            s.support[src] >= 0 and s.sphere[s.support[src]], s.support[tgt] >= 0 and s.sphere[s.support[tgt]],
            s.child[src] >= 0, s.child[tgt] >= 0,
            src in self.tgt_stack, g == land,
            s.rel.get((src, tgt), 0), s.rel.get((tgt, src), 0),
            tx - sx, ty - sy, tz - sz, math.hypot(tx - sx, ty - sy),
            rx, ry, math.hypot(rx, ry), math.hypot(gx, gy), min(margins), *margins,
            self.spot_dist, self.spot_overlap, s.level[spot] if spot >= 0 else 0,
            spot >= 0 and s.sphere[spot], spot == land,
            s.shape[src], s.shape[tgt], s.shape[g], s.shape[land], s.shape[spot] if spot >= 0 else -1,
        ]

    def pair_vector(self, i: int, j: int) -> list[float]:
        """Features of the ordered pair (i, j) under this action (see PAIR_FEATURES)."""
        s, g, land = self.scene, self.g, self.land
        xi, yi, zi = s.xyz[i]
        xj, yj, zj = s.xyz[j]
        return [
            i == g, j == g, i == land, j == land, i == self.spot, j == self.spot,
            i in self.src_stack, j in self.src_stack, i in self.tgt_stack, j in self.tgt_stack,
            s.sphere[i], s.sphere[j], s.level[i], s.level[j],
            s.rel.get((i, j), 0), s.rel.get((j, i), 0),
            xi - xj, yi - yj, zi - zj,
            self.rx - xj, self.ry - yj, xi - self.rx, yi - self.ry,
            s.shape[i], s.shape[j],
        ]


TRANSITION_FEATURES = (
    "n_objects", "n_spheres", "height_before", "pos_top", "pos_next", "pos_front",
    "src_sphere", "tgt_sphere", "grasp_sphere", "land_sphere",
    "src_level", "tgt_level", "grasp_level", "land_level", "src_above", "tgt_above",
    "src_stack_size", "tgt_stack_size", "src_on_sphere", "tgt_on_sphere", "src_carries", "tgt_carries",
    "same_stack", "grasp_is_land", "rel_src_tgt", "rel_tgt_src",
    "dx", "dy", "dz", "dist_xy", "release_x", "release_y", "release_reach", "grasp_reach",
    "edge_margin", "margin_x_lo", "margin_x_hi", "margin_y_lo", "margin_y_hi",
    "spot_dist", "spot_overlap", "spot_level", "spot_sphere", "spot_is_land",
    "src_shape", "tgt_shape", "grasp_shape", "land_shape", "spot_shape",
)
PAIR_FEATURES = (
    "i_grasped", "j_grasped", "i_land", "j_land", "i_spot", "j_spot",
    "i_in_src_stack", "j_in_src_stack", "i_in_tgt_stack", "j_in_tgt_stack",
    "i_sphere", "j_sphere", "i_level", "j_level", "rel_ij", "rel_ji",
    "dx_ij", "dy_ij", "dz_ij", "release_dx_j", "release_dy_j", "dx_i_release", "dy_i_release",
    "i_shape", "j_shape",
)


@dataclass(frozen=True)
class Effect:
    """The targets of one transition (true or predicted)."""

    status: str
    fell: bool
    height_after: int
    level_change: int
    """Level after minus level before of the grasped object (the top of the source's stack)."""
    relations: frozenset[tuple[str, int, int]]


def true_effect(t: Transition) -> Effect:
    """The recorded effect of a transition as learning targets."""
    scene = Scene(t.state, t.relations)
    g = scene.top_of(t.action.source)
    after = levels(on_maps(scene.n, list(t.relations_after))[0])
    return Effect(t.status, t.fell, t.height_after, after[g] - scene.level[g], t.relations_after)


def encode(ts: Sequence[Transition], displacement: float = DEFAULT_DISPLACEMENT):
    """(transition features X, pair features P, pair owner index, pair (i, j) list, contexts)."""
    ctxs = [Context(t, displacement) for t in ts]
    x = np.array([c.vector() for c in ctxs], dtype=float).reshape(len(ctxs), len(TRANSITION_FEATURES))
    rows, owner, pairs = [], [], []
    for k, c in enumerate(ctxs):
        base = x[k].tolist()
        for i in range(c.scene.n):
            for j in range(c.scene.n):
                if i != j:
                    rows.append(base + c.pair_vector(i, j))
                    owner.append(k)
                    pairs.append((i, j))
    width = len(TRANSITION_FEATURES) + len(PAIR_FEATURES)
    p = np.array(rows, dtype=float).reshape(len(rows), width)
    return x, p, np.array(owner, dtype=int), pairs, ctxs


def pair_labels(ts: Sequence[Transition], pairs_per: Sequence[tuple[int, int]], owner: np.ndarray) -> np.ndarray:
    """The next-state relation code (0 none, 1 on, 2 next, 3 front) of each encoded pair."""
    maps = [{(s, o): KINDS.index(k) + 1 for k, s, o in t.relations_after} for t in ts]
    return np.array([maps[k].get(p, 0) for k, p in zip(owner, pairs_per)], dtype=int)
