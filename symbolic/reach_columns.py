"""The random policy's Markov chain over column states: identical cubes, exactly, in few operations a move.

For the random policy (source uniform, target uniform among the others, position by weight) a
scene of identical cubes is fully described by where its cubes are: which cube is which changes
neither the action distribution nor the effect model's outcome, so states lump exactly. A state
whose cubes all stand in centred columns is one integer, the sum of height << (bits x site),
over a registry of the sites (x, y) cubes have stood on; a state with a cube resting off centre
on another is the sorted tuple of every cube's (site, level).

Moves are worked out here with the effect model's own constants and comparisons: a release at a
spot with no other column within a footprint lands centred on the column there or on the table
(unless off the table or out of reach: nothing moves); a release near other cubes descends onto
the highest top it overlaps (ties to the closest centre, as effect.release), and stays if its
centre is over that face and the centre of mass of each part is over the support below it (as
falls.settle). Where something would fall (slide off, drop beside, topple) the effect model's
own `place` decides, on the layout rebuilt from the key. Every path is checked against brute
force over every action sequence through EffectModel.predict (tests/symbolic/test_reach_columns.py).
NotColumnar says where it does not apply: shapes other than identical cubes, an object on the
floor, a cube between levels; evals/experiments/reach_curves.py then falls back to Monte Carlo, labelled so.
The reach curves are computed by symbolic/reach_vector.py.

Sites are keyed by their coordinates rounded to 0.1 mm, as symbolic/search.py keys states: two
paths to one spot (next then front, front then next) differ by float noise only.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Mapping

from llmscaffold.core.base.types import (
    DEFAULT_DISPLACEMENT, POSITIONS, TABLE_TOP_Z, TABLE_X, TABLE_Y, SceneState,
)

from . import _fast
from .cache import read
from .effect import CONTACT_MARGIN, REACH_CENTRE_Z, REACH_RADIUS, RELEASE_GAP, place
from .layout import Layout
from .reach_release import GOAL as _GOAL, release_cubes
from .scene import Analysis
from .search import tallest_possible

_OFFSETS = {"top": (0.0, 0.0), "next": (0.0, 1.0), "front": (1.0, 0.0)}
_LEVEL_TOL = 1e-6  # m: a cube is "in its column" when its height is its level's to float noise
_CODE = {"top": 0, "next": 1, "front": 2}  # the effect model's position codes


class NotColumnar(Exception):
    """The exact column computation does not apply to this scene (or left its states); why, in words."""


class ColumnChain:
    """The random policy's Markov chain over column states of one scene (sites, moves, cache)."""

    def __init__(self, state: SceneState, position_probs: Mapping[str, float],
                 displacement: float = DEFAULT_DISPLACEMENT, goal: int | None = None) -> None:
        objs = state.objects
        if len(objs) < 2:
            raise NotColumnar("fewer than two objects")
        first = objs[0]
        if any(o.shape != "cube" or o.size != first.size or o.mass != first.mass for o in objs):
            raise NotColumnar("not all objects are identical cubes")
        bad = [p for p in position_probs if p not in POSITIONS]
        if bad:
            raise NotColumnar(f"unknown positions {bad}")
        self.state, self.objects, self.n = state, objs, len(objs)
        self.h = first.size / 2
        self.d = float(displacement)
        self.goal = tallest_possible(objs) if goal is None else goal
        self.positions = [(p, float(w)) for p, w in position_probs.items() if w > 0]
        self.bits = max(2, self.n.bit_length())
        self.sites: list[tuple[float, float]] = []
        self._ids: dict[tuple[float, float], int] = {}
        self._valid: list[list[bool]] = []
        self._stand: list[bool] = []  # on the table and within the grasp's reach: a cube may stand there
        self._shift: dict[tuple[int, str], int] = {}
        self._near: dict[tuple[int, int], bool] = {}
        self._lay_key, self._lay = None, None  # the layout `place` was last asked about
        self._base = read(state, self.d)[0]  # the objects' constants, shared by every layout built here
        self.succ: dict[int, tuple[tuple[int, ...], tuple[float, ...]]] = {}
        self._heights: dict = {}
        self.fallbacks = 0
        """Moves the effect model was asked for (releases near a column, off-centre cubes)."""
        self.start = self.key_of(state)

    # -- sites and states ---------------------------------------------------------------
    def level_z(self, k: int) -> float:
        """Centre height of the k-th cube of a column (k = 1 on the table)."""
        return TABLE_TOP_Z + self.h + (k - 1) * 2 * self.h

    def site(self, x: float, y: float) -> int:
        """The id of the site at (x, y), registered on first sight with its reach per level."""
        k = (round(x, 4), round(y, 4))
        i = self._ids.get(k)
        if i is None:
            i = self._ids[k] = len(self.sites)
            self.sites.append((x, y))
            on = TABLE_X[0] < x < TABLE_X[1] and TABLE_Y[0] < y < TABLE_Y[1]
            r2 = REACH_RADIUS * REACH_RADIUS
            ok = [False]
            for lev in range(1, self.n + 1):  # release() checks the release point RELEASE_GAP above contact
                rz = self.level_z(lev) + RELEASE_GAP - REACH_CENTRE_Z
                ok.append(on and not x * x + y * y + rz * rz > r2)
            self._valid.append(ok)
            gz = self.level_z(1) - REACH_CENTRE_Z
            self._stand.append(on and not x * x + y * y + gz * gz > r2)
        return i

    def columns(self, key: int) -> list[tuple[int, int]]:
        """(site, height) of each column of a state key."""
        out, b, mask = [], self.bits, (1 << self.bits) - 1
        while key:
            q = ((key & -key).bit_length() - 1) // b
            hq = (key >> (b * q)) & mask
            out.append((q, hq))
            key -= hq << (b * q)
        return out

    def key_of(self, state: SceneState) -> int | tuple[tuple[int, int], ...]:
        """The key of a scene: an int for columns (see the module docstring), else the sorted
        (site, level) of each cube; NotColumnar if a cube is on the floor or between levels."""
        pos = [p.position for p in state.poses]
        return self.key_xyz([p[0] for p in pos], [p[1] for p in pos], [p[2] for p in pos])

    def key_xyz(self, xs, ys, zs) -> int | tuple[tuple[int, int], ...]:
        """key_of for the cubes' centre coordinates."""
        return self.key_cubes([self.cube_at(x, y, z) for x, y, z in zip(xs, ys, zs)])

    def cube_at(self, x: float, y: float, z: float) -> tuple[int, int]:
        """(site, level) of a cube centred at (x, y, z); NotColumnar if it is on the floor or between levels."""
        if z < TABLE_TOP_Z:
            raise NotColumnar("an object is on the floor (the random policy then draws among the others)")
        lev = round((z - TABLE_TOP_Z - self.h) / (2 * self.h)) + 1
        if lev < 1 or abs(z - self.level_z(lev)) > _LEVEL_TOL:
            raise NotColumnar("a cube rests between levels")
        return self.site(x, y), lev

    def key_cubes(self, cubes, check=None) -> int | tuple[tuple[int, int], ...]:
        """The key of cubes at (site, level): an int if they stand in columns, else their sorted tuple;
        NotColumnar if the top of a column (of those at the sites in check, default all) is out of reach."""
        count: dict[int, int] = {}
        top: dict[int, int] = {}
        for q, lev in cubes:
            count[q] = count.get(q, 0) + 1
            if lev > top.get(q, 0):
                top[q] = lev
        # no two cubes share a place, so the levels at a site are 1..k exactly when the top is k
        if any(top[q] != k for q, k in count.items()):  # a cube off centre on a neighbour: not columns
            return tuple(sorted(cubes))
        key, b, r2 = 0, self.bits, REACH_RADIUS * REACH_RADIUS
        for q, k in count.items():
            if check is None or q in check:
                x, y = self.sites[q]
                gz = self.level_z(k) - REACH_CENTRE_Z
                if x * x + y * y + gz * gz > r2:
                    raise NotColumnar("a column's top is out of reach")
            key += k << (b * q)
        return key

    def cubes(self, key) -> list[tuple[int, int]]:
        """(site, level) of every cube of a state key, sorted."""
        if key.__class__ is tuple:
            return list(key)
        return sorted((q, k) for q, hq in self.columns(key) for k in range(1, hq + 1))

    def scene(self, key) -> SceneState:
        """A scene of a state key (cubes numbered by site, then level)."""
        poses = []
        for q, k in self.cubes(key):
            x, y = self.sites[q]
            poses.append(_fast.pose((x, y, self.level_z(k))))  # numbers of our own making: valid
        return _fast.state(self.objects, tuple(poses))

    def _release_site(self, r: int, pos: str) -> int:
        s = self._shift.get((r, pos))
        if s is None:
            x, y = self.sites[r]
            # the effect model's arithmetic: the target's x, y plus the displacement
            ox, oy = _OFFSETS[pos]
            if ox:
                x += self.d
            if oy:
                y += self.d
            s = self._shift[(r, pos)] = self.site(x, y) if pos != "top" else r
        return s

    def _is_near(self, a: int, b: int) -> bool:
        """Whether a release at site a could touch a column at site b (b != a): a footprint apart."""
        k = (a, b)
        v = self._near.get(k)
        if v is None:
            (xa, ya), (xb, yb) = self.sites[a], self.sites[b]
            e = 2 * self.h + CONTACT_MARGIN  # wider than contact: near misses go to the real model too
            v = self._near[k] = abs(xa - xb) < e and abs(ya - yb) < e
        return v

    # -- moves --------------------------------------------------------------------------
    def successors(self, key) -> tuple[tuple, tuple[float, ...]]:
        """(next keys, probabilities) of one random action from a state (_GOAL: the goal tower stands)."""
        got = self.succ.get(key)
        if got is not None:
            return got
        if key.__class__ is tuple:
            got = self.succ[key] = self._modelled(key)
            return got
        cols = self.columns(key)
        occ = dict(cols)
        n, b, goal, valid, near = self.n, self.bits, self.goal, self._valid, self._is_near
        pair = 1.0 / (n * (n - 1))
        agg: dict[int, float] = defaultdict(float)
        for r, hr in cols:
            for pos, w in self.positions:
                q = self._release_site(r, pos)
                # columns within a footprint of the release point, other than the one it is centred on
                close = [s for s, _ in cols if s != q and near(q, s)]
                lev = occ.get(q, 0) + 1
                for p, hp in cols:
                    w_pair = (hr - (p == r)) * hp * pair
                    if not w_pair:
                        continue
                    prob = w_pair * w
                    if close and any(s != p or hp > 1 for s in close):
                        agg[self._fallback(key, p, r, pos)] += prob
                    elif q == p:  # back onto its own column, or onto the table where it stood
                        agg[key] += prob
                    elif not valid[q][lev]:  # off the table or out of reach: nothing moves
                        agg[key] += prob
                    else:
                        agg[_GOAL if lev >= goal else key - (1 << (b * p)) + (1 << (b * q))] += prob
        got = self.succ[key] = (tuple(agg), tuple(agg.values()))
        return got

    def _fallback(self, key: int, p: int, r: int, pos: str):
        cubes = self.cubes(key)
        at = {c: i for i, c in enumerate(cubes)}
        support = [at.get((q, k - 1), -1) for q, k in cubes]  # a centred column: the cube below
        got = release_cubes(self, key, cubes, support, at[(p, self.columns_of(key)[p])], self._release_site(r, pos))
        if got is not None:
            return got
        src = at[(p, 1)]
        tgt = at[(r, 2)] if p == r else at[(r, 1)]
        if self._lay_key != key:
            self._lay_key, self._lay = key, (*self._column_layout(cubes), cubes)
        return self._outcome(key, src, tgt, pos)

    def columns_of(self, key: int) -> dict[int, int]:
        """site -> height of the columns of a column key."""
        return dict(self.columns(key))

    def _column_layout(self, cubes: list[tuple[int, int]]) -> tuple[Layout, Analysis]:
        """The layout and analysis of cubes in columns, built directly: each cube's support is the one
        below it at its site, as `analyse` finds for centred columns (the relations are not needed)."""
        base = self._base
        xs = tuple(self.sites[q][0] for q, _ in cubes)
        ys = tuple(self.sites[q][1] for q, _ in cubes)
        zs = tuple(self.level_z(k) for _, k in cubes)
        at = {c: i for i, c in enumerate(cubes)}
        support = tuple(at.get((q, k - 1), -1) for q, k in cubes)
        child = tuple(at.get((q, k + 1), -1) for q, k in cubes)
        best = tuple(0.0 if s >= 0 else float("inf") for s in support)
        lay = Layout(xs, ys, zs, base.h, base.sph, base.objects, None, base.pairs)
        return lay, Analysis(support, child, tuple(k for _, k in cubes), (), best, max(k for _, k in cubes))

    def _outcome(self, key, src: int, tgt: int, pos: str):
        """The key after the effect model's outcome of one action on the scene of a key (its
        `place`, on the layout of the scene the key describes, cubes numbered as `cubes` lists them)."""
        self.fallbacks += 1
        if self._lay_key != key:
            cubes = self.cubes(key)
            self._lay_key, self._lay = key, (*read(self.scene(key), self.d), cubes)
        lay, ana, cubes = self._lay
        placed = place(lay, ana, src, tgt, _CODE[pos], self.d)
        if placed.__class__ is int:  # off the table, out of reach: nothing changes
            return key
        _, nx, ny, nz = placed[:4]
        x, y, z = lay.x, lay.y, lay.z
        moved = [i for i in range(self.n) if nx[i] != x[i] or ny[i] != y[i] or nz[i] != z[i]]
        new_cubes = list(cubes)
        for i in moved:  # only what moved is read again
            new_cubes[i] = self.cube_at(nx[i], ny[i], nz[i])
        new = self.key_cubes(new_cubes, {new_cubes[i][0] for i in moved})
        return _GOAL if self.height(new) >= self.goal else new

    def _modelled(self, key: tuple) -> tuple[tuple, tuple[float, ...]]:
        """Successors of a state that is not all columns (a cube off centre on another): a release
        at a clean spot (a column of levels 1..k or the bare table, nothing else within a footprint)
        worked out here, whatever was grasped (the top of the source's stack, by the effect model's
        own analysis); the rest by `place`."""
        n, goal, near, valid = self.n, self.goal, self._is_near, self._valid
        pair = 1.0 / (n * (n - 1))
        cubes = self.cubes(key)
        self._lay_key, self._lay = key, (*read(self.scene(key), self.d), cubes)
        ana = self._lay[1]
        count: dict[int, int] = defaultdict(int)
        top: dict[int, int] = defaultdict(int)
        for q, k in cubes:
            count[q] += 1
            top[q] = max(top[q], k)
        occupied = list(count)
        column = {q for q in occupied if top[q] == count[q]}  # levels 1..k at one spot
        near_occ: dict[int, list[int]] = {}  # release site -> occupied sites within a footprint of it
        r2 = REACH_RADIUS * REACH_RADIUS
        agg: dict = defaultdict(float)
        for src in range(n):
            g = ana.top_of(src)
            gs, gl = cubes[g]
            gx, gy = self.sites[gs]
            gz = self.level_z(gl) - REACH_CENTRE_Z
            grasp_ok = not gx * gx + gy * gy + gz * gz > r2
            alone = count[gs] == 1
            around = near_occ.get(gs)
            if around is None:
                around = near_occ[gs] = [t for t in occupied if t != gs and near(gs, t)]
            # g leaves a clean column: what is off centre stays so, and the state stays a tuple
            stays_tuple = gs in column and not around
            for tgt in range(n):
                if src == tgt:
                    continue
                r = cubes[tgt][0]
                for pos, w in self.positions:
                    prob = pair * w
                    q = self._release_site(r, pos)
                    close = near_occ.get(q)
                    if close is None:
                        close = near_occ[q] = [t for t in occupied if t != q and near(q, t)]
                    if (q in count and q not in column) or any(t != gs or not alone for t in close):
                        got = release_cubes(self, key, cubes, ana.support, g, q)
                        agg[self._outcome(key, src, tgt, pos) if got is None else got] += prob
                        continue
                    if q == gs or not grasp_ok:  # back where it was, or it cannot be picked up
                        agg[key] += prob
                        continue
                    lev = count.get(q, 0) + 1
                    if not valid[q][lev]:
                        agg[key] += prob
                        continue
                    if lev >= goal:
                        agg[_GOAL] += prob
                        continue
                    moved = list(cubes)
                    moved[g] = (q, lev)
                    agg[tuple(sorted(moved)) if stays_tuple else self.key_cubes(moved, {q})] += prob
        return tuple(agg), tuple(agg.values())

    def height(self, key) -> int:
        """The tallest tower of a state key (a cube's level is its tower's height)."""
        h = self._heights.get(key)
        if h is None:
            h = max(k for _, k in key) if key.__class__ is tuple else max(k for _, k in self.columns(key))
            self._heights[key] = h
        return h


__all__ = ["ColumnChain", "NotColumnar"]
