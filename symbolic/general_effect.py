"""The effect model for scenes with shapes beyond cubes and spheres (see symbolic/effect.py for the
semantics it shares with the paper-era fast path).

- Grasp: the top of the source's stack; too_wide (nothing changes) if the gripper cannot close
  on it (symbolic.geometry.too_wide), as the physics says.
- Descent: the object keeps its orientation (a tilted box settles flat, a cube pivoting about its
  low edge: symbolic/leaning.py); it stops on the highest top whose footprint box overlaps its
  own (a sphere meets a box at the nearest point of its face, a tilted top is met where it is
  highest over the overlap); tops level within TOP_TOL all carry it.
- Stability: nothing rests on a sphere, a cone or a lying cylinder: what is let go on one falls
  (and knocks a lying cylinder that is up on something off it, unless it is round itself).
  A sphere or a lying cylinder rests on a flat top only with its centre over it (else it rolls
  off). Anything else stays when its centre of mass is over the support polygon (the convex hull
  of its contacts with every flat support: a plank across two cubes), STABLE_FRAC inside; and
  the centre of mass of everything above each object of the stack must stay over that object's
  support polygon (a leaning box's corners on the table among its supports), else that part topples.
- A long object (a plank) tipping over an edge leans: its far end on the table (or on a lower flat
  top under it), the rest on the edge, tilted (its orientation changes).
- A tilted box leaning on the grasped object drops flat where it was (symbolic/leaning.py),
  before the grasped object is put down.
- Fallen objects land on the table beside the column (or just clear of the edge they tipped
  over, or of the round thing on the table whose edge they slipped off: general_falls.py), in
  the orientation they had, touching nothing and in no relation.
"""

from __future__ import annotations

import math

from llmscaffold.core.base.types import TABLE_TOP_Z, TABLE_X, TABLE_Y, UserError

from .falls import STABLE_FRAC
from .general import _top_at, analyse_general
from .general_falls import _clash, _drop_beside, _on_table, _slide_off, _slip_beside
from .geometry import _quat_mul, inside_hull as _inside
from .layout import Layout
from .leaning import drop_flat, leaning_on, pivot_shift, table_points

CONTACT_MARGIN = 0.001  # as effect.py
TOP_TOL = 0.003
REACH_CENTRE_Z = 0.3264
REACH_RADIUS = 1.3114
_OFF_TABLE, _UNREACHABLE, _TOO_WIDE = 1, 2, 3
KNOCK_OFF = True  # a lying cylinder up on something is knocked off by what lands on it (as in the physics)
LEAN_REACH = 1.5  # a tipping object leans on the table if its far end reaches this many support heights out


