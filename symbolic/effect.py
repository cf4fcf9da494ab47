"""The symbolic effect model: predicts the settled outcome of a pick-and-place without physics.

Scenes with shapes beyond cubes and spheres (cylinders, cones, planks, tall boxes) go through
symbolic/general_effect.py, which shares these semantics and adds footprints, support polygons
and the too_wide status; cubes and spheres alone keep the fast path below, unchanged.

Semantics (those of physics.World, see docs/INTERFACES.md):

- Grasp: the gripper descends on the source and closes on what it meets first, the top of the
  source's stack (`top_of(source)`); the rest of that stack stays.
- Release point: the target's centre in x, y (+displacement in y for next, in x for front). The
  target's position is read when the gripper arrives, i.e. after the grasp; if the target is
  the grasped object itself it is where it was picked up.
- Descent: the object goes down until it touches the highest object whose footprint overlaps
  its own at the release point, or the table. So "on top of X" lands on top of X's stack, and
  a same-stack action ("put the top of this stack on an object below it", or on itself) puts
  the grasped object back where it was: a no-op, as in the physics.
- Contact: boxes meet boxes where their square footprints overlap; a sphere touches a box at
  the box point nearest to it (round, so a sphere beside the target catches nothing its round
  top does not reach). Supports level within TOP_TOL: the one under the centre carries.
- Stability: nothing rests on a sphere, so an object released on a sphere falls to the table;
  a sphere on a cube stays anywhere on its top face. A cube stays on a cube when its centre is
  within STABLE_FRAC of the half size from the support's centre (a cube let go with its centre
  at the very edge tips over in the physics); and if the centre of mass of everything above
  some object of the stack leaves that object's support face, that part of the stack topples.
- Where fallen objects go: a cube let go over a cube's edge tips off and lands on the table just
  clear of it, pushed out along the axis it overhung most (as in the physics, so relations the
  release intended survive). Objects falling off a sphere, or toppled with a stack, land on the
  table at a deterministic spot beside the column (towards the release offset, or towards the
  robot at -x if released dead centre), upright, touching nothing and in no relation.
- Reach: the UR10 reaches points within REACH_RADIUS of (0, 0, REACH_CENTRE_Z) (fitted to the
  physics' IK with the gripper pointing down); a grasp or release point beyond it gives status
  unreachable and leaves the scene unchanged, as the physics does. A release point off the
  table top, or a source or target on the floor (pushed off the table), gives status off_table
  and leaves the scene unchanged.
"""

from __future__ import annotations

import math

from llmscaffold.core.base.types import (
    DEFAULT_DISPLACEMENT, TABLE_TOP_Z, TABLE_X, TABLE_Y, Action, OutcomeStatus, SceneState, UserError,
)

from . import _fast
from .beliefs import DEFAULT_BELIEFS, Beliefs, believed
from .cache import _CACHE, Pending, read, remember, remember_moved
from .falls import FALL_GAP, STABLE_FRAC, _toppling, settle as _settle
from .general import gen_of
from .general_effect import place_general
from .prediction import Prediction
from .scene import Analysis, Layout

__all__ = ["EffectModel", "Prediction", "FALL_GAP", "STABLE_FRAC", "place", "release", "transition"]

CONTACT_MARGIN = 0.001  # m: footprints that overlap by less than this do not stop a descent
TOP_TOL = 0.003  # m: supports whose tops differ by less than this count as level
MOVED_TOL = 0.01  # m: Outcome.moved lists objects displaced by more than this
REACH_CENTRE_Z = 0.3264  # m: the arm reaches a ball around (0, 0, this) ...
REACH_RADIUS = 1.3114  # m: ... of this radius (1.3076 m at table height)
RELEASE_GAP = 0.001  # m: the physics lets go this far above contact
_OFF_TABLE, _UNREACHABLE, _TOO_WIDE = 1, 2, 3
_FAILURES = {_OFF_TABLE: OutcomeStatus.off_table, _UNREACHABLE: OutcomeStatus.unreachable,
             _TOO_WIDE: OutcomeStatus.too_wide}
_OK = OutcomeStatus.ok
_POSITION_CODE = {"top": 0, "next": 1, "front": 2}


