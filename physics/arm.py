"""Arm-mode pick and place: the UR10 really moves, grasps by friction and releases on contact."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from llmscaffold.core.base.types import OutcomeStatus, SceneState
from llmscaffold.physics import placement as pl
from llmscaffold.physics.robot import Robot, Sim
from llmscaffold.physics.scene import bounds, yaw_of
from llmscaffold.physics.urdf import GRIPPER
from llmscaffold.symbolic.geometry import GRIP_MAX_WIDTH, extents, yaw_free

CLEARANCE = 0.025  # margin between a carried object's bottom and the highest top
CREEP_FROM = 0.002  # the fast descent ends this far above the predicted contact
CREEP_SPEED = 0.5  # fraction of the joint speed limits while feeling for contact
RETREAT = 0.055  # lift the open finger tips SAFETY above the released object
PRE_GRASP = 0.01  # finger clearance on each side before closing
HOVER = 0.025  # vertical lead-in above a grasp or release point
FINGER_TIP = 0.015  # the finger tips reach this far below the TCP
GRIPPER_RADIUS = 0.06  # horizontal half-extent of the open gripper
SAFETY = 0.015  # vertical margin kept above objects on straight moves
ROOM = 0.02  # side clearance of the open fingers that is good enough for a grasp

Result = tuple[OutcomeStatus, str, "tuple[float, float, float] | None"]


def _travel_z(state: SceneState, held: int) -> float:
    """A TCP height from which the held object's bottom clears every top by CLEARANCE."""
    tops = [p.position[2] + bounds(o, p.orientation)[5] for o, p in zip(state.objects, state.poses)]
    return max(tops) + bounds(state.objects[held], state.poses[held].orientation)[4] + CLEARANCE


def _radius(spec, orientation, cube_factor: float = math.sqrt(2)) -> float:
    """Horizontal reach of an object from its centre (a cube's half size times cube_factor)."""
    if spec.shape == "cube" or spec.shape == "sphere":
        return spec.size / 2 * (cube_factor if spec.shape == "cube" else 1.0)
    b = bounds(spec, orientation)
    return math.hypot(max(b[0], b[1]), max(b[2], b[3]))


def _grip_half(spec, orientation) -> float:
    """Half the width the fingers close across (half the size for cubes and spheres)."""
    if spec.shape == "cube" or spec.shape == "sphere":
        return spec.size / 2
    e = extents(spec, yaw_free(orientation))
    return min(e[0] + e[1], e[2] + e[3]) / 2


def _touches_other(sim: Sim, body: int, allowed: Sequence[int]) -> bool:
    for c in sim.p.getContactPoints(bodyA=body, physicsClientId=sim.cid):
        if c[2] not in allowed:
            return True
    return False


def grasp_yaw(state: SceneState, index: int, current: float = 0.0) -> float:
    """Gripper yaw for grasping an object: across two faces of a cube (its yaw modulo a
    quarter turn); among the closing axes with room beside the object, the one needing the
    least wrist turn from the current yaw."""
    spec, pose = state.objects[index], state.poses[index]
    if spec.shape == "cube":
        base = yaw_of(pose.orientation)
        options = [base + k * math.pi / 2 for k in range(4)]
    elif spec.shape == "sphere":
        options = [k * math.pi / 4 for k in range(8)]
    else:  # across the object's narrow side: the closing axis along its (yaw-free) x or y
        base = yaw_of(pose.orientation)
        e = extents(spec, yaw_free(pose.orientation))
        across = [k for k in range(4) if (e[0] + e[1] if k % 2 else e[2] + e[3]) <= GRIP_MAX_WIDTH + 1e-9]
        options = [base + k * math.pi / 2 for k in (across or range(4))]
    c = np.array(pose.position)
    reach_u = _grip_half(spec, pose.orientation) + PRE_GRASP + GRIPPER.finger[1]  # finger outer faces, open
    reach_v = GRIPPER.finger[0] / 2
    below = bounds(spec, pose.orientation)[4]
    rooms = []
    for yaw in options:
        u = np.array([math.sin(yaw), -math.cos(yaw)])  # the closing axis (tool y)
        room = 1.0
        for j, (o, p) in enumerate(zip(state.objects, state.poses)):
            d = np.array(p.position) - c
            if j == index or abs(d[2]) > below + bounds(o, p.orientation)[4] + FINGER_TIP:
                continue
            r = _radius(o, p.orientation)
            du, dv = abs(d[:2] @ u), abs(d[0] * u[1] - d[1] * u[0])
            room = min(room, max(du - reach_u - r, dv - reach_v - r))
        rooms.append(room)
    enough = min(max(rooms), ROOM)
    turn = [abs((y - current + math.pi) % (2 * math.pi) - math.pi) for y in options]
    best = min((t, k) for k, t in enumerate(turn) if rooms[k] >= enough - 1e-9)[1]
    yaw = options[best]
    return current + (yaw - current + math.pi) % (2 * math.pi) - math.pi


