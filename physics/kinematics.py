"""UR10 forward and inverse kinematics in numpy (DH chain plus the gripper's TCP offset)."""

from __future__ import annotations

import math

import numpy as np

from llmscaffold.physics.urdf import DH_A, DH_ALPHA, DH_D, GRIPPER, JOINT_LIMIT

# Where the IK must land: the contract is below 1 mm; we iterate far past it.
IK_POS_TOL = 1e-4
IK_ROT_TOL = 1e-3
# Shoulder, wrist and elbow signs of the closed-form solution: elbow up, tool down.
BRANCH = (1, -1, 1)


_D, _A = np.array(DH_D), np.array(DH_A)
_CA, _SA = np.cos(DH_ALPHA), np.sin(DH_ALPHA)


def _dh_all(q: np.ndarray) -> np.ndarray:
    """The six DH transforms (6x4x4) for joint angles q, built in one go."""
    ct, st = np.cos(q), np.sin(q)
    t = np.zeros((6, 4, 4))
    t[:, 0, 0], t[:, 0, 1], t[:, 0, 2], t[:, 0, 3] = ct, -st * _CA, st * _SA, _A * ct
    t[:, 1, 0], t[:, 1, 1], t[:, 1, 2], t[:, 1, 3] = st, ct * _CA, -ct * _SA, _A * st
    t[:, 2, 1], t[:, 2, 2], t[:, 2, 3] = _SA, _CA, _D
    t[:, 3, 3] = 1.0
    return t


def down_rotation(yaw: float) -> np.ndarray:
    """Tool orientation pointing straight down, closing axis (tool y) turned by yaw."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])


class UR10Kinematics:
    """FK and damped-least-squares IK of the TCP, with the robot base at a world pose."""

    def __init__(self, base_position: tuple[float, float, float], tcp: float = GRIPPER.tcp):
        self.base = np.eye(4)
        self.base[:3, 3] = base_position
        self.tool = np.eye(4)
        self.tool[2, 3] = tcp

    def frames(self, q: np.ndarray) -> list[np.ndarray]:
        """World transforms of DH frames 0..6 (0 = base), then the TCP."""
        out = [self.base]
        t = self.base
        for m in _dh_all(np.asarray(q, dtype=float)):
            t = t @ m
            out.append(t)
        out.append(t @ self.tool)
        return out

    def fk(self, q: np.ndarray) -> np.ndarray:
        """World 4x4 transform of the TCP."""
        return self.frames(q)[-1]

    def jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Geometric Jacobian (6x6, linear over angular rows) and the TCP transform."""
        fr = self.frames(q)
        tcp = fr[-1]
        z = np.array([f[:3, 2] for f in fr[:6]])
        d = tcp[:3, 3] - np.array([f[:3, 3] for f in fr[:6]])
        jac = np.empty((6, 6))
        # z x d, written out: np.cross costs more than the whole rest of an iteration.
        jac[0] = z[:, 1] * d[:, 2] - z[:, 2] * d[:, 1]
        jac[1] = z[:, 2] * d[:, 0] - z[:, 0] * d[:, 2]
        jac[2] = z[:, 0] * d[:, 1] - z[:, 1] * d[:, 0]
        jac[3:] = z.T
        return jac, tcp

    def ik(self, position: np.ndarray, rotation: np.ndarray, seed: np.ndarray,
           max_iter: int = 50) -> tuple[np.ndarray, float]:
        """Joint angles reaching the TCP pose nearest the seed; returns (q, position error).

        The closed-form solution on the elbow-up, wrist-down branch gives the start; damped
        least squares then iterates until the error is far below IK_POS_TOL (it rarely has
        to). An unreachable pose returns an infinite error.
        """
        target = np.eye(4)
        target[:3, :3], target[:3, 3] = rotation, position
        t06 = _inv(self.base) @ target @ _inv(self.tool)
        q0 = analytic_ik(t06, BRANCH)
        if q0 is None:
            return np.asarray(seed, float), float("inf")
        q = wrap_near(q0, np.asarray(seed, float))
        pos = np.asarray(position, dtype=float)
        for _ in range(max_iter):
            t = self.fk(q)
            dp = pos - t[:3, 3]
            dr = _rot_error(rotation, t[:3, :3])
            err_p, err_r = float(np.linalg.norm(dp)), float(np.linalg.norm(dr))
            if err_p < IK_POS_TOL * 0.1 and err_r < IK_ROT_TOL * 0.1:
                return q, err_p
            jac, _ = self.jacobian(q)
            e = np.concatenate([dp, dr])
            dq = jac.T @ np.linalg.solve(jac @ jac.T + 1e-6 * np.eye(6), e)
            q = np.clip(q + dq, -JOINT_LIMIT, JOINT_LIMIT)
        return q, float("inf")