def place_general(lay, ana, source: int, target: int, position: int, displacement: float):
    """Where everything ends up: (grasped, xs, ys, zs, fallen objects, what it landed on or -1,
    {object: new orientation} of those that turned), or an int failure code (1 off the table,
    2 unreachable, 3 too wide)."""
    x, y, z, gen = lay.x, lay.y, lay.z, lay.gen
    if z[source] < TABLE_TOP_Z or z[target] < TABLE_TOP_Z:
        return _OFF_TABLE
    g = ana.top_of(source)
    rx, ry = x[target], y[target]
    if position == 1:
        ry += displacement
    elif position == 2:
        rx += displacement
    if not (TABLE_X[0] < rx < TABLE_X[1] and TABLE_Y[0] < ry < TABLE_Y[1]):
        return _OFF_TABLE
    if gen.wide[g]:
        return _TOO_WIDE
    ext = gen.ext
    eg = ext[g]
    drops: list[int] = []
    turns: dict[int, tuple] = {}
    gx0, gy0, gz0 = x[g], y[g], z[g]
    if lay.poses is not None and any(s is not None for s in gen.settled):
        drops = leaning_on(lay, ana, g)
        if drops:  # what leaned on g drops flat before g is put down
            lay2, more = drop_flat(lay, g, drops)
            try:
                ana = analyse_general(lay2, displacement)
            except UserError:  # it would drop into something: left as it was
                drops = []
            else:
                lay, gen, x, y, z = lay2, lay2.gen, lay2.x, lay2.y, lay2.z
                ext = gen.ext
                eg = ext[g]
                turns.update(more)
    if lay.poses is not None and not gen.round_bottom[g]:
        # let go, a tilted object (a plank that leaned) settles flat on what it meets
        level = gen.settled[g]
        if level is not None:
            turns[g] = level
            # it lands on its lowest edge and pivots about it, flat
            dx, dy = pivot_shift(lay.objects[g], lay.poses[g].orientation, level)
            rx, ry = rx + dx, ry + dy
            gen = gen.turned(g, lay.objects[g], level, x, y)
            lay = Layout(x, y, z, lay.h, lay.sph, lay.objects, lay.poses, lay.pairs, gen)
            ext = gen.ext
            eg = ext[g]
    # g's footprint box at the release point (its centre of mass at rx, ry)
    gcx, gcy = rx + 0.5 * (eg[1] - eg[0]), ry + 0.5 * (eg[3] - eg[2])
    gwx, gwy = 0.5 * (eg[0] + eg[1]), 0.5 * (eg[2] + eg[3])
    land, cz, off = -1, TABLE_TOP_Z + eg[4], 0.0
    level: list[int] = []
    sph = lay.sph
    for j in range(lay.n):
        if j == g:
            continue
        dx, dy = gen.cx[j] - gcx, gen.cy[j] - gcy
        ex, ey = gwx + gen.wx[j] - CONTACT_MARGIN, gwy + gen.wy[j] - CONTACT_MARGIN
        if not (-ex < dx < ex and -ey < dy < ey):
            continue
        if sph[j] or sph[g]:
            c = _round_contact(lay, g, j, rx, ry, gcx, gcy)
            if c is None:
                continue
        elif lay.objects[j].shape == "cone" and ext[j][5] > 2.99 * ext[j][4]:  # an upright cone
            # its slant rises to the apex: g meets it where its footprint comes nearest the axis
            r = gen.r[j]
            qx = max(0.0, abs(x[j] - gcx) - gwx)
            qy = max(0.0, abs(y[j] - gcy) - gwy)
            d = math.sqrt(qx * qx + qy * qy)
            if d >= r - CONTACT_MARGIN:
                continue
            c = z[j] - ext[j][4] + 2.0 * r * (1.0 - d / r) + eg[4]  # a cone as tall as it is wide
        elif gen.settled[j] is not None and gen.plane[j] is not None:  # a tilted top (a leaning plank)
            # g's flat bottom meets the plane at its highest over their footprints' overlap: a corner
            x0, x1 = max(gcx - gwx, gen.cx[j] - gen.wx[j]), min(gcx + gwx, gen.cx[j] + gen.wx[j])
            y0, y1 = max(gcy - gwy, gen.cy[j] - gen.wy[j]), min(gcy + gwy, gen.cy[j] + gen.wy[j])
            c = max(_top_at(j, px, py, x, y, z, gen) for px in (x0, x1) for py in (y0, y1)) + eg[4]
        else:
            c = z[j] + ext[j][5] + eg[4]
        d2 = (x[j] - rx) ** 2 + (y[j] - ry) ** 2
        if c > cz + TOP_TOL:
            land, off, cz, level = j, d2, c, [j]
        elif c > cz - TOP_TOL and land >= 0:
            level.append(j)
            if d2 < off:
                land, off = j, d2
            cz = max(c, cz)
    gz = gz0 - REACH_CENTRE_Z
    rz = cz + 0.001 - REACH_CENTRE_Z
    reach2 = REACH_RADIUS * REACH_RADIUS
    if gx0 * gx0 + gy0 * gy0 + gz * gz > reach2 or rx * rx + ry * ry + rz * rz > reach2:
        return _UNREACHABLE
    nx, ny, nz = list(x), list(y), list(z)
    nx[g], ny[g], nz[g] = rx, ry, cz
    falling: list[int] = []
    if land >= 0:
        falling = _settle(lay, ana, g, land, level, rx, ry, nx, ny, nz, displacement, turns)
    return g, nx, ny, nz, falling + [k for k in drops if k not in falling], land, turns


def _round_contact(lay, g: int, j: int, rx: float, ry: float, gcx: float, gcy: float):
    """Centre height of g (centre of mass at rx, ry; footprint centre gcx, gcy) on first touching j
    when one of them is a sphere; None if it passes beside it."""
    gen, z = lay.gen, lay.z
    if lay.sph[g] and lay.sph[j]:
        dx, dy = lay.x[j] - rx, lay.y[j] - ry
        r = gen.r[g] + gen.r[j]
        d2 = dx * dx + dy * dy
        return z[j] + math.sqrt(r * r - d2) if d2 < r * r else None
    if lay.sph[g]:  # a sphere lowered onto j: it meets the nearest point of j's footprint box
        ox, oy, wx, wy, r = rx - gen.cx[j], ry - gen.cy[j], gen.wx[j], gen.wy[j], gen.r[g]
    else:  # g lowered onto a sphere
        ox, oy, wx, wy, r = lay.x[j] - gcx, lay.y[j] - gcy, gen.wx[g], gen.wy[g], gen.r[j]
    qx = max(0.0, abs(ox) - wx)
    qy = max(0.0, abs(oy) - wy)
    rho2 = qx * qx + qy * qy
    if rho2 >= (r - CONTACT_MARGIN) ** 2:
        return None
    rise = math.sqrt(r * r - rho2)
    if lay.sph[g]:
        return z[j] + gen.ext[j][5] + rise
    return z[j] + rise + gen.ext[g][4]