class EffectModel:
    """Predicts the settled next scene of an action with the physics' semantics, in microseconds."""

    def __init__(self, displacement: float = DEFAULT_DISPLACEMENT, beliefs: Beliefs | None = None) -> None:
        if not (isinstance(displacement, (int, float)) and math.isfinite(displacement) and displacement > 0):
            raise UserError(f"displacement must be a positive number of metres, got {displacement!r}")
        if beliefs is not None and not isinstance(beliefs, Beliefs):
            raise UserError(f"beliefs must be a symbolic.Beliefs, got {type(beliefs).__name__}")
        self.displacement = float(displacement)
        self.beliefs = beliefs or DEFAULT_BELIEFS
        """The affordance rules held (symbolic/beliefs.py); the default holds them all."""
        if self.beliefs != DEFAULT_BELIEFS:
            # the full model's predict stays untouched (no extra call on its hot path); an ablated
            # one adjusts the full prediction where its switched rule decides
            self.predict = self._believed  # type: ignore[method-assign]

    def _believed(self, state: SceneState, action: Action) -> Prediction:
        """predict of an ablated model (symbolic/beliefs.py)."""
        return believed(self, state, action, EffectModel.predict(self, state, action))

    def predict(self, state: SceneState, action: Action) -> Prediction:
        """The predicted outcome of `action` in `state`; raises UserError for bad input."""
        if action.__class__ is not Action:
            raise UserError(f"expected an Action, got {type(action).__name__}")
        d = self.displacement
        hit = _CACHE.get(id(state))  # read(state, d), its cache hit inlined
        if hit is not None and hit() is state and hit.displacement == d:
            lay, ana = hit.lay, hit.ana
            if ana.__class__ is not Analysis:
                ana = hit.get()
        else:
            lay, ana = read(state, d)
        fields = action.__dict__  # one attribute read (a pydantic model's are slow) for three fields
        src, tgt = fields["source"], fields["target"]
        n = lay.n
        if src >= n or tgt >= n:
            action.check(n)
        if lay.gen is not None:
            return self._general(state, lay, ana, action)
        if lay.z[src] < TABLE_TOP_Z or lay.z[tgt] < TABLE_TOP_Z:
            # an object on the floor (pushed off the table): the robot cannot reach it, as physics says
            return Prediction(state, (), False, OutcomeStatus.off_table, src, ana, ana)
        child = ana.child
        g = src
        while child[g] >= 0:  # ana.top_of(src), inlined
            g = child[g]
        released = release(lay, g, tgt, _POSITION_CODE[fields["position"]], d)
        if released.__class__ is int:
            status = OutcomeStatus.off_table if released == _OFF_TABLE else OutcomeStatus.unreachable
            return Prediction(state, (), False, status, g, ana, ana)
        rx, ry, cz, land = released
        poses = lay.poses
        if poses is None:
            return self._settled(lay, ana, g, land, rx, ry, cz)
        if land >= 0:  # does g surely stay where it lands? (else _settled decides what falls)
            if lay.sph[land]:
                return self._settled(lay, ana, g, land, rx, ry, cz)
            # a sphere touches a face at the point below its centre: it rests anywhere on the face
            lim = lay.h[land] if lay.sph[g] else STABLE_FRAC * lay.h[land]
            if not (abs(rx - lay.x[land]) <= lim and abs(ry - lay.y[land]) <= lim):
                return self._settled(lay, ana, g, land, rx, ry, cz)
            on_stack = ana.support[land] >= 0
        else:
            on_stack = False
        # The common case, without the general path's copies: only g moves, nothing falls.
        # The state and its analysis are built on first use (most candidates are read for their
        # height or noop only): the Prediction holds the new layout, whose poses are the old ones
        # with g's replaced once built.
        x, y, z = lay.x, lay.y, lay.z
        moved = ()
        ddx, ddy, ddz = rx - x[g], ry - y[g], cz - z[g]
        if ddx or ddy or ddz:
            nx, ny, nz = list(x), list(y), list(z)
            nx[g], ny[g], nz[g] = rx, ry, cz
            if on_stack and _toppling(lay, ana, g, land, nx, ny):
                return self._settled(lay, ana, g, land, rx, ry, cz)
            if ddx * ddx + ddy * ddy + ddz * ddz > MOVED_TOL * MOVED_TOL:
                moved = (g,)
            new = Layout(tuple(nx), tuple(ny), tuple(nz), lay.h, lay.sph, lay.objects, None, lay.pairs)
        elif on_stack and _toppling(lay, ana, g, land, x, y):
            return self._settled(lay, ana, g, land, rx, ry, cz)
        else:
            new = Layout(x, y, z, lay.h, lay.sph, lay.objects, poses, lay.pairs)
        return Prediction(None, moved, False, _OK, g, ana, None, new, poses, d)

    def _general(self, state: SceneState, lay: Layout, ana: Analysis, action: Action) -> Prediction:
        """predict for a scene with shapes beyond cubes and spheres (symbolic/general_effect.py)."""
        d = self.displacement
        placed = place_general(lay, ana, action.source, action.target, _POSITION_CODE[action.position], d)
        if placed.__class__ is int:
            g = action.source if placed == _OFF_TABLE and lay.z[action.source] < TABLE_TOP_Z else ana.top_of(action.source)
            return Prediction(state, (), False, _FAILURES[placed], g, ana, ana)
        g, nx, ny, nz, falling, _land, turns = placed
        if not falling and not turns:  # the common case: only g moves, as the fast path's
            x, y, z = lay.x, lay.y, lay.z
            ddx, ddy, ddz = nx[g] - x[g], ny[g] - y[g], nz[g] - z[g]
            poses = list(lay.poses)
            poses[g] = _fast.pose((nx[g], ny[g], nz[g]), poses[g].orientation)
            poses = tuple(poses)
            nx, ny = tuple(nx), tuple(ny)
            new_lay = Layout(nx, ny, tuple(nz), lay.h, lay.sph, lay.objects, poses, lay.pairs, lay.gen.moved(nx, ny))
            after = _fast.state(lay.objects, poses)
            entry = remember_moved(after, new_lay, ana, g, d)
            moved = (g,) if ddx * ddx + ddy * ddy + ddz * ddz > MOVED_TOL * MOVED_TOL else ()
            return Prediction(after, moved, False, _OK, g, ana, entry)
        new_lay, pending, moved, fell = _apply(lay, ana, g, nx, ny, nz, falling, d, True, True, turns)
        after = _fast.state(lay.objects, new_lay.poses)
        remember(after, new_lay, pending, d)
        return Prediction(after, moved, fell, _OK, g, ana, pending)

    def _settled(self, lay: Layout, ana: Analysis, g: int, land: int, rx: float, ry: float,
                 cz: float) -> Prediction:
        """The general case of predict: something may fall or topple."""
        d = self.displacement
        nx, ny, nz = list(lay.x), list(lay.y), list(lay.z)
        nx[g], ny[g], nz[g] = rx, ry, cz
        falling = _settle(lay, ana, g, land, rx, ry, nx, ny, nz, d)
        new_lay, pending, moved, fell = _apply(lay, ana, g, nx, ny, nz, falling, d, True, True)
        after = _fast.state(lay.objects, new_lay.poses)
        remember(after, new_lay, pending, d)
        return Prediction(after, moved, fell, _OK, g, ana, pending)


