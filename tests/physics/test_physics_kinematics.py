"""The generated UR10 matches its DH model; IK converges below 1 mm or reports unreachable."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from llmscaffold.physics.kinematics import IK_POS_TOL, UR10Kinematics, down_rotation
from llmscaffold.physics.robot import ARM, FINGERS, TCP_LINK, Robot
from llmscaffold.physics.scene import ROBOT_BASE
from llmscaffold.physics.urdf import JOINT_SPEED, LINK_MASSES, ur10_urdf, ur10_urdf_path


@pytest.fixture()
def client():
    cid = p.connect(p.DIRECT)
    yield cid
    p.disconnect(physicsClientId=cid)


def test_urdf_carries_published_masses_and_limits(client):
    body = p.loadURDF(ur10_urdf_path(), ROBOT_BASE, useFixedBase=True, physicsClientId=client)
    for j, mass, speed in zip(ARM, LINK_MASSES, JOINT_SPEED):
        assert p.getDynamicsInfo(body, j, physicsClientId=client)[0] == pytest.approx(mass)
        info = p.getJointInfo(body, j, physicsClientId=client)
        assert info[11] == pytest.approx(speed, rel=1e-4)  # max velocity
        assert info[8] == pytest.approx(-2 * math.pi, rel=1e-4)
    assert math.degrees(JOINT_SPEED[0]) == pytest.approx(120)
    assert math.degrees(JOINT_SPEED[5]) == pytest.approx(180)
    assert p.getJointInfo(body, FINGERS[0], physicsClientId=client)[2] == p.JOINT_PRISMATIC


def test_urdf_is_cached_by_content():
    assert ur10_urdf_path() == ur10_urdf_path()
    assert open(ur10_urdf_path()).read() == ur10_urdf()


def test_numpy_fk_matches_the_simulator(client):
    body = p.loadURDF(ur10_urdf_path(), ROBOT_BASE, useFixedBase=True, physicsClientId=client)
    kin = UR10Kinematics(ROBOT_BASE)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(-3, 3, 6)
        for j, v in zip(ARM, q):
            p.resetJointState(body, j, v, physicsClientId=client)
        link = p.getLinkState(body, TCP_LINK, computeForwardKinematics=True, physicsClientId=client)
        t = kin.fk(q)
        assert np.allclose(link[4], t[:3, 3], atol=1e-5)
        rot = np.array(p.getMatrixFromQuaternion(link[5])).reshape(3, 3)
        assert np.allclose(rot, t[:3, :3], atol=1e-5)


def test_ik_converges_below_a_millimetre_over_the_table():
    kin, home = Robot.kinematics(), Robot.home()
    rng = np.random.default_rng(1)
    for _ in range(40):
        target = np.array([rng.uniform(0.4, 1.1), rng.uniform(-0.6, 0.6), rng.uniform(0.42, 0.9)])
        rot = down_rotation(rng.uniform(-math.pi, math.pi))
        q, err = kin.ik(target, rot, home)
        assert err < IK_POS_TOL
        t = kin.fk(q)
        assert np.linalg.norm(t[:3, 3] - target) < 1e-3
        assert np.allclose(t[:3, :3], rot, atol=1e-3)
        # Elbow up: the elbow stays above the shoulder-wrist line, as at home.
        assert kin.frames(q)[3][2, 3] > target[2]


def test_ik_stays_near_the_seed_and_refuses_the_unreachable():
    kin, home = Robot.kinematics(), Robot.home()
    q1, _ = kin.ik(np.array([0.7, 0.1, 0.5]), down_rotation(0.0), home)
    q2, _ = kin.ik(np.array([0.71, 0.1, 0.5]), down_rotation(0.0), q1)
    assert np.max(np.abs(q2 - q1)) < 0.05  # neighbouring poses give neighbouring joints
    _, err = kin.ik(np.array([1.55, 0.9, 0.425]), down_rotation(0.0), home)
    assert err == math.inf
