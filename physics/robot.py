"""The simulated UR10 with its gripper: loading, IK paths and a joint-tracking control loop."""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

from llmscaffold.physics.kinematics import IK_POS_TOL, UR10Kinematics, down_rotation
from llmscaffold.physics.scene import DT, FINGER_FRICTION, ROBOT_BASE

ROBOT_GROUP = 8  # collision filter group of every robot link (rays skip it)
from llmscaffold.physics.urdf import GRIPPER, JOINT_EFFORT, JOINT_SPEED, ur10_urdf_path

ARM = (0, 1, 2, 3, 4, 5)
FINGERS = (7, 8)
TCP_LINK = 9
# Elbow up, tool down, above the middle of the table (found by IK from a generic seed).
HOME_SEED = np.array([2.865, -1.72, 1.985, -1.837, -1.571, -1.848])
HOME_TCP = (0.6, 0.0, 0.8)
GRIP_FORCE = 40.0
FINGER_SPEED = 0.5
_VMAX = np.array(JOINT_SPEED)
# Acceleration limits (rad/s^2): what each joint's torque limit can give the outstretched arm
# (the shoulder lifts ~11 kg m^2 against gravity with 330 N m); beyond them the servo lags by
# centimetres.
_AMAX = np.array([25.0, 15.0, 40.0, 60.0, 60.0, 60.0])
_KIN = UR10Kinematics(ROBOT_BASE)
_ZERO6, _ONES6 = [0.0] * 6, [1.0] * 6
_GAINS = [1.0] * 6  # position gains of the servo: stiff, so tracking lags by millimetres
_HOME_Q, _err = _KIN.ik(np.array(HOME_TCP), down_rotation(0.0), HOME_SEED)
assert _err < IK_POS_TOL, "the home pose must be reachable"


def _trapezoid(total: float, acc: float, vmax: float) -> np.ndarray:
    """Path parameter at each step: accelerate, cruise at vmax, decelerate, stop at total.

    The parameter is time at the joint speed limits, so vmax = 1 is full speed and acc (per
    second) keeps every joint within its acceleration limit.
    """
    t_ramp = vmax / acc
    if total < vmax * t_ramp:  # never reaches full speed: a triangle
        t_ramp = math.sqrt(total / acc)
        vmax = acc * t_ramp
    duration = 2 * t_ramp + (total - vmax * t_ramp) / vmax
    t = np.arange(1, max(2, int(math.ceil(duration / DT))) + 1) * DT
    t = np.minimum(t, duration)
    up = 0.5 * acc * np.minimum(t, t_ramp) ** 2
    cruise = vmax * np.clip(t - t_ramp, 0.0, duration - 2 * t_ramp)
    down_t = np.clip(t - (duration - t_ramp), 0.0, t_ramp)
    down = vmax * down_t - 0.5 * acc * down_t**2
    return np.minimum(up + cruise + down, total)


class Sim:
    """One PyBullet client and its step counter."""

    def __init__(self, p: Any, cid: int):
        self.p, self.cid, self.steps = p, cid, 0

    def step(self, n: int = 1) -> None:
        """Advance the simulation n fixed steps."""
        for _ in range(n):
            self.p.stepSimulation(physicsClientId=self.cid)
        self.steps += n