def pick_and_place(sim: Sim, robot: Robot, bodies: Sequence[int], before: SceneState,
                   grasped: int, release_xy: tuple[float, float]) -> Result:
    """Approach, descend, grasp, lift, transfer, descend to contact, release, retreat."""
    tool = robot.kin.fk(robot.q())
    yaw_now = math.atan2(tool[1, 0], tool[0, 0])
    yaw = grasp_yaw(before, grasped, yaw_now)
    spec, pose = before.objects[grasped], before.poses[grasped]
    body = bodies[grasped]
    grasp = np.array(pose.position)
    # Small objects are held above their centre, so the finger tips stay off the support.
    reach = bounds(spec, pose.orientation)
    grasp[2] = max(grasp[2], grasp[2] - reach[4] + FINGER_TIP + 0.003)
    travel = _travel_z(before, grasped)
    land = pl.landing_z(sim, spec, release_xy, yaw_of(pose.orientation), skip=body, orientation=pose.orientation)
    opening = _grip_half(spec, pose.orientation) + PRE_GRASP
    release = np.array([release_xy[0], release_xy[1], land + pl.RELEASE_GAP])
    for label, pt in (("grasp", grasp), ("release", release)):
        if robot.line(pt, pt, yaw, robot.home_q) is None:
            return (OutcomeStatus.unreachable,
                    f"the {label} point {np.round(pt, 3).tolist()} is out of the arm's reach", None)

    here = robot.tcp_position()
    # Straight over to just above the object when nothing is in the way; else up to a safe
    # height, across and down (see _route).
    pre_grasp = grasp + np.array([0.0, 0.0, reach[5] + FINGER_TIP + HOVER])
    # The object to grasp counts as an obstacle until the gripper is right above it.
    approach = _path(robot, _route(before, here, pre_grasp, -1, None) + [grasp], yaw, yaw_now)
    if approach is None:
        return OutcomeStatus.unreachable, "no reachable path to the grasp point", None
    robot.grip(opening=opening, max_steps=12)
    for seg in approach:
        robot.track(seg)
    robot.grip(opening=0.0)
    if not all(robot.touching(body)):
        robot.grip(opening=opening)
        _retreat(robot, travel, yaw)
        return OutcomeStatus.grasp_failed, f"the fingers closed on nothing at the {spec.name}", None

    # Aim the object, not the tool: it may sit a little off the TCP after the grasp.
    obj = np.array(sim.p.getBasePositionAndOrientation(body, physicsClientId=sim.cid)[0])
    offset = obj[2] - robot.tcp_position()[2]
    near = np.array([release[0], release[1], release[2] + CREEP_FROM - offset])
    lift = robot.tcp_position() + np.array([0.0, 0.0, HOVER])
    pre_release = near + np.array([0.0, 0.0, HOVER])
    route = _route(before, lift, pre_release, grasped, (2 * max(reach[4], _radius(spec, pose.orientation, 1.0)), offset))
    carry = _path(robot, [robot.tcp_position()] + route + [near], yaw)
    if carry is None:
        robot.grip(opening=opening)
        _retreat(robot, travel, yaw)
        return OutcomeStatus.unreachable, "no reachable path to the release point", None
    allowed = (robot.body,)
    touching = lambda: _touches_other(sim, body, allowed)  # noqa: E731
    # Contact counts only on the final descent: at first the object still rests on its support.
    for seg in carry[:-1]:
        robot.track(seg)
    if not any(robot.touching(body)):
        pl.settle(sim, bodies)
        return OutcomeStatus.dropped, f"the {spec.name} slipped out during the transfer", None
    # The object may have slid along the pads on the way: correct the descent for it.
    obj = np.array(sim.p.getBasePositionAndOrientation(body, physicsClientId=sim.cid)[0])
    near = near - (obj - robot.tcp_position() - np.array([0.0, 0.0, offset]))
    down = robot.line(robot.tcp_position(), near, yaw, robot.q(), HOVER / 2) or carry[-1]
    robot.track(down, stop=touching)
    if not touching():
        deep = near - np.array([0.0, 0.0, 0.03])
        creep = robot.line(near, deep, yaw, robot.q(), 0.015)
        if creep is not None:
            robot.track(creep, speed=CREEP_SPEED, stop=touching)
    released_at = sim.p.getBasePositionAndOrientation(body, physicsClientId=sim.cid)[0]
    robot.grip(opening=opening)
    _retreat(robot, robot.tcp_position()[2] + RETREAT, yaw)
    pl.settle(sim, bodies)
    return OutcomeStatus.ok, "", tuple(released_at)  # type: ignore[return-value]


