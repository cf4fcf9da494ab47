"""Reading scenes that hold shapes beyond cubes and spheres: footprints, supports, relations.

Scenes of cubes and spheres only keep the paper-era fast path (symbolic/scene.py); a scene with
any cylinder, cone, plank or tall box is read here, every object (cubes and spheres too) by its
world-axis extents at its orientation (symbolic.geometry.extents, cached per orientation):

- on(a, b): a's lowest point is at b's highest within ON_DZ_TOL of their two reaches (a's below
  its centre, b's above it), their footprint boxes overlap by ON_XY_FRAC of their summed
  half-widths on both axes, and the two touch: at most contact.ON_CONTACT_TOL apart (the solids'
  distance, symbolic/contact.py; for boxes square to the axes, the gap between their faces). A
  plank across two cubes is on both; a tilted plank is not on a plank beside it that it does not
  touch. Levels and stacks follow the primary support, the horizontally closest.
- next / front: as for cubes (centres about +d apart in y / x, within NEAR_PERP of the two
  half-widths across), bottoms level within LEVEL_TOL of the two half-widths.
- interpenetration: centres closer than the two inner radii (a cone's is a quarter of its width).
"""

from __future__ import annotations

import math
from operator import add as _add

from llmscaffold.core.base.types import TABLE_TOP_Z, UserError

from .contact import ON_CONTACT_TOL, Solid, touching
from .geometry import extents, inner_radius, rotation, settled, too_wide
from .tolerances import (
    BELOW_TABLE_TOL, FRONT, LEVEL_TOL, NEAR_PERP, NEAR_TOL, NEXT, ON, ON_DZ_TOL, ON_XY_FRAC, PAPER,
    PENETRATION_TOL, off_table,
)

_SLACK = 0.02  # m: more than footprint centres and centres of mass differ (a lying cone's, 6 mm)
TILT_FLAT = 0.9  # |cos| of the axis tilt above which a cylinder counts as upright (flat top)
_EXT: dict[tuple, tuple] = {}
_finish = None  # scene._finish (levels and stacks from supports), set by scene.py, which imports this module


class Gen:
    """Per-object numbers of a general layout (tuples, indexed like the objects)."""

    __slots__ = ("ext", "cx", "cy", "wx", "wy", "ox", "oy", "flat_top", "round_bottom", "r", "inner", "wide",
                 "plane", "settled", "solid")

    def __init__(self, ext, x, y, flat_top, round_bottom, r, inner, wide, plane, settled, solid,
                 shared=None) -> None:
        self.ext = ext
        """extents(): (-x, +x, -y, +y, -z, +z) reach from the centre of mass."""
        if shared is None:
            self.ox = tuple(0.5 * (e[1] - e[0]) for e in ext)
            """Offsets of the footprint box centres from the centres of mass (a lying cone's is not 0)."""
            self.oy = tuple(0.5 * (e[3] - e[2]) for e in ext)
            self.wx = tuple(0.5 * (e[0] + e[1]) for e in ext)
            """Footprint half-widths."""
            self.wy = tuple(0.5 * (e[2] + e[3]) for e in ext)
        else:  # a layout of the same objects and orientations
            self.ox, self.oy, self.wx, self.wy = shared.ox, shared.oy, shared.wx, shared.wy
        self.cx = tuple(map(_add, x, self.ox))
        """Footprint box centres."""
        self.cy = tuple(map(_add, y, self.oy))
        self.settled = settled
        """geometry.settled: the orientation each settles into when let go (None if at rest)."""
        self.solid = solid
        """contact.Solid: the shape at its orientation, for the contact test of 'on'."""
        self.flat_top = flat_top
        """Whether things can rest on it: boxes, an upright cylinder (not a sphere, a cone, a lying cylinder)."""
        self.round_bottom = round_bottom
        """Whether it rolls off anything not flat under it: a sphere, a lying cylinder."""
        self.r = r
        """Half the object's width (next/front windows scale with it)."""
        self.inner = inner
        """geometry.inner_radius."""
        self.wide = wide
        """geometry.too_wide: the gripper cannot close on it."""
        self.plane = plane
        """(nx, ny, nz, t): the unit normal of its top face (nz > 0) and the face's distance from
        the centre, for boxes and upright cylinders (tilted ones too); None for round shapes."""

    def turned(self, i: int, spec, q, x, y) -> "Gen":
        """The same, object i at orientation q."""
        e, f, b, w, pl, _, so = _ext(spec, q)

        def put(t, v):
            return t[:i] + (v,) + t[i + 1:]

        return Gen(put(self.ext, e), x, y, put(self.flat_top, f), put(self.round_bottom, b), self.r, self.inner,
                   put(self.wide, w), put(self.plane, pl), put(self.settled, None), put(self.solid, so))

    def moved(self, x, y) -> "Gen":
        """The same objects and orientations at new positions."""
        return Gen(self.ext, x, y, self.flat_top, self.round_bottom, self.r, self.inner, self.wide, self.plane,
                   self.settled, self.solid, self)


