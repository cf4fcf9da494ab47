"""Search over symbolic states: the tallest possible tower, an oracle plan, exact reach statistics.

Abstract state: the effect model's own state, with orientations dropped and positions rounded to
0.1 mm. This is exact for relations and heights: the effect model's output (landing spots,
falls, relations, levels, reach) depends only on positions, sizes and shapes, never on
orientation, and every position it produces is computed from earlier positions, so two states
merged by the rounding differ by float noise only (far below every tolerance). Nothing coarser
is used, because where a column stands matters: 'next'/'front' releases land on whatever
occupies the spot, and reach and the table edge depend on absolute positions.

Two further reductions keep the reach statistics exact: (1) when the action probabilities treat
objects of one kind (shape, size, mass) alike, a state is keyed by the multiset of (kind,
position), since the effect model does not depend on how identical objects are numbered (up to
ties at exactly equal distances); (2) at step t a state lower than goal - (steps - t) is dropped:
one action raises the tallest tower by at most one, so it can no longer contribute.
The cost still grows fast with objects, positions and steps (the state count explodes once
columns drift across the table): 4 cubes with top/next over 10 steps take ~15 s here, 5 objects
over 10 steps exceed max_states and raise a UserError saying so.
"""

from __future__ import annotations

import heapq
import math
from collections import defaultdict
from typing import Iterable, Mapping, Sequence

from llmscaffold.core.base.types import (
    DEFAULT_DISPLACEMENT, POSITIONS, Action, ObjectSpec, SceneState, UserError,
)

from .effect import _POSITION_CODE, place, transition
from .cache import read
from .scene import Analysis, Layout, analyse

_ABSORBED = None


def tallest_possible(objects: Sequence[ObjectSpec]) -> int:
    """Cubes (planks, tall boxes, cylinders) stack on each other and one sphere or cone can crown
    them: those + 1 if any sphere or cone."""
    carriers = sum(1 for o in objects if o.shape not in ("sphere", "cone"))
    crowns = len(objects) - carriers
    return carriers + (1 if crowns else 0)


def _key(lay: Layout) -> tuple[float, ...]:
    return tuple(round(v, 4) for v in (*lay.x, *lay.y, *lay.z))


def _codes(n: int, positions: Iterable[str]) -> list[tuple[int, int, int]]:
    codes = []
    for p in positions:
        if p not in _POSITION_CODE:
            raise UserError(f"unknown position {p!r}; use some of: {', '.join(POSITIONS)}")
        codes.append(_POSITION_CODE[p])
    codes = sorted(set(codes))
    if not codes:
        raise UserError("no positions given; use some of: top, next, front")
    return [(s, t, p) for p in codes for s in range(n) for t in range(n) if s != t]


def _target(objects: Sequence[ObjectSpec], target_height: int | None) -> int:
    best = tallest_possible(objects)
    if target_height is None:
        return best
    if not isinstance(target_height, int) or not 1 <= target_height <= len(objects):
        raise UserError(f"target height must be an integer from 1 to {len(objects)}, got {target_height!r}")
    return target_height


