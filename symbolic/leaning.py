"""Leaning objects whose support is taken away: a tilted box that leans on the grasped object
drops flat where it was (as in the physics: its low end stays, it pivots down about it).

A box is leaning when it is not at rest on a flat face (geometry.settled says how it would lie);
it leans on the grasped object g when its underside touches g's top (within LEAN_TOUCH) where
their footprints overlap, nothing rests on it, and it is not itself one of g's supports. It then
turns flat (yaw kept), its centre moves out from the end that stays down by what the tilt had
taken off its horizontal reach, and it rests on the highest top under its new footprint (or the
table). Used by general_effect.place_general before g is put down, so g lands on the dropped box.

A leaning box whose low end stands on the table has the table as a support too (table_points):
what is put on it stays while the centre of mass is over the hull of its contacts (as in the
physics: a cube stays on a plank leaning at 20 degrees, the friction holds it).
"""

from __future__ import annotations

import math
from itertools import product

from llmscaffold.core.base.types import TABLE_TOP_Z

from .general import _bottom_at, _top_at
from .geometry import FLAT, rotation
from ._fast import pose
from .layout import Layout

LEAN_TOUCH = 0.005  # m: an underside this close to a top touches it (resting contacts sink ~1 mm)
TABLE_TOUCH = 0.003  # m: a corner this close to the table top stands on it
CONTACT_MARGIN = 0.001  # as general_effect


def leaning_on(lay, ana, g: int) -> list[int]:
    """The boxes that lean on g (and on nothing that stays), in index order."""
    gen = lay.gen
    out = []
    for k in range(lay.n):
        if k == g or gen.settled[k] is None or lay.objects[k].shape not in FLAT or ana.child[k] >= 0:
            continue
        # (k's centre may be the lower one: two planks leaning alike, one on the other)
        if _touches(lay, k, g):
            out.append(k)
    return out


def _touches(lay, k: int, g: int) -> bool:
    """Whether k's underside meets g's top where their footprints overlap."""
    gen, x, y, z = lay.gen, lay.x, lay.y, lay.z
    x0, x1 = max(gen.cx[k] - gen.wx[k], gen.cx[g] - gen.wx[g]), min(gen.cx[k] + gen.wx[k], gen.cx[g] + gen.wx[g])
    y0, y1 = max(gen.cy[k] - gen.wy[k], gen.cy[g] - gen.wy[g]), min(gen.cy[k] + gen.wy[k], gen.cy[g] + gen.wy[g])
    if x1 <= x0 or y1 <= y0:
        return False
    # both faces are planes (g's top flat or tilted): their gap is least at a corner of the overlap
    gap = min(_bottom_at(k, px, py, x, y, z, gen) - _top_at(g, px, py, x, y, z, gen) for px in (x0, x1) for py in (y0, y1))
    return -LEAN_TOUCH < gap < LEAN_TOUCH


def drop_flat(lay, g: int, drops: list[int]):
    """The layout with each of drops lying flat (g left out: lifted clear of everything), and
    {object: new orientation}."""
    gen = lay.gen
    x, y, z = list(lay.x), list(lay.y), list(lay.z)
    poses = list(lay.poses)
    turns: dict[int, tuple] = {}
    z[g] = lay.z[g] + 10.0  # in the gripper: above everything, touching nothing
    for k in drops:
        spec, q = lay.objects[k], gen.settled[k]
        x[k], y[k] = _pivoted(spec, poses[k].orientation, lay.x[k], lay.y[k])
        gen = gen.turned(k, spec, q, x, y)
        e = gen.ext[k]
        cx, cy, wx, wy = gen.cx[k], gen.cy[k], gen.wx[k], gen.wy[k]
        top = TABLE_TOP_Z
        for j in range(lay.n):
            if j in (g, k):
                continue
            if (abs(gen.cx[j] - cx) < wx + gen.wx[j] - CONTACT_MARGIN and abs(gen.cy[j] - cy) < wy + gen.wy[j] - CONTACT_MARGIN):
                top = max(top, z[j] + gen.ext[j][5])
        z[k] = top + e[4]
        turns[k] = q
        poses[k] = pose((x[k], y[k], z[k]), q)
    x, y, z = tuple(x), tuple(y), tuple(z)
    return Layout(x, y, z, lay.h, lay.sph, lay.objects, tuple(poses), lay.pairs, gen.moved(x, y)), turns


def _pivoted(spec, q, px: float, py: float) -> tuple[float, float]:
    """The centre of a tilted box once flat, its lower end kept: moved along its long axis away
    from that end by what the tilt took off the half length's horizontal reach."""
    R = rotation(q)
    half = spec.half_extents
    # the long axis (of equal ones, the one nearest the horizontal)
    k = max(range(3), key=lambda c: (half[c], -abs(R[2][c])))
    ux, uy, uz = R[0][k], R[1][k], R[2][k]
    if uz < 0:  # u points from the lower end to the higher one
        ux, uy, uz = -ux, -uy, -uz
    flat = math.hypot(ux, uy)
    if flat < 1e-6:
        return px, py
    grow = half[k] * (1.0 - flat) / flat
    return px + grow * ux, py + grow * uy


def table_points(lay, k: int) -> list[tuple[float, float, float, float]]:
    """The corners of a leaning box that stand on the table, as degenerate contact rectangles
    (x, x, y, y); none for anything else (or a box lying flat)."""
    gen = lay.gen
    if lay.poses is None or gen.settled[k] is None or lay.objects[k].shape not in FLAT:
        return []
    x, y, z = lay.x[k], lay.y[k], lay.z[k]
    if z - gen.ext[k][4] > TABLE_TOP_Z + TABLE_TOUCH:
        return []
    R = rotation(lay.poses[k].orientation)
    a, b, c = lay.objects[k].half_extents
    out = []
    for sa, sb, sc in product((-a, a), (-b, b), (-c, c)):
        if z + R[2][0] * sa + R[2][1] * sb + R[2][2] * sc < TABLE_TOP_Z + TABLE_TOUCH:
            px, py = x + R[0][0] * sa + R[0][1] * sb + R[0][2] * sc, y + R[1][0] * sa + R[1][1] * sb + R[1][2] * sc
            out.append((px, px, py, py))
    return out


def pivot_shift(spec, q, level) -> tuple[float, float]:
    """How far a tilted cube's centre moves across when, let go at orientation q, it lands on its
    lowest edge (or corner) and pivots about it until it lies flat at orientation `level`.
    0 for other shapes: a plank let go tilted does not follow it (in bench/symbolic.py's plank
    sessions it turned 6 predictions the physics agreed with into disagreements, one the other way)."""
    if spec.shape != "cube":
        return 0.0, 0.0
    R, F = rotation(q), rotation(level)
    a, b, c = spec.half_extents
    corners = [tuple(R[r][0] * sa + R[r][1] * sb + R[r][2] * sc for r in range(3))
               for sa, sb, sc in product((-a, a), (-b, b), (-c, c))]
    low = min(v[2] for v in corners)
    edge = [v for v in corners if v[2] < low + TABLE_TOUCH]
    p = [sum(v[r] for v in edge) / len(edge) for r in range(3)]
    # the turn T = F R^T; the centre ends at p + T (0 - p)
    t = [[sum(F[i][k] * R[j][k] for k in range(3)) for j in range(3)] for i in range(2)]
    return (p[0] - sum(t[0][j] * p[j] for j in range(3)), p[1] - sum(t[1][j] * p[j] for j in range(3)))
