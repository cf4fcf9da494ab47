"""Whether two objects touch: the distance between their solids (GJK on support functions), within a tolerance.

Every shape is convex, so the distance between two of them is the distance of the origin from
their Minkowski difference, which GJK (Gilbert, Johnson and Keerthi 1988) finds from support
points alone: a box's farthest corner in a direction, a sphere's, a cylinder's rim, a cone's
apex or base rim. The tests stop as soon as the answer is known: an upper bound (the simplex's
closest point) within the tolerance, or a lower bound (the separating plane) beyond it. Pure
Python: the symbolic hot paths call it only for the pairs whose footprint boxes and faces
already say "on", and not for boxes square to the world axes (their footprints are exact).
"""

from __future__ import annotations

import math

from .geometry import rotation

ON_CONTACT_TOL = 0.003
"""m: the farthest apart two objects may be and still be read as one resting on the other
(resting contacts in PyBullet sink into each other by 0.1 to 1 mm; a release lands exactly)."""
ALIGNED_TOL = 1e-3  # |off-axis rotation entries| under which a box is square to the world axes
_MAX_ITER = 40
_REL_EPS = 1e-9


class Solid:
    """An object's shape at an orientation, for support points (its centre added per call)."""

    __slots__ = ("kind", "axes", "dims", "aligned")

    def __init__(self, spec, q) -> None:
        R = rotation(q)
        self.axes = tuple((R[0][k], R[1][k], R[2][k]) for k in range(3))
        """The body axes in world coordinates."""
        shape = spec.shape
        if shape in ("cube", "plank", "tall_box"):
            self.kind, self.dims = 0, spec.half_extents
        elif shape == "sphere":
            self.kind, self.dims = 1, (0.5 * spec.size,)
        elif shape == "cylinder":
            self.kind, self.dims = 2, (0.5 * spec.size, 0.5 * spec.size)  # radius, half height
        else:  # cone: apex 3h/4 above the centre of mass along its axis, base h/4 below (geometry.extents)
            self.kind, self.dims = 3, (0.5 * spec.size, spec.size)  # radius, height
        self.aligned = self.kind == 0 and all(
            min(abs(v), abs(abs(v) - 1.0)) < ALIGNED_TOL for row in R for v in row)
        """A box square to the world axes: its footprint is its footprint box, its faces level."""

    def support(self, c, dx: float, dy: float, dz: float) -> tuple[float, float, float]:
        """The point of the solid centred at c farthest in direction (dx, dy, dz)."""
        px, py, pz = c
        kind, axes = self.kind, self.axes
        if kind == 0:
            for (ux, uy, uz), h in zip(axes, self.dims):
                s = h if ux * dx + uy * dy + uz * dz >= 0 else -h
                px, py, pz = px + s * ux, py + s * uy, pz + s * uz
            return px, py, pz
        n = math.sqrt(dx * dx + dy * dy + dz * dz)
        if kind == 1:
            r = self.dims[0] / n if n > 0 else 0.0
            return px + r * dx, py + r * dy, pz + r * dz
        ux, uy, uz = axes[2]
        du = ux * dx + uy * dy + uz * dz
        rx, ry, rz = dx - du * ux, dy - du * uy, dz - du * uz  # the direction's part across the axis
        rn = math.sqrt(rx * rx + ry * ry + rz * rz)
        radius = self.dims[0]
        f = radius / rn if rn > 1e-12 * max(n, 1e-300) else 0.0
        if kind == 2:
            a = self.dims[1] if du >= 0 else -self.dims[1]
            return px + a * ux + f * rx, py + a * uy + f * ry, pz + a * uz + f * rz
        h = self.dims[1]
        apex = (px + 0.75 * h * ux, py + 0.75 * h * uy, pz + 0.75 * h * uz)
        rim = (px - 0.25 * h * ux + f * rx, py - 0.25 * h * uy + f * ry, pz - 0.25 * h * uz + f * rz)
        if apex[0] * dx + apex[1] * dy + apex[2] * dz >= rim[0] * dx + rim[1] * dy + rim[2] * dz:
            return apex
        return rim


def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _affine(pts):
    """Barycentric weights of the origin's projection onto the points' affine hull (None if degenerate)."""
    p0 = pts[0]
    k = len(pts) - 1
    if k == 0:
        return (1.0,)
    e = [_sub(p, p0) for p in pts[1:]]
    g = [[_dot(e[i], e[j]) for j in range(k)] for i in range(k)]
    rhs = [-_dot(e[i], p0) for i in range(k)]
    scale = max(g[i][i] for i in range(k))
    if scale <= 0:
        return None
    if k == 1:
        mu = (rhs[0] / g[0][0],)
    elif k == 2:
        det = g[0][0] * g[1][1] - g[0][1] * g[1][0]
        if abs(det) <= 1e-12 * scale * scale:
            return None
        mu = ((rhs[0] * g[1][1] - g[0][1] * rhs[1]) / det, (g[0][0] * rhs[1] - rhs[0] * g[1][0]) / det)
    else:
        det = _det3(g)
        if abs(det) <= 1e-12 * scale ** 3:
            return None
        mu = tuple(_det3([[rhs[r] if c == col else g[r][c] for c in range(3)] for r in range(3)]) / det
                   for col in range(3))
    return (1.0 - sum(mu), *mu)


def _det3(m) -> float:
    return (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))


def _closest(simplex):
    """The point of the simplex's hull nearest the origin, its squared norm, and the points that span it."""
    best = None
    n = len(simplex)
    for mask in range(1, 1 << n):
        pts = [simplex[i] for i in range(n) if mask >> i & 1]
        lam = _affine(pts)
        if lam is None or min(lam) < 0.0:
            continue
        p = (sum(w * q[0] for w, q in zip(lam, pts)), sum(w * q[1] for w, q in zip(lam, pts)),
             sum(w * q[2] for w, q in zip(lam, pts)))
        d2 = _dot(p, p)
        if best is None or d2 < best[1]:
            best = (p, d2, pts)
    return best


def distance(a: Solid, ca, b: Solid, cb, tol: float | None = None) -> float:
    """The distance between solid a centred at ca and b at cb (0 when they overlap). With tol: a bound
    on the same side of tol as the distance, returned as soon as it is known."""
    d = _sub(ca, cb)
    if _dot(d, d) == 0.0:
        d = (0.0, 0.0, 1.0)
    v = _sub(a.support(ca, -d[0], -d[1], -d[2]), b.support(cb, *d))
    simplex = [v]
    for _ in range(_MAX_ITER):
        vv = _dot(v, v)
        if vv <= 1e-18:
            return 0.0
        if tol is not None and vv <= tol * tol:
            return math.sqrt(vv)  # an upper bound already within it
        w = _sub(a.support(ca, -v[0], -v[1], -v[2]), b.support(cb, *v))
        vw = _dot(v, w)
        if tol is not None and vw > 0 and vw * vw > tol * tol * vv:
            return vw / math.sqrt(vv)  # the plane normal to v through w separates them by more than tol
        if vv - vw <= _REL_EPS * vv:
            return math.sqrt(vv)
        found = _closest(simplex + [w])
        if found is None:
            return math.sqrt(vv)
        v, _, simplex = found
        if len(simplex) == 4:
            return 0.0  # the origin is inside the tetrahedron: they overlap
    return math.sqrt(_dot(v, v))


def touching(a: Solid, ca, b: Solid, cb, tol: float = ON_CONTACT_TOL) -> bool:
    """Whether the two solids are at most tol apart."""
    return distance(a, ca, b, cb, tol) <= tol
