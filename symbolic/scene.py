"""Fast geometric reading of a scene: validation, supports ('on'), levels, next/front relations.

Everything here works on plain tuples of floats: for the 2 to 16 objects of a tabletop scene,
pure Python beats numpy (whose per-call overhead dominates arrays this small).

Tolerances (e = h_a + h_b, the centre distance of two touching objects, 5 cm for two default
objects; d = the displacement of next/front placements, 15 cm):

- on(a, b): a rests on b when a is above b by e within +-ON_DZ_TOL * e (3 to 7 cm: allows the
  higher centre of a slightly tilted cube and mm-scale settling) and their footprints overlap,
  |dx| and |dy| < ON_XY_FRAC * e (4.5 cm: an offset object is still seen as on). Every such
  support is an 'on' relation (a cube bridging two cubes is on both, as the authors' contact-based
  relations say); stacks and levels follow one primary support, the horizontally closest.
- next(a, b): a is about +d in y of b: dy in d * (1 +- NEAR_TOL) (12 to 18 cm), |dx| <
  NEAR_PERP * e (3 cm), at the same level: |dz| < LEVEL_TOL * e (2.5 cm). Placements land
  within a few mm of +d; the window is no wider so that objects that fell or rolled near
  something are not read as deliberately placed beside it (what the physics agreement showed).
- front(a, b): the same along +x (dx in 12 to 18 cm, |dy| < 3 cm, same level).

Bad input (non-finite numbers, unknown shapes, objects below the table top, interpenetrating
objects) raises UserError naming the object and what to fix. The tolerances, the Layout and its
reading from a SceneState live in symbolic/layout.py (re-exported here).
"""

from __future__ import annotations

import math

from llmscaffold.core.base.types import DEFAULT_DISPLACEMENT, SceneState, UserError

from . import general as _general
from .general import analyse_general, analyse_general_moved
from .layout import (  # noqa: F401 - the tolerances and layout reading, re-exported
    _FAR, BELOW_TABLE_TOL, FRONT, LEVEL_TOL, NEAR_PERP, NEAR_TOL, NEXT, ON, ON_DZ_TOL, ON_XY_FRAC, PENETRATION_TOL,
    Layout, layout_of,
)


class Analysis:
    """Supports, stacks, levels and relations of one layout (all tuples: read-only, shared
    between analyses, and of numbers only, which the garbage collector stops tracking)."""

    __slots__ = ("support", "child", "level", "rels", "height", "best")

    def __init__(self, support, child, level, rels, best, height: int | None = None) -> None:
        self.best = best
        """Squared horizontal distance of each object to its support's centre (inf: none)."""
        self.support = support
        """Index of the primary support of each object (-1: the table, or nothing); the
        relations hold every support."""
        self.child = child
        """The object continuing each one's stack upwards (-1 for a top)."""
        self.level = level
        """1 for an object on the table, 1 + its support's level otherwise."""
        self.rels = rels
        """Sorted (kind code, subject, object) triples; kind codes ON, NEXT, FRONT."""
        self.height = height if height is not None else (max(level) if level else 0)
        """The tallest tower: max(level) (given by callers that know it)."""

    def top_of(self, i: int) -> int:
        """The top of the stack above object i (i itself if nothing rests on it)."""
        child = self.child
        while child[i] >= 0:
            i = child[i]
        return i

    def base_of(self, i: int) -> int:
        """The object at the bottom of the support chain under i."""
        support = self.support
        while support[i] >= 0:
            i = support[i]
        return i

    def stacks(self) -> list[list[int]]:
        """Every object in exactly one chain, each bottom to top, ordered by first object."""
        support, child = self.support, self.child
        out = []
        for i in range(len(support)):
            s = support[i]
            if s >= 0 and child[s] == i:
                continue  # continues the stack of its support
            chain = [i]
            while child[chain[-1]] >= 0:
                chain.append(child[chain[-1]])
            out.append(chain)
        return out


