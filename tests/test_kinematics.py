"""Kinematics from the URDF: Jacobians against finite differences, FK against pybullet and rox."""
import math

import general_robotics_toolbox as rox
import numpy as np
import pybullet
import pytest

from bow_cloth_control import reference
from bow_cloth_control.kinematics import BowKinematics
from bow_cloth_control.resources import urdf_path
from bow_sim_bridge.unicycle import Pose2D, integrate

KIN = BowKinematics()
RNG = np.random.default_rng(7)


def _states(n):
    for _ in range(n):
        yield RNG.uniform(KIN.lower, KIN.upper), (RNG.uniform(-2, 2), RNG.uniform(-2, 2), RNG.uniform(-np.pi, np.pi))


def _rotvec(R):
    angle = math.acos(np.clip((np.trace(R) - 1) / 2, -1, 1))
    if angle < 1e-12:
        return np.zeros(3)
    return angle / (2 * math.sin(angle)) * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])


def test_arm_chains_match_rox():
    for q, _ in _states(20):
        for chain, qq in ((KIN.left, q[:7]), (KIN.right, q[7:])):
            R, p, J = reference.fk_jacobian(chain, qq)
            T = rox.fwdkin(chain.robot, qq)
            np.testing.assert_allclose(R, T.R, atol=1e-12)
            np.testing.assert_allclose(p, T.p, atol=1e-12)
            np.testing.assert_allclose(J, rox.robotjacobian(chain.robot, qq), atol=1e-12)


def test_jacobians_against_finite_differences():
    """Every column of J (16: 14 joints and the unicycle's v, omega) against the pose change of a small
    step of that input, the base integrated with the unicycle model (eq. 2)."""
    h = 1e-7
    for q, base in _states(30):
        now = KIN.grippers(q, base)
        for i in range(16):
            q2, b2 = q.copy(), Pose2D(*base)
            if i < 14:
                q2[i] += h
            else:
                b2 = integrate(b2, h if i == 14 else 0.0, h if i == 15 else 0.0, 1.0)
            later = KIN.grippers(q2, (b2.x, b2.y, b2.theta))
            for (R0, p0, J), (R1, p1, _) in zip(now, later):
                np.testing.assert_allclose(_rotvec(R1 @ R0.T) / h, J[:3, i], atol=1e-6)
                np.testing.assert_allclose((p1 - p0) / h, J[3:, i], atol=1e-6)


def test_forward_kinematics_against_pybullet():
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(urdf_path()), useFixedBase=True, physicsClientId=client)
        joints, links = {}, {}
        for j in range(pybullet.getNumJoints(body, physicsClientId=client)):
            info = pybullet.getJointInfo(body, j, physicsClientId=client)
            joints[info[1].decode()], links[info[12].decode()] = j, j
        from bow_cloth_control.interface import ARM_JOINTS
        for q, (x, y, th) in _states(30):
            pybullet.resetBasePositionAndOrientation(body, [x, y, 0], pybullet.getQuaternionFromEuler([0, 0, th]),
                                                     physicsClientId=client)
            for name, v in zip(ARM_JOINTS, q):
                pybullet.resetJointState(body, joints[name], v, physicsClientId=client)
            for (R, p, _), link in zip(KIN.grippers(q, (x, y, th)), ("left_gripper", "right_gripper")):
                s = pybullet.getLinkState(body, links[link], computeForwardKinematics=True, physicsClientId=client)
                np.testing.assert_allclose(p, s[4], atol=1e-6)  # pybullet works in float32
                R_pb = np.array(pybullet.getMatrixFromQuaternion(s[5])).reshape(3, 3)
                np.testing.assert_allclose(R, R_pb, atol=1e-6)
    finally:
        pybullet.disconnect(client)


def test_base_columns_are_the_unicycle():
    q, _ = next(_states(1))
    (_, p, J), _ = KIN.grippers(q, (0.0, 0.0, 0.5))
    np.testing.assert_allclose(J[3:, 14], [math.cos(0.5), math.sin(0.5), 0.0])
    np.testing.assert_allclose(J[:3, 15], [0.0, 0.0, 1.0])
    assert J[3:, 15] @ (p - [0, 0, p[2]]) == pytest.approx(0.0, abs=1e-12)  # turning moves it tangentially


def test_camera_origin_matches_the_urdf_chain():
    from bow_cloth_control.kinematics import HeadCamera

    cam = HeadCamera()
    for pan in np.linspace(*cam.limits, 13):
        np.testing.assert_allclose(cam.origin(pan), cam.T_base_camera(pan)[:3, 3], atol=1e-12)