def _rot_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Rotation vector taking current to target, in the world frame."""
    r = target @ current.T
    cos = max(-1.0, min(1.0, (np.trace(r) - 1.0) / 2.0))
    angle = math.acos(cos)
    v = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if angle < 1e-9:
        return 0.5 * v
    s = math.sin(angle)
    if s < 1e-6:  # near 180 degrees: take the axis from the symmetric part
        axis = np.sqrt(np.maximum((np.diag(r) + 1.0) / 2.0, 0.0))
        return axis * angle
    return v * (angle / (2.0 * s))


def _inv(t: np.ndarray) -> np.ndarray:
    r = t[:3, :3].T
    out = np.eye(4)
    out[:3, :3] = r
    out[:3, 3] = -r @ t[:3, 3]
    return out


def _one_dh(i: int, theta: float) -> np.ndarray:
    ct, st = math.cos(theta), math.sin(theta)
    return np.array([[ct, -st * _CA[i], st * _SA[i], _A[i] * ct],
                     [st, ct * _CA[i], -ct * _SA[i], _A[i] * st],
                     [0.0, _SA[i], _CA[i], _D[i]],
                     [0.0, 0.0, 0.0, 1.0]])


def analytic_ik(t06: np.ndarray, branch: tuple[int, int, int]) -> np.ndarray | None:
    """Closed-form UR joint angles for flange pose t06 (in the base frame) on one branch.

    branch = (shoulder, wrist, elbow) signs, each +1 or -1; None if out of reach. The
    classic geometric solution for the UR's parallel shoulder/elbow/wrist-1 axes.
    """
    d4, d6 = DH_D[3], DH_D[5]
    a2, a3 = DH_A[1], DH_A[2]
    s_sh, s_wr, s_el = branch
    p05 = t06 @ np.array([0.0, 0.0, -d6, 1.0])
    r = math.hypot(p05[0], p05[1])
    if r < abs(d4) + 1e-9:
        return None
    th1 = math.atan2(p05[1], p05[0]) + s_sh * math.acos(d4 / r) + math.pi / 2
    s1, c1 = math.sin(th1), math.cos(th1)
    c5 = (t06[0, 3] * s1 - t06[1, 3] * c1 - d4) / d6
    if abs(c5) > 1.0:
        return None
    th5 = s_wr * math.acos(c5)
    s5 = math.sin(th5)
    if abs(s5) < 1e-9:  # wrist singularity: any wrist-3 angle works; keep it at zero
        th6 = 0.0
    else:
        t60 = _inv(t06)
        th6 = math.atan2((-t60[1, 0] * s1 + t60[1, 1] * c1) / s5,
                         (t60[0, 0] * s1 - t60[0, 1] * c1) / s5)
    t01, t45, t56 = _one_dh(0, th1), _one_dh(4, th5), _one_dh(5, th6)
    t14 = _inv(t01) @ t06 @ _inv(t45 @ t56)
    # Joints 2 and 3 form a planar two-link arm in the x-y plane of frame 1.
    px, py = t14[0, 3], t14[1, 3]
    c3 = (px * px + py * py - a2 * a2 - a3 * a3) / (2 * a2 * a3)
    if abs(c3) > 1.0:
        return None
    th3 = s_el * math.acos(c3)
    th2 = math.atan2(py, px) - math.atan2(a3 * math.sin(th3), a2 + a3 * math.cos(th3))
    t13 = _one_dh(1, th2) @ _one_dh(2, th3)
    t34 = _inv(t13) @ t14
    th4 = math.atan2(t34[1, 0], t34[0, 0])
    return np.array([th1, th2, th3, th4, th5, th6])


def wrap_near(q: np.ndarray, seed: np.ndarray) -> np.ndarray:
    """Each angle shifted by whole turns to lie nearest the seed (within the joint limits)."""
    out = q + 2 * math.pi * np.round((seed - q) / (2 * math.pi))
    out = np.where(out > JOINT_LIMIT, out - 2 * math.pi, out)
    return np.where(out < -JOINT_LIMIT, out + 2 * math.pi, out)
