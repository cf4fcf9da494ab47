"""What each shape is: extents in closed form (hot paths) and trimesh tables (mesh, hull, mass, stable poses);
and whether a point is over a support polygon (the convex hull of contact rectangles).

The pose of an object is its centre of mass; its orientation is the pose's quaternion, the
identity being the shape's canonical pose (docs/shapes.md). trimesh is imported only when a
table is asked for (physics bodies of cones, tests, the benchmark generator), never by the
symbolic hot paths, which use the closed forms below.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

from llmscaffold.core.base.shapes import REST_POSES, rest_orientation
from llmscaffold.core.base.shapes import quat_mul as _quat_mul
from llmscaffold.core.base.types import DEFAULT_MASS, DEFAULT_SIZE, TABLE_TOP_Z, ObjectSpec, Pose, UserError

GRIP_MAX_WIDTH = 0.08
"""m: the widest object the gripper closes on (its fingers open 2 x 4.5 cm, less 5 mm room a side)."""
MESH_SECTIONS = 48  # facets around a cylinder's or a cone's axis
FLAT = frozenset({"cube", "plank", "tall_box"})  # box shapes: every face flat


def rotation(q) -> tuple[tuple[float, float, float], ...]:
    """The rotation matrix (rows) of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
            (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
            (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)))


def extents(spec: ObjectSpec, q) -> tuple[float, float, float, float, float, float]:
    """How far the object reaches from its centre of mass along the world axes at orientation q:
    (below in x, above in x, below in y, above in y, below in z, above in z), all >= 0."""
    shape = spec.shape
    if shape == "sphere":
        r = 0.5 * spec.size
        return (r, r, r, r, r, r)
    R = rotation(q)
    if shape in FLAT:
        a, b, c = spec.half_extents
        out = []
        for row in R:
            e = abs(row[0]) * a + abs(row[1]) * b + abs(row[2]) * c
            out += (e, e)
        return tuple(out)  # type: ignore[return-value]
    r = 0.5 * spec.size
    height = spec.size  # cylinder and cone: as tall as wide (docs/shapes.md)
    out = []
    for row in R:
        u = row[2]  # the world axis's component of the shape's axis
        ring = r * math.sqrt(max(0.0, 1.0 - u * u))
        if shape == "cylinder":
            e = 0.5 * height * abs(u) + ring
            out += (e, e)
        else:  # cone: apex 3h/4 above the centre of mass along its axis, base h/4 below
            apex, base = 0.75 * height * u, -0.25 * height * u
            out += (max(0.0, -min(apex, base - ring)), max(0.0, max(apex, base + ring)))
    return tuple(out)  # type: ignore[return-value]


def inner_radius(spec: ObjectSpec) -> float:
    """Radius of a ball about the centre of mass inside the object, whatever its orientation:
    half the width, but a quarter of it for a cone (its centre of mass is h/4 above its base)."""
    return (0.25 if spec.shape == "cone" else 0.5) * spec.size


def _turn(a, b) -> tuple[float, float, float, float]:
    """The shortest rotation taking unit vector a to unit vector b (not opposite)."""
    cx, cy, cz = a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]
    w = 1.0 + a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    norm = math.sqrt(cx * cx + cy * cy + cz * cz + w * w)
    return (cx / norm, cy / norm, cz / norm, w / norm)


def settled(spec: ObjectSpec, q) -> tuple[float, float, float, float]:
    """The orientation an object let go at orientation q settles into on a flat surface: a box on
    the face nearest below it, a cylinder upright or lying, whichever is nearer (yaw kept); q itself
    for spheres, cones and objects already at rest (within 0.01 rad)."""
    if spec.shape not in FLAT and spec.shape != "cylinder":
        return q
    R = rotation(q)
    if spec.shape == "cylinder" and abs(R[2][2]) < 0.7:  # lying: its axis goes horizontal
        a = (R[0][2], R[1][2], R[2][2])
        h = math.hypot(a[0], a[1])
        if abs(a[2]) < 0.01:
            return q
        target = (a[0] / h, a[1] / h, 0.0)
    else:
        k = 2 if spec.shape == "cylinder" else max(range(3), key=lambda c: abs(R[2][c]))
        sign = 1.0 if R[2][k] >= 0 else -1.0
        a = (sign * R[0][k], sign * R[1][k], sign * R[2][k])
        if a[2] > 0.99995:
            return q
        target = (0.0, 0.0, 1.0)
    return _quat_mul(_turn(a, target), q)


def inside_hull(rects, px: float, py: float, margin: float) -> bool:
    """Whether (px, py) lies inside the convex hull of the rectangles, at least margin from its edges."""
    if len(rects) == 1:
        x0, x1, y0, y1 = rects[0]
        return x0 + margin <= px <= x1 - margin and y0 + margin <= py <= y1 - margin
    pts = sorted({(a, c) for x0, x1, y0, y1 in rects for a in (x0, x1) for c in (y0, y1)})
    hull = _hull(pts)
    if len(hull) < 3:
        return False
    for k in range(len(hull)):
        (ax, ay), (bx, by) = hull[k], hull[(k + 1) % len(hull)]
        ex, ey = bx - ax, by - ay
        length = math.hypot(ex, ey)
        # counter-clockwise hull: inside is to the left of every edge
        if (ex * (py - ay) - ey * (px - ax)) / length < margin:
            return False
    return True