def oracle_plan(
    state: SceneState,
    positions: Sequence[str] = POSITIONS,
    target_height: int | None = None,
    displacement: float = DEFAULT_DISPLACEMENT,
    max_expansions: int = 200_000,
) -> list[Action]:
    """A shortest action sequence (A*) after which a tower of the tallest possible height stands."""
    lay, ana = read(state, displacement)
    goal = _target(state.objects, target_height)
    actions = _codes(lay.n, positions)
    if ana.height >= goal:
        return []
    # One action adds at most one object to a chain, so goal - height never overestimates.
    start = _key(lay)
    nodes: dict[tuple, tuple[Layout, Analysis]] = {start: (lay, ana)}
    parent: dict[tuple, tuple[tuple, tuple[int, int, int]] | None] = {start: None}
    depth = {start: 0}
    counter = 0
    frontier = [(goal - ana.height, 0, counter, start)]
    expansions = 0
    while frontier:
        _f, neg_g, _c, key = heapq.heappop(frontier)
        g = -neg_g
        if g > depth[key]:
            continue
        expansions += 1
        if expansions > max_expansions:
            break
        cur_lay, cur_ana = nodes[key]
        for code in actions:
            step = transition(cur_lay, cur_ana, *code, displacement, near=False)
            if step.__class__ is int:
                continue
            new_lay, new_ana = step[0], step[1]
            new_key = _key(new_lay)
            if new_key in depth and depth[new_key] <= g + 1:
                continue
            depth[new_key] = g + 1
            parent[new_key] = (key, code)
            nodes[new_key] = (new_lay, new_ana)
            if new_ana.height >= goal:
                return _unwind(parent, new_key)
            counter += 1
            # ties on f go to the deeper node: plans that keep stacking are explored first
            heapq.heappush(frontier, (g + 1 + goal - new_ana.height, -(g + 1), counter, new_key))
    raise UserError(
        f"no plan to a tower of height {goal} found within {max_expansions} expanded states "
        f"using positions {list(positions)}; allow 'top' placements or raise max_expansions"
    )


def _unwind(parent, key) -> list[Action]:
    plan = []
    while parent[key] is not None:
        key, (s, t, p) = parent[key]
        plan.append(Action(source=s, target=t, position=POSITIONS[p]))
    return plan[::-1]


def _check_probs(action_probs: Mapping[Action, float], n: int) -> list[tuple[tuple[int, int, int], float]]:
    if not isinstance(action_probs, Mapping) or not action_probs:
        raise UserError("action_probs must be a non-empty mapping from Action to probability")
    out = []
    total = 0.0
    for action, p in action_probs.items():
        if not isinstance(action, Action):
            raise UserError(f"action_probs keys must be Actions, got {type(action).__name__}")
        action.check(n)
        if not (isinstance(p, (int, float)) and math.isfinite(p) and p >= 0):
            raise UserError(f"probability of {action} must be a finite number >= 0, got {p!r}")
        total += p
        if p > 0:
            out.append(((action.source, action.target, _POSITION_CODE[action.position]), float(p)))
    if abs(total - 1.0) > 1e-6:
        raise UserError(f"action probabilities must sum to 1, they sum to {total:.6g}")
    return out


def _symmetric(probs: list[tuple[tuple[int, int, int], float]], classes: Sequence[int]) -> bool:
    """True if relabelling objects of one class (same shape, size, mass) leaves probabilities equal."""
    table = {code: p for code, p in probs}
    n = len(classes)
    groups: dict[tuple[int, int, int], set[float]] = defaultdict(set)
    for s in range(n):
        for t in range(n):
            if s == t:
                continue
            for pos in range(3):
                groups[(classes[s], classes[t], pos)].add(round(table.get((s, t, pos), 0.0), 12))
    return all(len(v) == 1 for v in groups.values())