def _relate(a, b, x, y, z, h, support, best, rels, near_lo, near_hi, near) -> None:
    """Record the relation between objects a and b (support candidates go to support/best)."""
    e = h[a] + h[b]
    dx = x[a] - x[b]
    dy = y[a] - y[b]
    adx = dx if dx >= 0 else -dx
    ady = dy if dy >= 0 else -dy
    if adx >= _FAR * e and ady >= _FAR * e:
        return  # apart in both x and y: no relation (all windows below are narrower), no contact
    dz = z[a] - z[b]
    adz = dz if dz >= 0 else -dz
    if adx < e and ady < e and adz < e:
        # Each object contains the ball of radius h around its centre, whatever its
        # orientation: centres closer than the two radii mean interpenetration.
        gap = e - PENETRATION_TOL
        if dx * dx + dy * dy + dz * dz < gap * gap:
            raise UserError(
                f"invalid scene: objects {a} and {b} interpenetrate (centres "
                f"{math.sqrt(dx * dx + dy * dy + dz * dz):.4f} m apart, at least {e:.4f} m needed); "
                "move them apart"
            )
    xy_lim = ON_XY_FRAC * e
    if adx < xy_lim and ady < xy_lim:
        if (1.0 - ON_DZ_TOL) * e < adz < (1.0 + ON_DZ_TOL) * e:
            upper, lower = (a, b) if dz > 0 else (b, a)
            rels.append((ON, upper, lower))  # every support: a bridge is on both
            d2 = dx * dx + dy * dy
            if d2 < best[upper] or (d2 == best[upper] and lower < support[upper]):
                best[upper], support[upper] = d2, lower
        return
    if near and adz < LEVEL_TOL * e:
        perp = NEAR_PERP * e
        if adx < perp:
            if near_lo < dy < near_hi:
                rels.append((NEXT, a, b))
            elif near_lo < -dy < near_hi:
                rels.append((NEXT, b, a))
        if ady < perp:
            if near_lo < dx < near_hi:
                rels.append((FRONT, a, b))
            elif near_lo < -dx < near_hi:
                rels.append((FRONT, b, a))


def analyse(lay: Layout, displacement: float = DEFAULT_DISPLACEMENT, near: bool = True) -> Analysis:
    """Supports, levels and relations of a layout; raises UserError if two objects interpenetrate.

    near=False skips next/front (searches that need only stacks and heights).
    """
    if lay.gen is not None:
        return analyse_general(lay, displacement, near)
    n = lay.n
    x, y, z = lay.x, lay.y, lay.z
    support = [-1] * n
    best = [math.inf] * n
    rels: list[tuple[int, int, int]] = []
    lo, hi = displacement * (1.0 - NEAR_TOL), displacement * (1.0 + NEAR_TOL)
    # _relate inlined (the pairs carry its constants, the same floats): a call with 12 arguments
    # costs more than the tests, and most pairs are apart in both x and y
    for a, b, far, nfar, e, k in lay.pairs[0]:
        dx = x[a] - x[b]
        dy = y[a] - y[b]
        if (dx >= far or dx <= nfar) and (dy >= far or dy <= nfar):
            continue
        adx = dx if dx >= 0 else -dx
        ady = dy if dy >= 0 else -dy
        m = adx if adx > ady else ady
        if m >= e and m >= hi:
            continue  # in line but apart: touching needs both below e, next/front one below hi
        _, _, _, _, gap2, xy_lim, on_lo, on_hi, level_lim, perp, t = k  # t: the pair's relation triples
        dz = z[a] - z[b]
        adz = dz if dz >= 0 else -dz
        if adx < e and ady < e and adz < e and dx * dx + dy * dy + dz * dz < gap2:
            _relate(a, b, x, y, z, lay.h, support, best, [], lo, hi, near)  # raises
        if adx < xy_lim and ady < xy_lim:
            if on_lo < adz < on_hi:
                if dz > 0:
                    upper, lower = a, b
                    rels.append(t[0])  # (ON, a, b); every support: a bridge is on both
                else:
                    upper, lower = b, a
                    rels.append(t[1])  # (ON, b, a)
                d2 = dx * dx + dy * dy
                if d2 < best[upper] or (d2 == best[upper] and lower < support[upper]):
                    best[upper], support[upper] = d2, lower
            continue
        if near and adz < level_lim:
            if adx < perp:
                if lo < dy < hi:
                    rels.append(t[2])  # (NEXT, a, b)
                elif lo < -dy < hi:
                    rels.append(t[3])  # (NEXT, b, a)
            if ady < perp:
                if lo < dx < hi:
                    rels.append(t[4])  # (FRONT, a, b)
                elif lo < -dx < hi:
                    rels.append(t[5])  # (FRONT, b, a)
    return _finish(support, best, rels, z)


