"""Where things are and where they land: stack tops, landing heights, settling, judging."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from llmscaffold.core.base.types import ObjectSpec, Pose, SceneState
from llmscaffold.physics.robot import Sim
from llmscaffold.physics.scene import bounds, on_table

RELEASE_GAP = 0.001  # the object is let go this far above the predicted contact
MOVED_TOL = 0.01  # an object "moved" if its centre shifted more than this
FELL_TOL = 0.015  # a placed object "fell" if it ended this far from where it was released
REST_LIN = 0.002  # m/s: below this (and REST_ANG) an object counts as at rest
REST_ANG = 0.02  # rad/s (looser lets a rocking cube be recorded mid-rock)


def top_of_stack(state: SceneState, index: int) -> int:
    """The object at the top of the stack that index belongs to (index itself if none on it)."""
    cur = index
    seen = {cur}
    while True:
        above = _directly_above(state, cur)
        if above is None or above in seen:
            return cur
        seen.add(above)
        cur = above


def _directly_above(state: SceneState, i: int) -> int | None:
    pi = np.array(state.poses[i].position)
    si = state.objects[i].size
    bi = bounds(state.objects[i], state.poses[i].orientation)
    best, best_z = None, math.inf
    for j, (spec, pose) in enumerate(zip(state.objects, state.poses)):
        if j == i:
            continue
        pj = np.array(pose.position)
        dz = pj[2] - pi[2]
        if spec.shape in _PAPER and state.objects[i].shape in _PAPER:
            gap = dz - (si + spec.size) / 2
            over = np.hypot(*(pj[:2] - pi[:2])) < 0.45 * (si + spec.size)
        else:  # bottom on top, centre over the footprint (a plank bridging: over one of its supports)
            bj = bounds(spec, pose.orientation)
            gap = dz - bi[5] - bj[4]
            over = -bi[0] < pj[0] - pi[0] < bi[1] and -bi[2] < pj[1] - pi[1] < bi[3]
        if -0.01 < gap < 0.01 and over:
            if pj[2] < best_z:
                best, best_z = j, pj[2]
    return best


_PAPER = ("cube", "sphere")


def _bottom_profile(spec: ObjectSpec, rho: np.ndarray, below: float) -> np.ndarray:
    """Height of the object's centre above its lowest surface point at horizontal offset rho
    (`below` for shapes other than the sphere: taken as flat-bottomed, so lowered a little high)."""
    half = spec.size / 2
    if spec.shape != "sphere":
        return np.full_like(rho, half if spec.shape == "cube" else below)
    return np.sqrt(np.maximum(half**2 - rho**2, 0.0))


def _footprint(spec: ObjectSpec, yaw: float, reach: Sequence[float] | None = None) -> np.ndarray:
    """Horizontal offsets (k x 2) sampled under the object for downward rays (reach: bounds())."""
    half = spec.size / 2 * 0.95
    if spec.shape not in _PAPER and reach is not None:  # a grid over the world footprint
        us = np.linspace(-reach[0], reach[1], 5) * 0.95
        vs = np.linspace(-reach[2], reach[3], 5 if reach[2] + reach[3] < 0.1 else 11) * 0.95
        return np.array([[u, v] for u in us for v in vs], float)
    if spec.shape == "cube":
        grid = np.array([[u, v] for u in (-1, 0, 1) for v in (-1, 0, 1)], float) * half
        c, s = math.cos(yaw), math.sin(yaw)
        return grid @ np.array([[c, s], [-s, c]])
    ring = [[half * 0.6 * math.cos(a), half * 0.6 * math.sin(a)]
            for a in np.linspace(0, 2 * math.pi, 6, endpoint=False)]
    return np.array([[0.0, 0.0], *ring])


# Collision filter groups: PyBullet puts dynamic bodies in group 1 and static ones in 2; the
# robot lives in robot.ROBOT_GROUP (8) so that downward rays can skip it (and, briefly, a held object).
_SKIP_GROUP = 16
_RAY_MASK = 1 | 2 | 4


def landing_z(sim: Sim, spec: ObjectSpec, xy: Sequence[float], yaw: float,
              skip: int | None = None, orientation: Sequence[float] | None = None) -> float:
    """Centre height at which the object, lowered at xy, first touches what is below it.

    Rays pass through the robot and through the body `skip` (the object being placed);
    orientation (the object's, kept while lowered) matters for shapes beyond cubes and spheres.
    """
    p, cid = sim.p, sim.cid
    reach = bounds(spec, orientation) if orientation is not None and spec.shape not in _PAPER else None
    offs = _footprint(spec, yaw, reach)
    prof = _bottom_profile(spec, np.hypot(offs[:, 0], offs[:, 1]), reach[4] if reach else 0.0)
    starts = [(xy[0] + o[0], xy[1] + o[1], 3.0) for o in offs]
    ends = [(xy[0] + o[0], xy[1] + o[1], -0.1) for o in offs]
    if skip is not None:
        p.setCollisionFilterGroupMask(skip, -1, _SKIP_GROUP, -1, physicsClientId=cid)
    try:
        hits = p.rayTestBatch(starts, ends, collisionFilterMask=_RAY_MASK, physicsClientId=cid)
    finally:
        if skip is not None:
            p.setCollisionFilterGroupMask(skip, -1, 1, -1, physicsClientId=cid)
    best = 0.0
    for k, hit in enumerate(hits):
        if hit[0] >= 0:
            best = max(best, hit[3][2] + prof[k])
    return best


def read_poses(sim: Sim, bodies: Sequence[int]) -> tuple[Pose, ...]:
    """Current poses of the bodies."""
    out = []
    for b in bodies:
        pos, orn = sim.p.getBasePositionAndOrientation(b, physicsClientId=sim.cid)
        out.append(Pose(position=tuple(pos), orientation=tuple(orn)))  # type: ignore[arg-type]
    return tuple(out)


def settle(sim: Sim, bodies: Sequence[int], min_steps: int = 12, max_steps: int = 720,
           check_every: int = 4, calm_checks: int = 3) -> int:
    """Step until every body is at rest for a few checks in a row; returns steps taken."""
    p, cid = sim.p, sim.cid
    calm, taken = 0, 0
    while taken < max_steps:
        sim.step(check_every)
        taken += check_every
        at_rest = True
        for b in bodies:
            lin, ang = p.getBaseVelocity(b, physicsClientId=cid)
            # Spin about the vertical does not matter; rocking and sliding do.
            if (lin[0] ** 2 + lin[1] ** 2 + lin[2] ** 2 > REST_LIN**2
                    or ang[0] ** 2 + ang[1] ** 2 > REST_ANG**2):
                at_rest = False
                break
        calm = calm + 1 if at_rest else 0
        if calm >= calm_checks and taken >= min_steps:
            break
    return taken


def judge(before: SceneState, after: SceneState, placed: int | None,
          release: Sequence[float] | None) -> tuple[tuple[int, ...], bool, list[int]]:
    """(moved objects, whether something fell, objects newly off the table) after an action."""
    moved, fell = [], False
    for i, (a, b) in enumerate(zip(before.poses, after.poses)):
        if np.linalg.norm(np.subtract(a.position, b.position)) > MOVED_TOL:
            moved.append(i)
            if i != placed:
                fell = True  # something we did not place was disturbed
    if placed is not None and release is not None:
        end = np.array(after.poses[placed].position)
        if np.linalg.norm(end - np.asarray(release)) > FELL_TOL:
            fell = True
    # Only what this action put off the table counts (an object may lie on the floor already).
    off = [i for i, (o, a, b) in enumerate(zip(after.objects, before.poses, after.poses))
           if on_table(a, o) and not on_table(b, o)]
    return tuple(moved), fell, off


def set_poses(sim: Sim, bodies: Sequence[int], poses: Sequence[Pose]) -> None:
    """Teleport bodies to poses, at rest."""
    for b, pose in zip(bodies, poses):
        sim.p.resetBasePositionAndOrientation(b, pose.position, pose.orientation,
                                              physicsClientId=sim.cid)
        sim.p.resetBaseVelocity(b, (0, 0, 0), (0, 0, 0), physicsClientId=sim.cid)