def _hull(pts):
    """Convex hull (counter-clockwise) of sorted points: Andrew's monotone chain."""
    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def yaw_free(q) -> tuple[float, float, float, float]:
    """q with its turn about the vertical removed (the object as if at yaw 0)."""
    x, y, z, w = q
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    c, s = math.cos(yaw / 2), -math.sin(yaw / 2)  # the inverse turn, times q
    return (c * x - s * y, c * y + s * x, c * z + s * w, c * w - s * z)


def grip_width(spec: ObjectSpec, q) -> float:
    """The narrowest horizontal width the gripper can close across (turned with the object)."""
    e = extents(spec, yaw_free(q))
    return min(e[0] + e[1], e[2] + e[3])


def too_wide(spec: ObjectSpec, q) -> bool:
    """Whether the gripper cannot close on the object whichever way it turns."""
    return grip_width(spec, q) > GRIP_MAX_WIDTH + 1e-9


def resting_pose(spec: ObjectSpec, x: float, y: float, rest: str | None = None, yaw: float = 0.0,
                 base_z: float = TABLE_TOP_Z) -> Pose:
    """The pose of the object resting as `rest` (REST_POSES) at (x, y) on a flat surface at base_z."""
    q = rest_orientation(spec.shape, rest, yaw)
    return Pose(position=(float(x), float(y), float(base_z) + extents(spec, q)[4]), orientation=q)


def rest_name(spec: ObjectSpec, q, tol: float = 1e-3) -> str | None:
    """Which of the shape's named resting poses q is (by its extents), or None if it is none."""
    def key(q):
        # footprint widths, reach below and above, and (a cylinder's or cone's) axis's vertical part
        e = extents(spec, q)
        axis = 0.0 if spec.shape in FLAT else rotation(q)[2][2]
        return (*sorted((e[0] + e[1], e[2] + e[3])), e[4], e[5], abs(axis) if spec.shape == "cylinder" else axis)

    got = key(q)
    for name in REST_POSES[spec.shape]:
        if all(abs(a - b) < tol for a, b in zip(got, key(rest_orientation(spec.shape, name)))):
            return name
    return None


@dataclass(frozen=True)
class StablePose:
    """One way a shape can rest on a plane (trimesh's compute_stable_poses)."""

    name: str | None
    """The REST_POSES name it matches, None if none."""
    orientation: tuple[float, float, float, float]
    """Quaternion (x, y, z, w) of the body at rest (any yaw)."""
    probability: float
    """trimesh's estimate of how often a random drop ends in it."""


@dataclass(frozen=True)
class ShapeTable:
    """A shape's geometry at one size and mass, computed once with trimesh."""

    shape: str
    size: float
    mass: float
    mesh: Any
    """trimesh.Trimesh in the body frame: its centre of mass at the origin."""
    hull: Any
    """Vertices (k x 3) of its convex hull, body frame."""
    inertia: tuple[float, float, float]
    """Principal moments of inertia about the centre of mass (kg m^2), along the body axes."""
    stable: tuple[StablePose, ...]
    """Resting poses, most probable first (several faces of one kind merged under its name)."""

    def probability(self, name: str) -> float:
        """Summed probability of the stable poses with this name."""
        return sum(p.probability for p in self.stable if p.name == name)


def _mesh(spec: ObjectSpec):
    import trimesh

    shape, size = spec.shape, spec.size
    if shape == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=3, radius=size / 2)
    elif shape in FLAT:
        mesh = trimesh.creation.box(extents=[2 * e for e in spec.half_extents])
    elif shape == "cylinder":
        mesh = trimesh.creation.cylinder(radius=size / 2, height=size, sections=MESH_SECTIONS)
    else:  # trimesh's cone stands on its base at z = 0: shifted so its centre of mass is the origin
        mesh = trimesh.creation.cone(radius=size / 2, height=size, sections=MESH_SECTIONS)
    mesh.apply_translation(-mesh.center_mass)
    return mesh


def _quat(m) -> tuple[float, float, float, float]:
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(m[:3, :3]).as_quat()
    return (float(x), float(y), float(z), float(w))


@functools.lru_cache(maxsize=64)
def shape_table(shape: str, size: float = DEFAULT_SIZE, mass: float = DEFAULT_MASS) -> ShapeTable:
    """The geometry of a shape (computed on first use, then cached)."""
    try:
        spec = ObjectSpec(shape=shape, color="red", size=size, mass=mass)
    except ValueError as exc:
        raise UserError(f"no geometry for shape {shape!r:.40} of size {size!r:.20}: {exc}") from None
    mesh = _mesh(spec)
    mesh.density = mass / mesh.volume
    hull = mesh.convex_hull
    moments = tuple(float(v) for v in mesh.moment_inertia.diagonal())
    transforms, probs = mesh.compute_stable_poses(center_mass=(0.0, 0.0, 0.0))
    merged: dict[Any, list] = {}
    for t, prob in zip(transforms, probs):
        q = _quat(t)
        name = rest_name(spec, q)
        key = name if name is not None else ("unnamed", len(merged))
        if key in merged:
            merged[key][2] += float(prob)
        else:
            merged[key] = [name, q if name is None else rest_orientation(shape, name), float(prob)]
    stable = tuple(sorted((StablePose(n, q, p) for n, q, p in merged.values()), key=lambda s: -s.probability))
    return ShapeTable(shape, float(size), float(mass), mesh, hull.vertices.copy(), moments, stable)  # type: ignore[arg-type]