class Robot:
    """A UR10 with a parallel-jaw gripper on a pedestal, driven by position control."""

    @staticmethod
    def kinematics() -> UR10Kinematics:
        """The arm's kinematic model (shared, stateless)."""
        return _KIN

    @staticmethod
    def home() -> np.ndarray:
        """Joint angles of the home pose."""
        return _HOME_Q.copy()

    def __init__(self, sim: Sim):
        self.sim, p, cid = sim, sim.p, sim.cid
        self.kin = _KIN
        self.body = p.loadURDF(ur10_urdf_path(), ROBOT_BASE, useFixedBase=True,
                               physicsClientId=cid)
        for link in range(-1, TCP_LINK + 1):
            p.setCollisionFilterGroupMask(self.body, link, ROBOT_GROUP, -1, physicsClientId=cid)
        for link in FINGERS:
            p.changeDynamics(self.body, link, lateralFriction=FINGER_FRICTION,
                             spinningFriction=0.01, physicsClientId=cid)
        self.home_q = _HOME_Q.copy()
        # Couple the fingers so they move as mirror images: two independently forced fingers
        # let a held object drift sideways freely (a neutral equilibrium).
        gear = p.createConstraint(self.body, FINGERS[0], self.body, FINGERS[1], p.JOINT_GEAR,
                                  (0, 1, 0), (0, 0, 0), (0, 0, 0), physicsClientId=cid)
        p.changeConstraint(gear, gearRatio=-1, erp=0.2, maxForce=200, physicsClientId=cid)
        self.reset_home()

    # -- state ---------------------------------------------------------------------------
    def q(self) -> np.ndarray:
        """Current arm joint angles."""
        states = self.sim.p.getJointStates(self.body, ARM, physicsClientId=self.sim.cid)
        return np.array([s[0] for s in states])

    def tcp_position(self) -> np.ndarray:
        """World position of the tool centre point (between the finger pads)."""
        return self.kin.fk(self.q())[:3, 3]

    def opening(self) -> float:
        """Mean finger travel from the centre line, metres."""
        states = self.sim.p.getJointStates(self.body, FINGERS, physicsClientId=self.sim.cid)
        return float(np.mean([s[0] for s in states]))

    def reset_home(self) -> None:
        """Teleport to the home pose with open fingers (no simulation steps)."""
        p, cid = self.sim.p, self.sim.cid
        for j, v in zip(ARM, self.home_q):
            p.resetJointState(self.body, j, float(v), 0.0, physicsClientId=cid)
        for j in FINGERS:
            p.resetJointState(self.body, j, GRIPPER.max_opening * 0.85, 0.0, physicsClientId=cid)
        self._command(self.home_q)
        self._fingers(GRIPPER.max_opening * 0.85, GRIP_FORCE)

    # -- planning ------------------------------------------------------------------------
    def line(self, start: np.ndarray, end: np.ndarray, yaw: float, seed: np.ndarray,
             spacing: float = 0.04, yaw_end: float | None = None) -> list[np.ndarray] | None:
        """Joint waypoints along the straight TCP line start -> end, or None if unreachable.

        The tool points down; its yaw turns evenly from yaw to yaw_end (if given) on the way.
        """
        start, end = np.asarray(start, float), np.asarray(end, float)
        n = max(1, int(math.ceil(np.linalg.norm(end - start) / spacing)))
        yaw_end = yaw if yaw_end is None else yaw_end
        out, q = [], np.asarray(seed, float)
        for k in range(1, n + 1):
            rot = down_rotation(yaw + (yaw_end - yaw) * k / n)
            q, err = self.kin.ik(start + (end - start) * k / n, rot, q)
            if err > IK_POS_TOL:
                return None
            out.append(q)
        return out

    # -- control -------------------------------------------------------------------------
    def _command(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        p = self.sim.p
        p.setJointMotorControlArray(
            self.body, ARM, p.POSITION_CONTROL, targetPositions=q.tolist(),
            targetVelocities=_ZERO6 if qd is None else qd.tolist(),
            forces=JOINT_EFFORT, positionGains=_GAINS, velocityGains=_ONES6,
            physicsClientId=self.sim.cid)

    def _fingers(self, opening: float, force: float) -> None:
        p = self.sim.p
        for j in FINGERS:
            p.setJointMotorControl2(self.body, j, p.POSITION_CONTROL, targetPosition=opening, positionGain=0.8,
                                    force=force, maxVelocity=FINGER_SPEED,
                                    physicsClientId=self.sim.cid)

    def track(self, path: list[np.ndarray], speed: float = 1.0,
              stop: Callable[[], bool] | None = None, settle_tol: float = 2e-3,
              accel: float = 1.0) -> bool:
        """Follow joint waypoints with a trapezoidal time scaling at up to speed x the limits.

        stop() is polled every step; returns False if it fired (the arm then holds where it
        is), True at the goal. accel scales the joint acceleration limits.
        """
        q0 = self.q()
        pts = np.vstack([q0, *path])
        seg = np.max(np.abs(np.diff(pts, axis=0)) / _VMAX, axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        total = float(cum[-1])
        if total > 1e-9:
            # Joint j moves rate_j rad per unit of the path parameter, so its acceleration is
            # rate_j times the parameter's: bound that by each joint's own limit.
            ok = seg > 1e-12
            rate = np.max(np.abs(np.diff(pts, axis=0))[ok] / seg[ok, None], axis=0)
            acc = float(np.min(_AMAX * accel / np.maximum(rate, 1e-9)))
            s = _trapezoid(total, acc * speed, speed)
            n = len(s)
            targets = np.column_stack([np.interp(s, cum, pts[:, j]) for j in range(6)])
            vel = np.gradient(targets, DT, axis=0)
            for k in range(n):
                self._command(targets[k], vel[k])
                self.sim.step()
                if stop is not None and stop():
                    self._command(self.q())
                    return False
        goal = pts[-1]
        self._command(goal)
        for _ in range(40):  # let the servo catch up with the last target
            if np.max(np.abs(self.q() - goal)) < settle_tol:
                break
            self.sim.step()
            if stop is not None and stop():
                self._command(self.q())
                return False
        return True

    def grip(self, opening: float, max_steps: int = 30) -> None:
        """Drive the fingers to an opening (0 closes with the grip force); wait until they stop."""
        target = min(opening, GRIPPER.max_opening)
        self._fingers(target, GRIP_FORCE)
        last = self.opening()
        for k in range(max_steps):
            self.sim.step()
            now = self.opening()
            # Done at the target, or when blocked (closing on an object) and still.
            if abs(now - target) < 1e-3 or (k > 2 and abs(now - last) < 2e-5):
                break
            last = now

    def touching(self, body: int) -> tuple[bool, bool]:
        """Whether the left and right finger pads touch the body."""
        p, cid = self.sim.p, self.sim.cid
        return tuple(  # type: ignore[return-value]
            len(p.getContactPoints(self.body, body, link, -1, physicsClientId=cid)) > 0
            for link in FINGERS
        )
