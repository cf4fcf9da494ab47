"""Where objects go that do not stay where they were released (see symbolic/effect.py)."""

from __future__ import annotations

import math

from llmscaffold.core.base.types import TABLE_TOP_Z, TABLE_X, TABLE_Y

from .scene import LEVEL_TOL, NEAR_PERP, NEAR_TOL, Analysis, Layout

FALL_GAP = 0.01  # m: clearance between a fallen object and the column it fell from
STABLE_FRAC = 0.9  # of the support's half size: how far off centre an object may rest


def settle(lay: Layout, ana: Analysis, g: int, land: int, rx: float, ry: float, nx, ny, nz,
            displacement: float) -> list[int]:
    """What falls when g is let go at (rx, ry) on `land` (or the table): the fallen objects,
    whose new places are written into nx, ny, nz."""
    x, y, h = lay.x, lay.y, lay.h
    falling: list[int] = []
    if land >= 0:
        # a sphere touches a face at the point below its centre: it rests anywhere on the face
        lim = h[land] if lay.sph[g] else STABLE_FRAC * h[land]
        if lay.sph[land]:
            falling = [g]
            column = ana.base_of(land)
            _drop_beside(lay, falling, x[column], y[column], rx - x[land], ry - y[land], nx, ny, nz, displacement)
        elif abs(rx - x[land]) > lim or abs(ry - y[land]) > lim:
            falling = [g]
            if not _slide_off(lay, g, land, rx, ry, nx, ny, nz):
                column = ana.base_of(land)
                _drop_beside(lay, falling, x[column], y[column], rx - x[land], ry - y[land], nx, ny, nz, displacement)
        elif ana.support[land] >= 0:
            falling = _toppling(lay, ana, g, land, nx, ny)
            if falling:
                column = ana.base_of(land)
                _drop_beside(lay, falling, x[column], y[column], rx - x[land], ry - y[land], nx, ny, nz, displacement)
    return falling


def _slide_off(lay: Layout, g: int, land: int, rx: float, ry: float, nx, ny, nz) -> bool:
    """An object let go over a cube's edge tips off it and lands just clear of it, near the
    release point (as in the physics); False if that spot is taken."""
    h = lay.h
    e = h[g] + h[land] + FALL_GAP
    dx, dy = rx - lay.x[land], ry - lay.y[land]
    px, py = rx, ry
    # push out along the axis where it hangs over most: the shortest way off the face
    if abs(dx) >= abs(dy):
        px = lay.x[land] + (e if dx >= 0 else -e)
    else:
        py = lay.y[land] + (e if dy >= 0 else -e)
    if not (TABLE_X[0] + h[g] < px < TABLE_X[1] - h[g] and TABLE_Y[0] + h[g] < py < TABLE_Y[1] - h[g]):
        return False
    for j in range(lay.n):
        if j != g:
            lim = h[g] + h[j]
            if abs(px - nx[j]) < lim and abs(py - ny[j]) < lim:
                return False
    nx[g], ny[g], nz[g] = px, py, TABLE_TOP_Z + h[g]
    return True


def _toppling(lay: Layout, ana: Analysis, g: int, land: int, nx, ny) -> list[int]:
    """Objects that topple when g is added on `land`: the part above the first support whose
    face no longer holds the centre of mass of what rests on it (bottom-most failure wins)."""
    masses = [o.mass for o in lay.objects]
    part = [g, land]
    mass = masses[g] + masses[land]
    mx = masses[g] * nx[g] + masses[land] * nx[land]
    my = masses[g] * ny[g] + masses[land] * ny[land]
    falling: list[int] = []
    k = land
    support = ana.support
    while support[k] >= 0:
        p = support[k]
        hp = STABLE_FRAC * lay.h[p]
        if abs(mx / mass - nx[p]) > hp or abs(my / mass - ny[p]) > hp:
            falling = list(part)
        part.append(p)
        mass += masses[p]
        mx += masses[p] * nx[p]
        my += masses[p] * ny[p]
        k = p
    return falling


def _drop_beside(lay: Layout, falling: list[int], cx: float, cy: float, ox: float, oy: float,
                 nx, ny, nz, displacement: float) -> None:
    """Put the falling objects on the table beside the column at (cx, cy), touching nothing."""
    norm = math.hypot(ox, oy)
    base = math.atan2(oy, ox) if norm > 1e-6 else math.pi  # dead centre: towards the robot (-x)
    h = lay.h
    standing = [i for i in range(lay.n) if i not in falling]
    width = max(h[i] for i in range(lay.n))
    for i in sorted(falling, key=lambda j: nz[j]):
        spot = None
        for ring in range(1, 6):
            radius = ring * (width + h[i] + FALL_GAP)
            for k in range(8):
                # alternate sides around the preferred direction: 0, +45, -45, +90, ...
                turn = ((k + 1) // 2) * (1 if k % 2 else -1) * math.pi / 4
                ang = base + turn
                px, py = cx + radius * math.cos(ang), cy + radius * math.sin(ang)
                if _free(lay, standing, i, px, py, nx, ny, nz, displacement):
                    spot = (px, py)
                    break
            if spot is not None:
                break
        if spot is None:  # a crowded table: leave it at the first spot, the physics would push
            spot = (cx + (width + h[i] + FALL_GAP) * math.cos(base), cy + (width + h[i] + FALL_GAP) * math.sin(base))
        nx[i], ny[i], nz[i] = spot[0], spot[1], TABLE_TOP_Z + h[i]
        standing.append(i)


def _free(lay: Layout, standing: list[int], i: int, px: float, py: float, nx, ny, nz, displacement: float) -> bool:
    """True if object i on the table at (px, py) stays on the table, touches and relates to nothing."""
    h = lay.h
    if not (TABLE_X[0] + h[i] < px < TABLE_X[1] - h[i] and TABLE_Y[0] + h[i] < py < TABLE_Y[1] - h[i]):
        return False
    pz = TABLE_TOP_Z + h[i]
    lo, hi = displacement * (1 - NEAR_TOL), displacement * (1 + NEAR_TOL)
    for j in standing:
        e = h[i] + h[j]
        dx, dy, dz = px - nx[j], py - ny[j], pz - nz[j]
        adx, ady = abs(dx), abs(dy)
        if adx < e + FALL_GAP and ady < e + FALL_GAP:
            return False  # touching or under something
        if abs(dz) < LEVEL_TOL * e and in_window(adx, ady, e, lo, hi):
            return False  # keep clear of the next/front windows so no relation appears
    return True


def in_window(adx: float, ady: float, e: float, lo: float, hi: float) -> bool:
    """Whether offsets |dx|, |dy| between two objects at one level (e: their half sizes summed)
    fall in a next/front window of lo..hi, with a margin of a fifth of e."""
    margin = 0.2 * e
    return ((adx < NEAR_PERP * e + margin and lo - margin < ady < hi + margin)
            or (ady < NEAR_PERP * e + margin and lo - margin < adx < hi + margin))