def _rects(lay, g: int, supports, cx: float, cy: float):
    """Contact rectangles (x0, x1, y0, y1) of g's footprint box at (cx, cy) with each support's top."""
    gen = lay.gen
    gwx, gwy = gen.wx[g], gen.wy[g]
    out = []
    for j in supports:
        x0, x1 = max(cx - gwx, gen.cx[j] - gen.wx[j]), min(cx + gwx, gen.cx[j] + gen.wx[j])
        y0, y1 = max(cy - gwy, gen.cy[j] - gen.wy[j]), min(cy + gwy, gen.cy[j] + gen.wy[j])
        if x1 > x0 and y1 > y0:
            out.append((x0, x1, y0, y1))
    return out


def _settle(lay, ana, g: int, land: int, level, rx: float, ry: float, nx, ny, nz, displacement: float, turns):
    """What falls when g is let go at (rx, ry) on the supports `level` (land the closest)."""
    gen = lay.gen
    flat = [j for j in level if gen.flat_top[j]]
    falling: list[int] = []
    if not flat:  # nothing rests on a sphere, a cone or a lying cylinder
        falling = [g]
        if not gen.round_bottom[g] and _slip_beside(lay, ana, g, level, rx, ry, nx, ny, nz):
            return falling
        # a lying cylinder up on something is knocked off it and rolls away (a sphere stays put);
        # not by a round object (a lying cylinder rolls off it and leaves it there)
        if KNOCK_OFF and not gen.round_bottom[g]:
            falling += [j for j in level if gen.round_bottom[j] and not lay.sph[j] and ana.support[j] >= 0
                        and ana.child[j] < 0]
    elif gen.round_bottom[g]:  # it rolls off unless its centre is over a flat top (not a tilted one)
        if not any(abs(rx - gen.cx[j]) <= gen.wx[j] and abs(ry - gen.cy[j]) <= gen.wy[j] for j in flat
                   if gen.settled[j] is None):
            falling = [g]
    else:
        eg = gen.ext[g]
        cx, cy = rx + 0.5 * (eg[1] - eg[0]), ry + 0.5 * (eg[3] - eg[2])
        rects = _rects(lay, g, flat, cx, cy)
        margin = (1.0 - STABLE_FRAC) * min(gen.r[j] for j in flat)
        if not rects or not _inside(rects, rx, ry, margin):
            if ((len(level) == 1 and _lean(lay, g, flat[0], rx, ry, nz[g], nx, ny, nz, turns))
                    or _slide_off(lay, g, land if land in flat else flat[0], rx, ry, nx, ny, nz)):
                return [g]
            falling = [g]
        else:
            falling = _toppling(lay, ana, g, land, nx, ny)
    if falling:
        column = ana.base_of(land)
        _drop_beside(lay, falling, lay.x[column], lay.y[column], rx - lay.x[land], ry - lay.y[land],
                     nx, ny, nz, displacement)
    return falling


def _supports(ana, k: int):
    return [o for c, s, o in ana.rels if c == 0 and s == k]


def _toppling(lay, ana, g: int, land: int, nx, ny):
    """The part above the first object (bottom-most failure wins) whose support polygon no longer
    holds the centre of mass of what rests on it."""
    m = lay.objects[g].mass
    return _topples_below(lay, ana, [g], m, m * nx[g], m * ny[g], land, nx, ny)


