"""Reading a scene into plain tuples (validated), and the constants of object pairs the
symbolic layer's hot loops use; the tolerances are those described in symbolic/scene.py."""

from __future__ import annotations

import math
from operator import attrgetter
from typing import Any

from llmscaffold.core.base.types import SHAPES, TABLE_TOP_Z, SceneState, UserError

from .general import gen_of, general
from .tolerances import (  # noqa: F401 - re-exported: symbolic/scene.py reads them from here
    BELOW_TABLE_TOL, FRONT, LEVEL_TOL, NEAR_PERP, NEAR_TOL, NEXT, ON, ON_DZ_TOL, ON_XY_FRAC, PAPER,
    PENETRATION_TOL, off_table,
)

# Pairs apart by at least this many e in both x and y can be in no relation: the contact test
# needs both below e, 'on' both below ON_XY_FRAC * e, next/front one below NEAR_PERP * e.
_FAR = max(1.0, ON_XY_FRAC, NEAR_PERP)


class Layout:
    """The numbers of a scene that the symbolic layer needs, as plain tuples."""

    __slots__ = ("n", "x", "y", "z", "h", "sph", "objects", "poses", "pairs", "gen")

    def __init__(self, x, y, z, h, sph, objects, poses, pairs=None, gen=None) -> None:
        self.n = len(x)
        self.x, self.y, self.z = x, y, z
        self.h = h
        """Half sizes: a cube's half edge, a sphere's radius."""
        self.sph = sph
        """True where the object is a sphere."""
        self.objects = objects
        self.poses = poses
        self.pairs = pairs if pairs is not None else _pairs(h)
        """_pairs(h): the pair constants of the hot loops (passed on by layouts of the same objects)."""
        self.gen = gen
        """None for cubes and spheres only; else the footprints and kinds of symbolic/general.py."""

    def moved(self, x, y, z, poses) -> "Layout":
        """The same objects at new positions (and the same orientations)."""
        gen = self.gen
        return Layout(x, y, z, self.h, self.sph, self.objects, poses, self.pairs,
                      None if gen is None else gen.moved(x, y))


def _bad(i: int, obj: Any, what: str) -> UserError:
    name = getattr(obj, "name", f"object {i}")
    return UserError(f"invalid scene: object {i} ({name}) {what}")


def layout_of(state: SceneState) -> Layout:
    """Read a SceneState into a Layout, raising UserError for numbers that make no sense."""
    objects = state.objects
    poses = state.poses
    if len(objects) != len(poses):
        raise UserError(f"invalid scene: {len(objects)} objects but {len(poses)} poses")
    known = _sizes(objects)
    if known is None:
        return _layout_checked(objects, poses)
    hs, sph, pairs, is_gen, lows = known
    if is_gen:
        return _layout_general(objects, poses, hs, sph, pairs)
    xs, ys, zs = [], [], []
    # the objects are valid (checked once per sizes and shapes): only the poses are read here; a
    # pose that fails a test (or lies on the floor) is read again by _layout_poses, whose tests
    # and messages are those of _layout_checked
    for pose, low in zip(poses, lows):
        x, y, z = pose.position
        qx, qy, qz, qw = pose.orientation
        if not -1e9 < x + y + z + qx + qy + qz + qw < 1e9 or z < low:
            return _layout_poses(objects, poses, hs, sph, pairs)
        xs.append(x)
        ys.append(y)
        zs.append(z)
    return Layout(tuple(xs), tuple(ys), tuple(zs), hs, sph, objects, poses, pairs)


def _layout_poses(objects, poses, hs, sph, pairs) -> Layout:
    """layout_of's reading of the poses, each test in turn (names the first fault)."""
    xs, ys, zs = _read_poses(objects, poses, hs)
    return Layout(xs, ys, zs, hs, sph, objects, poses, pairs)


