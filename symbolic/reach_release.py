"""Where a cube let go near other cubes ends up, by the effect model's own rules, for the column chain.

effect.release's descent (the highest top the footprint overlaps, ties to the closest centre),
falls.settle's tests (the centre over the face it lands on, the centre of mass of each part over
the support below) and falls._slide_off (over an edge: onto the table just clear of it), on the
(site, level) of each cube of a state of symbolic/reach_columns.py. Where the effect model would
drop a cube beside a column or topple a part, these give None and the chain asks `place`.
"""

from __future__ import annotations

from llmscaffold.core.base.types import TABLE_X, TABLE_Y

from .effect import CONTACT_MARGIN, REACH_CENTRE_Z, REACH_RADIUS, RELEASE_GAP
from .falls import FALL_GAP, STABLE_FRAC

GOAL = -1
"""The successor key of moves that complete the goal tower (absorbing)."""


def release_cubes(chain, key, cubes: list[tuple[int, int]], support, g: int, q: int):
    """The outcome of releasing cube g (a top) at site q, any cubes near, when nothing falls:
    effect.release's descent (the highest top it overlaps, ties to the closest centre) and
    falls.settle's tests (the centre over the face it lands on, the centre of mass of each part
    over the support below it); the key, or None where the effect model must decide."""
    rx, ry = chain.sites[q]
    if not (TABLE_X[0] < rx < TABLE_X[1] and TABLE_Y[0] < ry < TABLE_Y[1]):
        return key
    e = 2 * chain.h - CONTACT_MARGIN
    land, best, off, tie = -1, 0, 0.0, False
    for j, (s, k) in enumerate(cubes):
        if j == g:
            continue
        x, y = chain.sites[s]
        dx, dy = x - rx, y - ry
        if not (-e < dx < e and -e < dy < e):
            continue
        d2 = dx * dx + dy * dy
        if k > best or (k == best and d2 < off):
            land, best, off, tie = j, k, d2, False
        elif k == best and d2 == off:
            tie = True
    if tie:
        return None
    lev = best + 1
    gx, gy = chain.sites[cubes[g][0]]
    gz = chain.level_z(cubes[g][1]) - REACH_CENTRE_Z
    rz = chain.level_z(lev) + RELEASE_GAP - REACH_CENTRE_Z
    r2 = REACH_RADIUS * REACH_RADIUS
    if gx * gx + gy * gy + gz * gz > r2 or rx * rx + ry * ry + rz * rz > r2:
        return key
    if land >= 0:
        lim = STABLE_FRAC * chain.h
        lx, ly = chain.sites[cubes[land][0]]
        if abs(rx - lx) > lim or abs(ry - ly) > lim:
            return slide_off(chain, key, cubes, g, rx, ry, lx, ly)
        mx, my, m, k = rx + lx, ry + ly, 2, land  # identical masses: the centre of mass is the mean
        while support[k] >= 0:
            k = support[k]
            px, py = chain.sites[cubes[k][0]]
            if abs(mx / m - px) > lim or abs(my / m - py) > lim:
                return None  # the part above topples: the effect model places it
            mx, my, m = mx + px, my + py, m + 1
    moved = list(cubes)
    moved[g] = (q, lev)
    return GOAL if lev >= chain.goal else chain.key_cubes(moved, {q})


def slide_off(chain, key, cubes: list[tuple[int, int]], g: int, rx: float, ry: float, lx: float, ly: float):
    """falls._slide_off: g let go over the edge of a cube at (lx, ly) tips off it onto the table just
    clear of it, along the axis it overhangs most; None if that spot is off the table or taken
    (the effect model then drops it beside the column)."""
    h = chain.h
    e = h + h + FALL_GAP
    dx, dy = rx - lx, ry - ly
    px, py = rx, ry
    if abs(dx) >= abs(dy):
        px = lx + (e if dx >= 0 else -e)
    else:
        py = ly + (e if dy >= 0 else -e)
    if not (TABLE_X[0] + h < px < TABLE_X[1] - h and TABLE_Y[0] + h < py < TABLE_Y[1] - h):
        return None
    for j, (s, _) in enumerate(cubes):
        if j != g:
            x, y = chain.sites[s]
            if abs(px - x) < h + h and abs(py - y) < h + h:
                return None
    moved = list(cubes)
    moved[g] = (chain.site(px, py), 1)
    return chain.key_cubes(moved, {moved[g][0]})


__all__ = ["GOAL", "release_cubes", "slide_off"]
