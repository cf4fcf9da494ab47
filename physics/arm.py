"""Arm-mode pick and place: the UR10 really moves, grasps by friction and releases on contact."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from llmscaffold.core.types import TABLE_TOP_Z, OutcomeStatus, SceneState
from llmscaffold.physics import placement as pl
from llmscaffold.physics.robot import Robot, Sim
from llmscaffold.physics.scene import yaw_of

CLEARANCE = 0.05  # travel this far above the highest thing on the table
CREEP_FROM = 0.003  # the fast descent ends this far above the predicted contact
CREEP_SPEED = 0.3  # fraction of the joint speed limits while feeling for contact
RETREAT = 0.045  # lift the open fingers clear of the released object
PRE_GRASP = 0.012  # finger clearance on each side before closing

Result = tuple[OutcomeStatus, str, "tuple[float, float, float] | None"]


def _travel_z(state: SceneState, held: int) -> float:
    tops = [p.position[2] + o.size / 2 for o, p in zip(state.objects, state.poses)]
    return max(max(tops) + CLEARANCE + state.objects[held].size, TABLE_TOP_Z + 0.15)


def _touches_other(sim: Sim, body: int, allowed: Sequence[int]) -> bool:
    for c in sim.p.getContactPoints(bodyA=body, physicsClientId=sim.cid):
        if c[2] not in allowed:
            return True
    return False


def pick_and_place(sim: Sim, robot: Robot, bodies: Sequence[int], before: SceneState,
                   grasped: int, release_xy: tuple[float, float], yaw: float) -> Result:
    """Approach, descend, grasp, lift, transfer, descend to contact, release, retreat."""
    spec, pose = before.objects[grasped], before.poses[grasped]
    body = bodies[grasped]
    grasp = np.array(pose.position)
    travel = _travel_z(before, grasped)
    land = pl.landing_z(sim, spec, release_xy, yaw_of(pose.orientation), skip=body)
    release = np.array([release_xy[0], release_xy[1], land + pl.RELEASE_GAP])
    for label, pt in (("grasp", grasp), ("release", release)):
        if robot.line(pt, pt, yaw, robot.home_q) is None:
            return (OutcomeStatus.unreachable,
                    f"the {label} point {np.round(pt, 3).tolist()} is out of the arm's reach", None)

    above_src = np.array([grasp[0], grasp[1], travel])
    above_dst = np.array([release[0], release[1], travel])
    here = robot.tcp_position()
    # Up (if below travel height), across, down: one smooth motion through the corners.
    corner = np.array([here[0], here[1], max(here[2], travel)])
    approach = _path(robot, [here, corner, above_src, grasp], yaw)
    if approach is None:
        return OutcomeStatus.unreachable, "no reachable path to the grasp point", None
    robot.grip(opening=spec.size / 2 + PRE_GRASP, max_steps=12)
    for seg in approach:
        robot.track(seg)
    robot.grip(opening=0.0)
    if not all(robot.touching(body)):
        robot.grip(opening=spec.size / 2 + PRE_GRASP)
        _retreat(robot, travel, yaw)
        return OutcomeStatus.grasp_failed, f"the fingers closed on nothing at the {spec.name}", None

    # Aim the object, not the tool: it may sit a little off the TCP after the grasp.
    obj = np.array(sim.p.getBasePositionAndOrientation(body, physicsClientId=sim.cid)[0])
    offset = obj[2] - robot.tcp_position()[2]
    near = np.array([release[0], release[1], release[2] + CREEP_FROM - offset])
    carry = _path(robot, [robot.tcp_position(), above_src, above_dst, near], yaw)
    if carry is None:
        robot.grip(opening=spec.size / 2 + PRE_GRASP)
        _retreat(robot, travel, yaw)
        return OutcomeStatus.unreachable, "no reachable path to the release point", None
    allowed = (robot.body,)
    touching = lambda: _touches_other(sim, body, allowed)  # noqa: E731
    # Contact counts only on the way down: at the start the object still rests on its support.
    for seg in carry[:-1]:
        robot.track(seg)
    robot.track(carry[-1], stop=touching)
    if not any(robot.touching(body)):
        pl.settle(sim, bodies)
        return OutcomeStatus.dropped, f"the {spec.name} slipped out during the transfer", None
    if not touching():
        deep = near - np.array([0.0, 0.0, 0.03])
        creep = robot.line(near, deep, yaw, robot.q(), 0.015)
        if creep is not None:
            robot.track(creep, speed=CREEP_SPEED, stop=touching)
    released_at = sim.p.getBasePositionAndOrientation(body, physicsClientId=sim.cid)[0]
    robot.grip(opening=spec.size / 2 + PRE_GRASP)
    _retreat(robot, robot.tcp_position()[2] + RETREAT, yaw)
    pl.settle(sim, bodies)
    return OutcomeStatus.ok, "", tuple(released_at)  # type: ignore[return-value]


_DOWN_POINTS = 3  # waypoints of a vertical line (joint interpolation between them is ~straight)


def _path(robot: Robot, corners: list[np.ndarray], yaw: float) -> list[list[np.ndarray]] | None:
    """Joint waypoints of the straight TCP lines between corners; None if unreachable.

    Each line is tracked on its own (the arm stops at corners): sweeping through a corner at
    speed lets the servo cut it by centimetres, into the neighbours of a grasped object.
    """
    out: list[list[np.ndarray]] = []
    q = robot.q()
    for a, b in zip(corners[:-1], corners[1:]):
        length = float(np.linalg.norm(b - a))
        if length < 1e-4:
            continue
        vertical = abs(a[2] - b[2]) > np.hypot(*(a[:2] - b[:2]))
        n = _DOWN_POINTS if vertical else max(1, int(np.ceil(length / 0.12)))
        seg = robot.line(a, b, yaw, q, spacing=length / n + 1e-9)
        if seg is None:
            return None
        out.append(seg)
        q = seg[-1]
    return out


def _retreat(robot: Robot, z: float, yaw: float) -> None:
    at = robot.tcp_position()
    up = robot.line(at, np.array([at[0], at[1], z]), yaw, robot.q(), 0.05)
    if up:
        robot.track(up)