def _read_poses(objects, poses, hs=None) -> tuple[tuple, tuple, tuple]:
    """The poses' x, y and z, each pose checked finite (and, given hs, not below the table top)."""
    xs, ys, zs = [], [], []
    for i, pose in enumerate(poses):
        x, y, z = pose.position
        qx, qy, qz, qw = pose.orientation
        if not -1e9 < x + y + z + qx + qy + qz + qw < 1e9:
            _reject(i, objects[i], pose)
        if hs is not None and z < TABLE_TOP_Z + hs[i] - BELOW_TABLE_TOL:
            _below(i, objects[i], x, y, z, hs[i])
        xs.append(x), ys.append(y), zs.append(z)
    return tuple(xs), tuple(ys), tuple(zs)


def _layout_general(objects, poses, hs, sph, pairs) -> Layout:
    """layout_of for valid objects among which a shape beyond cube and sphere: the poses read as
    there, the heights checked by each object's lowest point (general.gen_of)."""
    xs, ys, zs = _read_poses(objects, poses)
    return Layout(xs, ys, zs, hs, sph, objects, poses, pairs, gen_of(objects, poses, xs, ys, zs))


# Half sizes, sphere flags and pair constants of objects, keyed by the objects' (size, shape) in
# order: objects made alike share an entry (every state of a session, of physics, read back from
# JSON), and a key holds numbers and strings only, so it keeps no object alive. ObjectSpec is
# frozen: its size and shape are those it was validated with. Objects that fail a check get no
# entry (their layout is read the long way, which names the fault).
_SIZES: dict[tuple, tuple] = {}
_size_shape = attrgetter("size", "shape")  # the order layout_of has always read them in
_BOUND = 256  # entries per cache (each drops its oldest entry at the bound, see _put)


def _put(cache: dict, key, value) -> None:
    # Bounded, the oldest entry dropped for each new one (a dict keeps insertion order): a full
    # cache frees what it takes, so it never brings on a garbage collector run by itself.
    if len(cache) >= _BOUND:
        del cache[next(iter(cache))]
    cache[key] = value


def _sizes(objects) -> "tuple[tuple, tuple, tuple, bool, tuple] | None":
    if objects.__class__ is not tuple:
        return None
    key = tuple(map(_size_shape, objects))
    out = _SIZES.get(key)
    if out is not None:
        return out
    hs, sph, is_gen = [], [], False
    for size, shape in key:
        if not (0 < size < 1e9) or shape not in SHAPES:
            return None
        hs.append(0.5 * size), sph.append(shape == "sphere")
        is_gen = is_gen or shape not in PAPER
    hs = tuple(hs)
    # lows: each object's lowest centre height on the table, as _layout_checked computes it
    out = (hs, tuple(sph), _pairs(hs), is_gen, tuple(TABLE_TOP_Z + h - BELOW_TABLE_TOL for h in hs))
    _put(_SIZES, key, out)
    return out


def _below(i: int, obj: Any, x: float, y: float, z: float, half: float) -> None:
    # An object pushed off the table lies on the floor beside it: physics produces it (the
    # authors' environment did), so it is part of the scene. Inside the table or under the
    # floor is no scene at all.
    if off_table(x, y, z) and z >= half - BELOW_TABLE_TOL:
        return
    if off_table(x, y, z):
        raise _bad(i, obj, f"is below the floor (centre z = {z:.4f} m, lowest allowed {half:.4f} m)")
    raise _bad(
        i, obj,
        f"is below the table top (centre z = {z:.4f} m, lowest allowed {TABLE_TOP_Z + half:.4f} m); "
        "lift it onto the table (z >= table top + half its size), or off it onto the floor",
    )


