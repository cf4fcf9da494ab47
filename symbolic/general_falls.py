"""Where objects of scenes beyond cubes and spheres go when they do not stay where they were
let go (symbolic/general_effect.py; falls.py is the cube and sphere path's): off an edge just
clear of it, off a round thing's edge beside it, else on the table beside the column, touching
nothing and in no relation."""

from __future__ import annotations

import math

from llmscaffold.core.base.types import TABLE_TOP_Z, TABLE_X, TABLE_Y

from .falls import FALL_GAP, in_window
from .layout import LEVEL_TOL, NEAR_TOL

CONTACT_MARGIN = 0.001  # as general_effect


def _clash(lay, i: int, px: float, py: float, pz: float, nx, ny, nz) -> bool:
    """Whether object i at (px, py, pz) would be inside another (their inner balls overlap)."""
    gen = lay.gen
    for j in range(lay.n):
        if j != i:
            lim = gen.inner[i] + gen.inner[j]
            if (px - nx[j]) ** 2 + (py - ny[j]) ** 2 + (pz - nz[j]) ** 2 < lim * lim:
                return True
    return False


def _clear(lay, i: int, px: float, py: float, nx, ny, others) -> bool:
    gen = lay.gen
    for j in others:
        if j != i and abs(px - nx[j]) < gen.wx[i] + gen.wx[j] and abs(py - ny[j]) < gen.wy[i] + gen.wy[j]:
            return False
    return True


def _on_table(lay, i: int, px: float, py: float) -> bool:
    gen = lay.gen
    return (TABLE_X[0] + gen.wx[i] < px < TABLE_X[1] - gen.wx[i]
            and TABLE_Y[0] + gen.wy[i] < py < TABLE_Y[1] - gen.wy[i])


def _slide_off(lay, g: int, land: int, rx: float, ry: float, nx, ny, nz) -> bool:
    """g let go over the edge of land's top tips off it and lands just clear, near the release
    point; False if that spot is taken."""
    gen = lay.gen
    dx, dy = rx - gen.cx[land], ry - gen.cy[land]
    px, py = rx, ry
    if abs(dx) * gen.wy[land] >= abs(dy) * gen.wx[land]:  # overhangs most along x
        px = gen.cx[land] + math.copysign(gen.wx[g] + gen.wx[land] + FALL_GAP, dx if dx else 1.0)
    else:
        py = gen.cy[land] + math.copysign(gen.wy[g] + gen.wy[land] + FALL_GAP, dy if dy else 1.0)
    if not _on_table(lay, g, px, py) or not _clear(lay, g, px, py, nx, ny, range(lay.n)):
        return False
    nx[g], ny[g], nz[g] = px, py, TABLE_TOP_Z + gen.ext[g][4]
    return True


def _slip_beside(lay, ana, g: int, level, rx: float, ry: float, nx, ny, nz) -> bool:
    """g (not round itself: that rolls away) let go with its centre off the footprints of the round
    things on the table it meets (a cone's or a lying cylinder's edge) slips down beside them: pushed clear the shortest way,
    onto the table; False if they are up on something or that spot is taken."""
    gen = lay.gen
    eg = gen.ext[g]
    gcx, gcy = rx + 0.5 * (eg[1] - eg[0]), ry + 0.5 * (eg[3] - eg[2])
    px, py = rx, ry
    for j in level:
        if ana.support[j] >= 0 or (abs(rx - gen.cx[j]) < gen.wx[j] and abs(ry - gen.cy[j]) < gen.wy[j]):
            return False
        ox = gen.wx[g] + gen.wx[j] + CONTACT_MARGIN - abs(gcx - gen.cx[j])
        oy = gen.wy[g] + gen.wy[j] + CONTACT_MARGIN - abs(gcy - gen.cy[j])
        if ox < oy:
            px += math.copysign(max(0.0, ox), gcx - gen.cx[j])
        else:
            py += math.copysign(max(0.0, oy), gcy - gen.cy[j])
    if not _on_table(lay, g, px, py) or not _clear(lay, g, px, py, nx, ny, [j for j in range(lay.n) if j not in level]):
        return False
    nx[g], ny[g], nz[g] = px, py, TABLE_TOP_Z + eg[4]
    return True


def _drop_beside(lay, falling, cx: float, cy: float, ox: float, oy: float, nx, ny, nz, displacement: float) -> None:
    """Put the falling objects on the table beside the column at (cx, cy), touching nothing."""
    gen = lay.gen
    norm = math.hypot(ox, oy)
    base = math.atan2(oy, ox) if norm > 1e-6 else math.pi  # dead centre: towards the robot (-x)
    standing = [i for i in range(lay.n) if i not in falling]
    width = max(max(gen.wx), max(gen.wy))
    for i in sorted(falling, key=lambda j: nz[j]):
        spot = None
        for ring in range(1, 6):
            radius = ring * (width + max(gen.wx[i], gen.wy[i]) + FALL_GAP)
            for k in range(8):
                turn = ((k + 1) // 2) * (1 if k % 2 else -1) * math.pi / 4
                px, py = cx + radius * math.cos(base + turn), cy + radius * math.sin(base + turn)
                if _free(lay, standing, i, px, py, nx, ny, nz, displacement):
                    spot = (px, py)
                    break
            if spot is not None:
                break
        if spot is None:  # a crowded table: the first spot, the physics would push
            r0 = width + max(gen.wx[i], gen.wy[i]) + FALL_GAP
            spot = (cx + r0 * math.cos(base), cy + r0 * math.sin(base))
        nx[i], ny[i], nz[i] = spot[0], spot[1], TABLE_TOP_Z + gen.ext[i][4]
        standing.append(i)


def _free(lay, standing, i: int, px: float, py: float, nx, ny, nz, displacement: float) -> bool:
    """Object i on the table at (px, py): on the table, touching and relating to nothing."""
    gen = lay.gen
    if not _on_table(lay, i, px, py):
        return False
    lo, hi = displacement * (1 - NEAR_TOL), displacement * (1 + NEAR_TOL)
    for j in standing:
        dx, dy = abs(px - nx[j]), abs(py - ny[j])
        if dx < gen.wx[i] + gen.wx[j] + FALL_GAP and dy < gen.wy[i] + gen.wy[j] + FALL_GAP:
            return False
        e = gen.r[i] + gen.r[j]
        if abs(TABLE_TOP_Z - (nz[j] - gen.ext[j][4])) < LEVEL_TOL * e and in_window(dx, dy, e, lo, hi):
            return False
    return True