def reach_probability(
    state: SceneState,
    action_probs: Mapping[Action, float],
    steps: int,
    target_height: int | None = None,
    displacement: float = DEFAULT_DISPLACEMENT,
    max_states: int = 200_000,
) -> list[float]:
    """P(a tower of target height has stood by step t), t = 1..steps, for i.i.d. actions.

    Each step's action is drawn from `action_probs` (a mapping Action -> probability, or a
    sampler with `.probabilities(n_objects)`; a random policy choosing uniformly among k
    candidates drawn from a sampler draws exactly the sampler's distribution). Exact dynamic
    programming over the effect model's Markov chain, reaching the target being absorbing.
    When the probabilities treat same-kind objects alike (the samplers do), states that differ
    only by which of two identical cubes stands where are one state: the chain lumps exactly.
    """
    if not isinstance(steps, int) or isinstance(steps, bool) or steps < 0:
        raise UserError(f"steps must be a non-negative integer, got {steps!r}")
    lay, ana = read(state, displacement)
    if not isinstance(action_probs, Mapping) and hasattr(action_probs, "probabilities"):
        action_probs = action_probs.probabilities(lay.n)  # a core.candidates.ActionSampler
    probs = _check_probs(action_probs, lay.n)
    goal = _target(state.objects, target_height)
    if ana.height >= goal:
        return [1.0] * steps
    kinds: dict[tuple, int] = {}
    classes = [kinds.setdefault((o.shape, o.size, o.mass), len(kinds)) for o in state.objects]
    key_of = _lumped_key(classes) if _symmetric(probs, classes) else _key
    start = key_of(lay)
    nodes: dict[tuple, list] = {start: [lay, ana, ana.height]}
    succ: dict[tuple, list[tuple[tuple | None, float]]] = {}
    dist = {start: 1.0}
    reached = 0.0
    out = []
    for t in range(1, steps + 1):
        # A state lower than goal - (steps left) cannot reach the goal in time: one action raises
        # the tallest tower by at most one. Dropping it changes no output (exact pruning).
        need = goal - (steps - t)
        new: dict[tuple, float] = defaultdict(float)
        for key, mass in dist.items():
            moves = succ.get(key)
            if moves is None:
                moves = succ[key] = _successors(nodes, key, key_of, probs, goal, displacement)
                if len(nodes) > max_states:
                    raise UserError(
                        f"more than {max_states} distinct symbolic states by step {t}: the exact "
                        "statistics are out of reach here; use fewer steps, objects or positions "
                        "(or raise max_states, at about 1.5 kB of memory per state)"
                    )
            for nxt, q in moves:
                if nxt is _ABSORBED:
                    reached += mass * q
                elif nodes[nxt][2] >= need:
                    new[nxt] += mass * q
        dist = new
        out.append(min(1.0, reached))
    return out


def _lumped_key(classes: Sequence[int]):
    def key(lay: Layout) -> tuple:
        return tuple(sorted(zip(classes, (round(v, 4) for v in lay.x), (round(v, 4) for v in lay.y),
                                (round(v, 4) for v in lay.z))))
    return key


def _successors(nodes, key, key_of, probs, goal, displacement) -> list[tuple[tuple | None, float]]:
    node = nodes[key]
    lay, ana = node[0], node[1]
    if ana is None:
        ana = node[1] = analyse(lay, displacement, near=False)
    level = ana.level
    top = ana.height
    # The tallest tower without object i: what is left standing when i is picked up.
    second = max((v for v in level if v < top), default=0)
    alone_on_top = sum(1 for v in level if v == top) == 1
    agg: dict[tuple | None, float] = defaultdict(float)
    for code, p in probs:
        placed = place(lay, ana, *code, displacement)
        if placed.__class__ is int:  # off the table or out of reach: nothing changes
            agg[key] += p
            continue
        g, nx, ny, nz, falling, land = placed
        nx, ny = tuple(nx), tuple(ny)
        new_lay = Layout(nx, ny, tuple(nz), lay.h, lay.sph, lay.objects, None, lay.pairs,
                         None if lay.gen is None else lay.gen.moved(nx, ny))
        if falling and falling != [g]:
            new_ana = analyse(new_lay, displacement, near=False)
            height = new_ana.height
        else:
            # Picking a top and adding it to a column changes no other level: exact and O(1).
            new_ana = None
            rest = second if (alone_on_top and level[g] == top) else top
            height = max(rest, 1 if (falling or land < 0) else level[land] + 1)
        if height >= goal:
            agg[_ABSORBED] += p
            continue
        new_key = key_of(new_lay)
        if new_key not in nodes:
            nodes[new_key] = [new_lay, new_ana, height]
        agg[new_key] += p
    return list(agg.items())


def plan_states(state: SceneState, plan: Sequence[Action], displacement: float = DEFAULT_DISPLACEMENT) -> list[SceneState]:
    """The states the effect model predicts along a plan (the start state first)."""
    from .effect import EffectModel

    model = EffectModel(displacement)
    out = [state]
    for action in plan:
        out.append(model.predict(out[-1], action).state_after)
    return out


__all__ = ["oracle_plan", "plan_states", "reach_probability", "tallest_possible"]