def _layout_checked(objects, poses) -> Layout:
    """layout_of for objects not known valid, or not cubes and spheres only: every object and
    pose checked in turn."""
    xs, ys, zs, hs, sph = [], [], [], [], []
    is_gen = general(objects)
    for i, (obj, pose) in enumerate(zip(objects, poses)):
        shape = obj.shape
        size = obj.size
        x, y, z = pose.position
        qx, qy, qz, qw = pose.orientation
        # NaN fails every comparison and inf fails the bound: one chained test covers both.
        if not (-1e9 < x + y + z + qx + qy + qz + qw < 1e9 and 0 < size < 1e9) or shape not in SHAPES:
            _reject(i, obj, pose)
        half = 0.5 * size
        if not is_gen and z < TABLE_TOP_Z + half - BELOW_TABLE_TOL:
            _below(i, obj, x, y, z, half)
        xs.append(x), ys.append(y), zs.append(z), hs.append(half)
        sph.append(shape == "sphere")
    xs, ys, zs = tuple(xs), tuple(ys), tuple(zs)
    return Layout(xs, ys, zs, tuple(hs), tuple(sph), objects, poses, None,
                  gen_of(objects, poses, xs, ys, zs) if is_gen else None)


def _reject(i: int, obj: Any, pose: Any) -> None:
    if obj.shape not in SHAPES:
        raise _bad(i, obj, f"has unknown shape {obj.shape!r}; use one of: {', '.join(SHAPES)}")
    if not (isinstance(obj.size, (int, float)) and math.isfinite(obj.size) and obj.size > 0):
        raise _bad(i, obj, f"has size {obj.size!r}; sizes must be positive finite numbers")
    raise _bad(i, obj, f"has a non-finite pose {list(pose.position) + list(pose.orientation)}; "
                       "poses must be finite numbers")


# Per tuple of half sizes (the same for every state of one set of objects): the pairs (a, b,
# far, e, constants) with a < b, and for each g a row of the others with the constants of the
# pair (see _row). Spares the hot loops the index arithmetic and the products of tolerances and
# sizes. Keyed by value, and by id for the tuples met (layouts of one set of objects share
# theirs), which saves hashing the floats; bounded (_put), for callers with very many object sets.
_PAIRS: dict[tuple, tuple] = {}
_PAIRS_BY_ID: dict[int, tuple] = {}


def _row(g: int, b: int, h: tuple) -> tuple:
    # the same expressions as _relate and effect.release compute, so the same floats; last the
    # relations the pair can be in, built once (an analysis shares them: nothing to allocate)
    e = h[g] + h[b]
    gap = e - PENETRATION_TOL
    return (b, _FAR * e, -(_FAR * e), e, gap * gap, ON_XY_FRAC * e, (1.0 - ON_DZ_TOL) * e, (1.0 + ON_DZ_TOL) * e,
            LEVEL_TOL * e, NEAR_PERP * e,
            ((ON, g, b), (ON, b, g), (NEXT, g, b), (NEXT, b, g), (FRONT, g, b), (FRONT, b, g)))


def _pairs(h: tuple) -> tuple:
    """For half sizes h: (pairs (a, b, far, -far, h_a + h_b, _row(a, b)) with a < b, rows[g] of _row(g, b) for b != g,
    rows[g] of (b, h_g + h_b, h_b) for b != g)."""
    hit = _PAIRS_BY_ID.get(id(h))
    if hit is not None and hit[0] is h:
        return hit[1]
    out = _PAIRS.get(h)
    if out is None:
        n = len(h)
        rows = tuple(tuple(_row(g, b, h) for b in range(n) if b != g) for g in range(n))
        out = (
            tuple((a, b, _FAR * (h[a] + h[b]), -(_FAR * (h[a] + h[b])), h[a] + h[b], rows[a][b - 1])
                  for a in range(n) for b in range(a + 1, n)),
            rows,
            tuple(tuple((b, h[g] + h[b], h[b]) for b in range(n) if b != g) for g in range(n)),
        )
        _put(_PAIRS, h, out)
    _put(_PAIRS_BY_ID, id(h), (h, out))  # holds h: its id is not reused while the entry lives
    return out