_DOWN_POINTS = 3  # waypoints of a vertical line (joint interpolation between them is ~straight)


def _path(robot: Robot, corners: list[np.ndarray], yaw: float,
          yaw_from: float | None = None) -> list[list[np.ndarray]] | None:
    """Joint waypoints of the straight TCP lines between corners; None if unreachable.

    Each line is tracked on its own (the arm stops at corners): sweeping through a corner at
    speed lets the servo cut it by centimetres, into the neighbours of a grasped object. The
    wrist turns from yaw_from to yaw along the way, not all at once at the start.
    """
    out: list[list[np.ndarray]] = []
    q = robot.q()
    lengths = [float(np.linalg.norm(b - a)) for a, b in zip(corners[:-1], corners[1:])]
    # The turn is complete before the last line (the final descent onto an object).
    total, done = max(sum(lengths[:-1]) if len(lengths) > 1 else lengths[0], 1e-9), 0.0
    turn = 0.0 if yaw_from is None else yaw - yaw_from
    for (a, b), length in zip(zip(corners[:-1], corners[1:]), lengths):
        if length < 1e-4:
            continue
        vertical = abs(a[2] - b[2]) > np.hypot(*(a[:2] - b[:2]))
        n = _DOWN_POINTS if vertical else max(1, int(np.ceil(length / 0.12)))
        y0 = yaw - turn * max(0.0, 1 - done / total)
        done += length
        y1 = yaw - turn * max(0.0, 1 - done / total)
        seg = robot.line(a, b, y0, q, spacing=length / n + 1e-9, yaw_end=y1)
        if seg is None:
            return None
        out.append(seg)
        q = seg[-1]
    return out


def _route(state: SceneState, a: np.ndarray, b: np.ndarray, skip: int,
           held: tuple[float, float] | None) -> list[np.ndarray]:
    """Corners from a to b for the gripper (holding (size, centre offset above the TCP), or
    nothing): straight if that keeps SAFETY above everything passed over, else up to the
    lowest safe height over the objects in the corridor, across, and down."""
    drop = FINGER_TIP if held is None else max(FINGER_TIP, held[0] / 2 - held[1])
    widen = GRIPPER_RADIUS + (held[0] / 2 if held else 0.0)
    n = max(2, int(np.ceil(np.linalg.norm(b - a) / 0.01)) + 1)
    pts = np.linspace(a, b, n)
    need = np.full(n, -np.inf)  # lowest TCP height allowed at each sample
    for j, (o, p) in enumerate(zip(state.objects, state.poses)):
        if j == skip:
            continue
        c = p.position
        over = np.hypot(pts[:, 0] - c[0], pts[:, 1] - c[1]) < widen + _radius(o, p.orientation, 1.0)
        need[over] = np.maximum(need[over], c[2] + bounds(o, p.orientation)[5] + SAFETY + drop)
    if np.all(pts[:, 2] >= need):
        return [a, b]
    h = float(np.max(need)) + 0.005
    return [a, np.array([a[0], a[1], max(a[2], h)]), np.array([b[0], b[1], max(b[2], h)]), b]


def _retreat(robot: Robot, z: float, yaw: float) -> None:
    at = robot.tcp_position()
    up = robot.line(at, np.array([at[0], at[1], z]), yaw, robot.q(), 0.05)
    if up:
        robot.track(up)