def _ext(spec, q) -> tuple:
    key = (spec.shape, spec.size, q)
    hit = _EXT.get(key)
    if hit is None:
        if len(_EXT) >= 4096:
            _EXT.clear()
        hit = _EXT[key] = (*_kind(spec, q), too_wide(spec, q), _plane(spec, q), settled(spec, q), Solid(spec, q))
    return hit


def _kind(spec, q) -> tuple:
    e = extents(spec, q)
    shape = spec.shape
    if shape == "cylinder":
        x, y, _, _ = q
        up = abs(1 - 2 * (x * x + y * y))  # |world z of the axis|
        return e, up > TILT_FLAT, up < 1 - TILT_FLAT
    return e, shape in ("cube", "plank", "tall_box"), shape == "sphere"


def _plane(spec, q):
    """The top face of a box or an upright cylinder: the body axis nearest the vertical."""
    if spec.shape not in ("cube", "plank", "tall_box", "cylinder"):
        return None
    R = rotation(q)
    if spec.shape == "cylinder":
        k, t = 2, 0.5 * spec.size
    else:
        k = max(range(3), key=lambda c: abs(R[2][c]))
        t = spec.half_extents[k]
    sign = 1.0 if R[2][k] >= 0 else -1.0
    n = (sign * R[0][k], sign * R[1][k], sign * R[2][k])
    if n[2] < 1 - TILT_FLAT:  # a cylinder on its side has no flat top
        return None
    return (n[0], n[1], n[2], t)


def _top_at(i: int, px: float, py: float, x, y, z, gen: Gen) -> float:
    """Height of object i's top above the point (px, py) (its highest point for round shapes)."""
    pl = gen.plane[i]
    if pl is None:
        return z[i] + gen.ext[i][5]
    return z[i] + (pl[3] - pl[0] * (px - x[i]) - pl[1] * (py - y[i])) / pl[2]


def _bottom_at(i: int, px: float, py: float, x, y, z, gen: Gen) -> float:
    """Height of object i's bottom above the point (px, py) (its lowest point for round shapes)."""
    pl = gen.plane[i]
    if pl is None:
        return z[i] - gen.ext[i][4]
    return z[i] - (pl[3] + pl[0] * (px - x[i]) + pl[1] * (py - y[i])) / pl[2]


def general(objects) -> bool:
    """Whether a scene with these objects is read here (it holds a shape beyond cube and sphere)."""
    for o in objects:
        if o.shape not in PAPER:
            return True
    return False


def gen_of(objects, poses, x, y, z) -> Gen:
    """The general numbers of a scene (positions read and checked by the caller), checking that
    nothing is below the table top (or below the floor, beside the table)."""
    key = tuple([(o.shape, o.size, p.orientation) for o, p in zip(objects, poses)])
    t = _GENS.get(key)
    if t is None:
        t = _template(objects, poses)
        if len(_GENS) >= 1024:
            _GENS.clear()
        _GENS[key] = t
    for i, e in enumerate(t.ext):
        below = e[4]
        if z[i] < TABLE_TOP_Z + below - BELOW_TABLE_TOL:
            if not (off_table(x[i], y[i], z[i]) and z[i] >= below - BELOW_TABLE_TOL):
                where = "the floor" if off_table(x[i], y[i], z[i]) else "the table top"
                raise UserError(f"invalid scene: object {i} ({objects[i].name}) is below {where} (centre z = "
                                f"{z[i]:.4f} m, its lowest point {below:.4f} m below it); lift it onto the table, "
                                "or off it onto the floor")
    return t.moved(x, y)