def transition(lay: Layout, ana: Analysis, source: int, target: int, position: int, displacement: float,
               near: bool = True, lazy: bool = False):
    """Apply one action to a layout: (layout, analysis, moved, fell, grasped), or an int failure
    code (1 off the table, 2 unreachable) when nothing changes.

    position: 0 top, 1 next, 2 front; near=False leaves next/front out of the new analysis;
    lazy=True returns a Pending analysis instead.
    """
    placed = place(lay, ana, source, target, position, displacement)
    if placed.__class__ is int:
        return placed
    g, nx, ny, nz, falling, _land = placed
    new_lay, pending, moved, fell = _apply(lay, ana, g, nx, ny, nz, falling, displacement, near, lazy)
    return new_lay, pending, moved, fell, g


def _apply(lay: Layout, ana: Analysis, g: int, nx, ny, nz, falling: list[int], displacement: float,
           near: bool, lazy: bool, turns=None):
    """The layout after g and the fallen objects went to nx, ny, nz: (layout, analysis or
    Pending, moved, fell)."""
    x, y, z = lay.x, lay.y, lay.z
    poses = list(lay.poses) if lay.poses is not None else [None] * lay.n
    moved = []
    keep = lay.gen is not None  # shapes beyond cubes and spheres keep their orientation (a lying cylinder)
    for i in (falling if g in falling else [g, *falling]):
        if nx[i] != x[i] or ny[i] != y[i] or nz[i] != z[i]:
            poses[i] = (_fast.pose((nx[i], ny[i], nz[i]), turns.get(i, poses[i].orientation) if turns
                                   else poses[i].orientation) if keep
                        else _fast.pose((nx[i], ny[i], nz[i])))
            ddx, ddy, ddz = nx[i] - x[i], ny[i] - y[i], nz[i] - z[i]
            if ddx * ddx + ddy * ddy + ddz * ddz > MOVED_TOL * MOVED_TOL:
                moved.append(i)
    moved.sort()
    if turns:  # an object turned (a plank leaning): its footprint is read anew
        nx, ny, nz, poses = tuple(nx), tuple(ny), tuple(nz), tuple(poses)
        new_lay = Layout(nx, ny, nz, lay.h, lay.sph, lay.objects, poses, lay.pairs, gen_of(lay.objects, poses, nx, ny, nz))
    else:
        new_lay = lay.moved(tuple(nx), tuple(ny), tuple(nz), tuple(poses))
    pending = Pending(new_lay, ana, g, not falling or falling == [g], displacement, near)
    return new_lay, (pending if lazy else pending.get()), tuple(moved), bool(falling)