def _topples_below(lay, ana, part, mass: float, mx: float, my: float, k: int, nx, ny) -> list[int]:
    """What falls of `part` (mass, first moments) resting on k, walking down k's stack."""
    gen = lay.gen
    support = ana.support
    part = list(part)
    falling: list[int] = []
    while k >= 0:
        mk = lay.objects[k].mass
        part.append(k)
        mass += mk
        mx += mk * nx[k]
        my += mk * ny[k]
        under = [j for j in _supports(ana, k) if gen.flat_top[j]]
        if support[k] < 0 or not under:
            break
        ek = gen.ext[k]
        kx, ky = nx[k] + 0.5 * (ek[1] - ek[0]), ny[k] + 0.5 * (ek[3] - ek[2])
        rects = _rects(lay, k, under, kx, ky)
        margin = (1.0 - STABLE_FRAC) * min(gen.r[j] for j in under)
        feet = table_points(lay, k) if rects else []
        if feet and _inside(rects + feet, mx / mass, my / mass, margin):
            # a leaning box, its low end on the table: the stacks under its high end carry a share
            below = _shared(lay, ana, k, under, kx, ky, mass / (len(rects) + 1), nx, ny)
            return part + below if below else falling
        if not rects or not _inside(rects, mx / mass, my / mass, margin):
            falling = list(part)
        elif len(rects) > 1:
            # A bridge (a plank across two stacks): each stack carries a share of the load at its
            # contact patch, not the whole load at the bridge's centre of mass.
            below = _shared(lay, ana, k, under, kx, ky, mass / len(rects), nx, ny)
            return part + below if below else falling
        k = support[k]
    return falling


def _shared(lay, ana, k: int, under, kx: float, ky: float, share: float, nx, ny) -> list[int]:
    """What falls of the stacks under k when each carries `share` at its contact patch with k."""
    below: list[int] = []
    for j in under:
        for x0, x1, y0, y1 in _rects(lay, k, [j], kx, ky):
            cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
            below += _topples_below(lay, ana, [], share, share * cx, share * cy, j, nx, ny)
    return below


def _lean(lay, g: int, land: int, rx: float, ry: float, cz: float, nx, ny, nz, turns) -> bool:
    """A long object (a plank) let go with its centre of mass beyond land's edge tips over the edge
    until its far end meets the table (or a lower flat top under it), and leans there (its new
    orientation goes to turns). False if it is too short to reach down."""
    gen = lay.gen
    if lay.poses is None:
        return False
    eg = gen.ext[g]
    dx, dy = rx - gen.cx[land], ry - gen.cy[land]
    along_x = abs(dx) * gen.wy[land] >= abs(dy) * gen.wx[land]
    sign = math.copysign(1.0, dx if along_x else dy)
    if along_x:
        edge = gen.cx[land] + sign * gen.wx[land]
        beyond, half = max(0.003, sign * (rx - edge)), gen.wx[g]
    else:
        edge = gen.cy[land] + sign * gen.wy[land]
        beyond, half = max(0.003, sign * (ry - edge)), gen.wy[g]
    # land's top at the edge it tips over (a tilted land's is not where g was let go)
    top = _top_at(land, edge, ry, lay.x, lay.y, nz, gen) if along_x else _top_at(land, rx, edge, lay.x, lay.y, nz, gen)
    if gen.plane[land] is None:
        top = cz - eg[4]
    height = top - TABLE_TOP_Z
    far = beyond + half  # from the edge to g's far end
    # the far end comes down on the highest flat top under it (below land's), else on the table
    ex_, ey_ = (edge + sign * far, ry) if along_x else (rx, edge + sign * far)
    for j in range(lay.n):
        if j != g and j != land and gen.flat_top[j] and abs(ex_ - gen.cx[j]) < gen.wx[j] \
                and abs(ey_ - gen.cy[j]) < gen.wy[j] and nz[j] + gen.ext[j][5] < top - 0.01:
            height = min(height, top - nz[j] - gen.ext[j][5])
    if height <= 0 or far < LEAN_REACH * height:
        return False
    tilt = math.asin(height / far)
    t = eg[4]  # half its thickness
    along = edge + sign * (beyond * math.cos(tilt) + t * math.sin(tilt))
    z = top - beyond * math.sin(tilt) + t * math.cos(tilt)
    px, py = (along, ry) if along_x else (rx, along)
    if not _on_table(lay, g, px, py) or _clash(lay, g, px, py, z, nx, ny, nz):
        return False
    # the far end goes down: about +y by +tilt for a far end at +x, about +x by -tilt at +y
    half_turn = 0.5 * sign * tilt
    rot = (0.0, math.sin(half_turn), 0.0, math.cos(half_turn)) if along_x else (-math.sin(half_turn), 0.0, 0.0,
                                                                                  math.cos(half_turn))
    turns[g] = _quat_mul(rot, turns.get(g, lay.poses[g].orientation))
    nx[g], ny[g], nz[g] = px, py, z
    return True