# The orientation-dependent numbers of a set of objects, per (shape, size, orientation) of each:
# most states of a session or a benchmark share them (only the moved object's pose changes, and
# it keeps its orientation). Bounded.
_GENS: dict[tuple, Gen] = {}


def _template(objects, poses) -> Gen:
    ext, flat, rnd, r, inner, wide, plane, rest, solid = [], [], [], [], [], [], [], [], []
    for o, p in zip(objects, poses):
        e, f, b, w, pl, st, so = _ext(o, p.orientation)
        rest.append(None if st == p.orientation else st)
        ext.append(e), flat.append(f), rnd.append(b), r.append(0.5 * o.size), inner.append(inner_radius(o))
        wide.append(w), plane.append(pl), solid.append(so)
    zero = (0.0,) * len(ext)
    return Gen(tuple(ext), zero, zero, tuple(flat), tuple(rnd), tuple(r), tuple(inner), tuple(wide), tuple(plane),
               tuple(rest), tuple(solid))


def _pair(a: int, b: int, x, y, z, gen: Gen, rels, cand, lo, hi, near) -> None:
    """The relations of objects a and b (support candidates go to cand as (upper, lower, d2))."""
    cx, cy, wx, wy = gen.cx, gen.cy, gen.wx, gen.wy
    dx = cx[a] - cx[b]
    dy = cy[a] - cy[b]
    ex, ey = wx[a] + wx[b], wy[a] + wy[b]
    adx = dx if dx >= 0 else -dx
    ady = dy if dy >= 0 else -dy
    if adx >= ex and ady >= ey and adx >= hi + ex and ady >= hi + ey:
        return
    ea, eb = gen.ext[a], gen.ext[b]
    px, py, pz = x[a] - x[b], y[a] - y[b], z[a] - z[b]
    gap = gen.inner[a] + gen.inner[b] - PENETRATION_TOL
    if px * px + py * py + pz * pz < gap * gap:
        raise UserError(f"invalid scene: objects {a} and {b} interpenetrate (centres "
                        f"{math.sqrt(px * px + py * py + pz * pz):.4f} m apart, at least {gap:.4f} m needed); "
                        "move them apart")
    if adx < ON_XY_FRAC * ex and ady < ON_XY_FRAC * ey:
        # faces compared above the middle of the footprints' overlap (tilted boxes by their planes)
        mx = 0.5 * (max(cx[a] - wx[a], cx[b] - wx[b]) + min(cx[a] + wx[a], cx[b] + wx[b]))
        my = 0.5 * (max(cy[a] - wy[a], cy[b] - wy[b]) + min(cy[a] + wy[a], cy[b] + wy[b]))
        if pz >= 0:
            upper, lower = a, b
        else:
            upper, lower = b, a
        gap = _bottom_at(upper, mx, my, x, y, z, gen) - _top_at(lower, mx, my, x, y, z, gen)
        tol = ON_DZ_TOL * (gen.ext[upper][4] + gen.ext[lower][5])
        if -tol < gap < tol and _touch(upper, lower, gap, x, y, z, gen):
            cand.append((upper, lower, dx * dx + dy * dy))
            return
    if not near:
        return
    bot = (z[a] - ea[4]) - (z[b] - eb[4])
    # bottoms level within LEVEL_TOL of the two half-widths (as for cubes): less than the height of
    # anything one of them could stand on, however tall they are themselves
    if (bot if bot >= 0 else -bot) >= LEVEL_TOL * (gen.r[a] + gen.r[b]):
        return
    perp = NEAR_PERP * (gen.r[a] + gen.r[b])
    if (px if px >= 0 else -px) < perp:
        if lo < py < hi:
            rels.append((NEXT, a, b))
        elif lo < -py < hi:
            rels.append((NEXT, b, a))
    if (py if py >= 0 else -py) < perp:
        if lo < px < hi:
            rels.append((FRONT, a, b))
        elif lo < -px < hi:
            rels.append((FRONT, b, a))