def place(lay: Layout, ana: Analysis, source: int, target: int, position: int, displacement: float):
    """Where everything ends up: (grasped, xs, ys, zs, fallen objects, what it landed on or -1),
    or an int failure code (1 off the table, 2 unreachable, 3 too wide to grasp)."""
    if lay.gen is not None:  # (a leaning plank's new tilt is left out here: searches read heights only)
        placed = place_general(lay, ana, source, target, position, displacement)
        return placed if placed.__class__ is int else placed[:6]
    if lay.z[source] < TABLE_TOP_Z or lay.z[target] < TABLE_TOP_Z:  # on the floor
        return _OFF_TABLE
    g = ana.top_of(source)
    released = release(lay, g, target, position, displacement)
    if released.__class__ is int:
        return released
    rx, ry, cz, land = released
    nx, ny, nz = list(lay.x), list(lay.y), list(lay.z)
    nx[g], ny[g], nz[g] = rx, ry, cz
    return g, nx, ny, nz, _settle(lay, ana, g, land, rx, ry, nx, ny, nz, displacement), land


def release(lay: Layout, g: int, target: int, position: int, displacement: float):
    """Where the grasped object g is let go: (x, y, centre z on contact, what it touches or -1),
    or an int failure code (1 off the table, 2 unreachable)."""
    x, y, z, h = lay.x, lay.y, lay.z, lay.h
    rx, ry = x[target], y[target]
    if position == 1:
        ry += displacement
    elif position == 2:
        rx += displacement
    if not (TABLE_X[0] < rx < TABLE_X[1] and TABLE_Y[0] < ry < TABLE_Y[1]):
        return _OFF_TABLE
    hg = h[g]
    land, cz, off = -1, TABLE_TOP_Z + hg, 0.0
    sph = lay.sph
    sph_g = sph[g]
    for j, e, hj in lay.pairs[2][g]:  # e = hg + hj: beyond it no contact, whatever the shapes
        dx = x[j] - rx
        if not -e < dx < e:
            continue
        dy = y[j] - ry
        if not -e < dy < e:
            continue
        if sph_g or sph[j]:
            c = _contact_z(hg, sph_g, hj, sph[j], z[j], dx, dy)
            if c is None:
                continue
        else:  # two boxes, the common case, inline
            e -= CONTACT_MARGIN
            if not (-e < dx < e and -e < dy < e):
                continue
            c = z[j] + hj + hg
        d2 = dx * dx + dy * dy
        # Tops within TOP_TOL of each other (columns built alike, settling noise): the object
        # ends up carried by the one under its centre, so the outcome never depends on mm of
        # noise or on how objects are numbered.
        if c > cz + TOP_TOL:
            land, off, cz = j, d2, c
        elif c > cz - TOP_TOL and land >= 0:
            if d2 < off:
                land, off = j, d2
            cz = max(c, cz)
    gz = z[g] - REACH_CENTRE_Z
    rz = cz + RELEASE_GAP - REACH_CENTRE_Z
    reach2 = REACH_RADIUS * REACH_RADIUS
    if x[g] * x[g] + y[g] * y[g] + gz * gz > reach2 or rx * rx + ry * ry + rz * rz > reach2:
        return _UNREACHABLE
    return rx, ry, cz, land


def _contact_z(hg: float, g_sphere: bool, hj: float, j_sphere: bool, zj: float, dx: float, dy: float):
    """Centre height at which object g, lowered with its centre at offset (-dx, -dy) from j's,
    first touches j; None if it passes beside it. Cubes are upright boxes, spheres round."""
    if not g_sphere and not j_sphere:
        e = hg + hj - CONTACT_MARGIN
        return zj + hj + hg if (-e < dx < e and -e < dy < e) else None
    if g_sphere and j_sphere:
        d2 = dx * dx + dy * dy
        r = hg + hj
        return zj + math.sqrt(r * r - d2) if d2 < r * r else None
    # one box (half size a) and one sphere (radius r): the sphere touches the box's nearest
    # point, rho away horizontally from the sphere's centre
    a, r = (hj, hg) if g_sphere else (hg, hj)
    qx = abs(dx) - a
    qy = abs(dy) - a
    qx = qx if qx > 0 else 0.0
    qy = qy if qy > 0 else 0.0
    rho2 = qx * qx + qy * qy
    if rho2 >= (r - CONTACT_MARGIN) ** 2:
        return None
    rise = math.sqrt(r * r - rho2)
    return zj + hj + rise if g_sphere else zj + rise + hg