def analyse_moved(lay: Layout, old: Analysis, g: int, displacement: float = DEFAULT_DISPLACEMENT,
                  near: bool = True) -> Analysis:
    """The analysis after only object g moved, g having had nothing on it before and after.

    Equal to analyse(lay) in that case (checked by the tests), in O(n) instead of O(n^2): no
    pair without g changes, and g supports nothing, so only g's own relations are new.
    """
    if lay.gen is not None:
        return analyse_general_moved(lay, old, g, displacement, near)
    x, y, z, h = lay.x, lay.y, lay.z, lay.h
    xg, yg, zg = x[g], y[g], z[g]
    old_support = old.support[g]
    s, bs = -1, math.inf  # g's new support and squared offset from it
    mine = None  # g's next/front relations
    lo, hi = displacement * (1.0 - NEAR_TOL), displacement * (1.0 + NEAR_TOL)
    # _relate(g, b) inlined (this loop is the effect model's hot path); the pair order
    # changes nothing: every rule below is symmetric in (g, b) or picks the direction itself
    for b, far, nfar, e, gap2, xy_lim, on_lo, on_hi, level_lim, perp, t in lay.pairs[1][g]:  # t: (g, b)'s triples
        dx = xg - x[b]
        dy = yg - y[b]
        if (dx >= far or dx <= nfar) and (dy >= far or dy <= nfar):
            continue  # most pairs: apart in both x and y, so in no relation and not touching
        adx = dx if dx >= 0 else -dx
        ady = dy if dy >= 0 else -dy
        m = adx if adx > ady else ady
        if m >= e and m >= hi:
            continue  # in line but apart: touching needs both below e, next/front one below hi
        dz = zg - z[b]
        adz = dz if dz >= 0 else -dz
        if adx < e and ady < e and adz < e and dx * dx + dy * dy + dz * dz < gap2:
            n = lay.n
            _relate(g, b, x, y, z, h, [-1] * n, [math.inf] * n, [], lo, hi, near)  # raises
        if adx < xy_lim and ady < xy_lim:
            if on_lo < adz < on_hi:
                d2 = dx * dx + dy * dy
                if mine is None:
                    mine = []
                if dz < 0:  # b would rest on g: not the case this shortcut handles
                    ob = old.best[b]
                    if d2 < ob or (d2 == ob and g < old.support[b]):
                        return analyse(lay, displacement, near)
                    mine.append(t[1])  # (ON, b, g): g is a second support of b (b bridges it)
                else:
                    mine.append(t[0])  # (ON, g, b)
                    if d2 < bs or (d2 == bs and b < s):
                        s, bs = b, d2
            continue
        if near and adz < level_lim:
            if mine is None:
                mine = []
            if adx < perp:
                if lo < dy < hi:
                    mine.append(t[2])  # (NEXT, g, b)
                elif lo < -dy < hi:
                    mine.append(t[3])  # (NEXT, b, g)
            if ady < perp:
                if lo < dx < hi:
                    mine.append(t[4])  # (FRONT, g, b)
                elif lo < -dx < hi:
                    mine.append(t[5])  # (FRONT, b, g)
    # tuples rebuilt only where g's entries changed (through a list: for a few entries cheaper
    # than slicing and joining)
    support = old.support
    if s != old_support:
        edit = list(support)
        edit[g] = s
        support = tuple(edit)
    best = old.best
    if bs != best[g]:
        edit = list(best)
        edit[g] = bs
        best = tuple(edit)
    rels = []
    for r in old.rels:  # a plain loop: a comprehension's own frame costs more for so few
        if r[1] != g and r[2] != g:
            rels.append(r)
    if mine is not None:
        rels += mine
    child = old.child
    level = old.level
    if old_support >= 0 and child[old_support] == g:
        # the next best of the old support's other children (if any) continues its stack
        c = -1
        for i in range(lay.n):
            if support[i] == old_support and (c < 0 or best[i] < best[c] or (best[i] == best[c] and i < c)):
                c = i
        edit = list(child)
        edit[old_support] = c
        child = tuple(edit)
    if s >= 0:  # (ON, g, s) is among g's relations already
        lv = level[s] + 1
        c = child[s]
        if c < 0 or bs < best[c] or (bs == best[c] and g < c):
            edit = list(child)
            edit[s] = g
            child = tuple(edit)
    else:
        lv = 1
    height = old.height
    if level[g] != lv:
        was = level[g]
        edit = list(level)
        edit[g] = lv
        level = tuple(edit)
        # only g's level changed: the maximum moves only if g rises above it or was it
        height = lv if lv > height else (max(level) if was == height else height)
    rels.sort()
    return Analysis(support, child, level, tuple(rels), best, height)


# Per object count: the supports (none), levels (1) and offsets (inf) of a scene with no stack,
# shared by its analyses (tuples: read-only)
_FLAT: dict[int, tuple[tuple, tuple, tuple]] = {}


def _finish(support, best, rels, z) -> Analysis:
    n = len(support)
    if max(support, default=-1) < 0:  # nothing rests on anything: every object on the table
        flat = _FLAT.get(n)
        if flat is None:
            flat = _FLAT[n] = ((-1,) * n, (1,) * n, (math.inf,) * n)
        rels.sort()
        return Analysis(flat[0], flat[0], flat[1], tuple(rels), flat[2], 1 if n else 0)
    child = [-1] * n
    level = [1] * n
    # Supports are strictly lower, so visiting objects bottom-up fills levels in one pass.
    for i in sorted(range(n), key=z.__getitem__):
        s = support[i]
        if s >= 0:  # (ON, i, s) was recorded with every other support of i
            level[i] = level[s] + 1
            c = child[s]
            if c < 0 or best[i] < best[c] or (best[i] == best[c] and i < c):
                child[s] = i
    rels.sort()
    return Analysis(tuple(support), tuple(child), tuple(level), tuple(rels), tuple(best))


_general._finish = _finish  # general.py shares it (an import there would be circular)


# The per-state cache lives in symbolic/cache.py, which imports this module and sets its names
# here too (_CACHE, read, remember, remember_moved, Pending: the names callers have used).