def _touch(u: int, lo: int, gap: float, x, y, z, gen: Gen) -> bool:
    """Whether u, above lo by `gap` over their footprints' overlap, is within ON_CONTACT_TOL of it."""
    su, sl = gen.solid[u], gen.solid[lo]
    if su.aligned and sl.aligned:
        return gap < ON_CONTACT_TOL  # boxes square to the axes: that gap is their distance
    # the face planes and footprint boxes of a tilted or turned object can meet where the object is
    # not (a tilted plank's plane over a plank beside it): the solids decide
    key = (su, sl, x[u] - x[lo], y[u] - y[lo], z[u] - z[lo])
    hit = _TOUCH.get(key)
    if hit is None:
        if len(_TOUCH) >= 8192:
            _TOUCH.clear()
        hit = _TOUCH[key] = touching(su, (x[u], y[u], z[u]), sl, (x[lo], y[lo], z[lo]))
    return hit


_TOUCH: dict[tuple, bool] = {}  # (solid, solid, offset) -> touching; bounded


def analyse_general(lay, displacement: float, near: bool = True):
    """Supports, levels and relations of a general layout (an Analysis, as scene.analyse)."""
    n = lay.n
    x, y, z, gen = lay.x, lay.y, lay.z, lay.gen
    rels: list = []
    cand: list = []
    lo, hi = displacement * (1.0 - NEAR_TOL), displacement * (1.0 + NEAR_TOL)
    cx, cy, wx, wy, r = gen.cx, gen.cy, gen.wx, gen.wy, gen.r
    far = hi + _SLACK
    for a in range(n):
        for b in range(a + 1, n):
            # neither touching nor in a next/front window: no relation (inline: most pairs, and
            # the call costs more than the test)
            dx, dy = cx[a] - cx[b], cy[a] - cy[b]
            adx = dx if dx >= 0 else -dx
            ady = dy if dy >= 0 else -dy
            perp = NEAR_PERP * (r[a] + r[b]) + _SLACK
            if not ((adx < wx[a] + wx[b] + _SLACK and ady < wy[a] + wy[b] + _SLACK)
                    or (adx < perp and ady < far) or (ady < perp and adx < far)):
                continue
            _pair(a, b, x, y, z, gen, rels, cand, lo, hi, near)
    support = [-1] * n
    best = [math.inf] * n
    for upper, lower, d2 in cand:
        rels.append((ON, upper, lower))
        if d2 < best[upper] or (d2 == best[upper] and lower < support[upper]):
            best[upper], support[upper] = d2, lower
    return _finish(support, best, rels, z)  # a support's centre is below what it carries


def analyse_general_moved(lay, old, g: int, displacement: float, near: bool = True):
    """analyse_general after only g moved, nothing resting on g before or after; O(n)."""
    x, y, z, gen = lay.x, lay.y, lay.z, lay.gen
    rels = [r for r in old.rels if r[1] != g and r[2] != g]
    cand: list = []
    lo, hi = displacement * (1.0 - NEAR_TOL), displacement * (1.0 + NEAR_TOL)
    cx, cy, wx, wy, r = gen.cx, gen.cy, gen.wx, gen.wy, gen.r
    gx, gy, gwx, gwy, gr = cx[g], cy[g], wx[g] + _SLACK, wy[g] + _SLACK, r[g]
    far = hi + _SLACK
    for b in range(lay.n):
        if b != g:
            dx, dy = gx - cx[b], gy - cy[b]
            adx = dx if dx >= 0 else -dx
            ady = dy if dy >= 0 else -dy
            perp = NEAR_PERP * (gr + r[b]) + _SLACK
            if not ((adx < gwx + wx[b] and ady < gwy + wy[b]) or (adx < perp and ady < far)
                    or (ady < perp and adx < far)):
                continue  # as in analyse_general
            _pair(g, b, x, y, z, gen, rels, cand, lo, hi, near)
    support = list(old.support)
    best = list(old.best)
    support[g], best[g] = -1, math.inf
    for upper, lower, d2 in cand:
        if upper != g:
            return analyse_general(lay, displacement, near)  # something rests on g: the long way
        rels.append((ON, upper, lower))
        if d2 < best[g] or (d2 == best[g] and lower < support[g]):
            best[g], support[g] = d2, lower
    return _finish(support, best, rels, z)  # a support's centre is below what it carries
