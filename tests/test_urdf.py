"""config/bow.urdf against the published Baxter numbers (shared/reference/baxter_bow_facts.md).

Forward kinematics is pybullet's (independent of any code of ours): the URDF is loaded, joints are set,
link frames are read back and compared with the reference poses of the facts sheet (its Appendix A).
"""
import numpy as np
import pybullet
import pytest

from bow_cloth_control import interface as bow
from bow_cloth_control.resources import urdf_path

MIRROR = np.array([-1, 1, -1, 1, -1, 1, -1])  # q_right = MIRROR * q_left gives the y-mirrored pose
NEUTRAL = [0, -0.55, 0, 0.75, 0, 1.26, 0]
UNTUCK = [-0.08, -1.0, -1.19, 1.94, 0.67, 1.03, -0.50]
# left-arm positions in the torso (Baxter `base`) frame [m], baxter_bow_facts.md Appendix A
REFERENCE = {
    "neutral": (NEUTRAL, {"left_hand": (0.63393, 0.82893, 0.21935), "left_gripper": (0.64626, 0.84126, 0.06262)}),
    "untuck": (UNTUCK, {"left_hand": (0.57123, 0.18079, 0.27115), "left_gripper": (0.57971, 0.18329, 0.11370)}),
    "zero": ([0] * 7, {"left_hand": (0.79746, 0.99246, 0.32098), "left_gripper": (0.90897, 1.10398, 0.32098)}),
}
# published limits (R1): lower, upper [rad], velocity [rad/s]
LIMITS = {"s0": (-1.70167993878, 1.70167993878, 1.5), "s1": (-2.147, 1.047, 1.5),
          "e0": (-3.05417993878, 3.05417993878, 1.5), "e1": (-0.05, 2.618, 1.5),
          "w0": (-3.059, 3.059, 4.0), "w1": (-1.57079632679, 2.094, 4.0), "w2": (-3.059, 3.059, 4.0)}


@pytest.fixture(scope="module")
def robot():
    client = pybullet.connect(pybullet.DIRECT)
    body = pybullet.loadURDF(str(urdf_path()), useFixedBase=True, physicsClientId=client)
    joints, links = {}, {}
    for j in range(pybullet.getNumJoints(body, physicsClientId=client)):
        info = pybullet.getJointInfo(body, j, physicsClientId=client)
        joints[info[1].decode()] = (j, info)
        links[info[12].decode()] = j
    yield client, body, joints, links
    pybullet.disconnect(client)


def _set(robot, q_left, q_right):
    client, body, joints, _ = robot
    for name, v in zip(bow.ARM_JOINTS, list(q_left) + list(q_right)):
        pybullet.resetJointState(body, joints[name][0], v, physicsClientId=client)


def _pose(robot, link):
    client, body, _, links = robot
    if link == "base_link":  # the root
        p, q = pybullet.getBasePositionAndOrientation(body, physicsClientId=client)
        return np.array(p), np.array(pybullet.getMatrixFromQuaternion(q)).reshape(3, 3)
    s = pybullet.getLinkState(body, links[link], computeForwardKinematics=True, physicsClientId=client)
    return np.array(s[4]), np.array(pybullet.getMatrixFromQuaternion(s[5])).reshape(3, 3)


def _in_torso(robot, link):
    p_torso, R_torso = _pose(robot, "torso")
    p, R = _pose(robot, link)
    return R_torso.T @ (p - p_torso), R_torso.T @ R


def test_joints_and_limits(robot):
    _, _, joints, _ = robot
    movable = [n for n, (_, info) in joints.items() if info[2] != pybullet.JOINT_FIXED]
    assert sorted(movable) == sorted(bow.JOINT_STATE_NAMES)
    for side in ("left", "right"):
        for suffix, (lo, hi, vel) in LIMITS.items():
            info = joints[f"{side}_{suffix}"][1]
            assert (info[8], info[9], info[11]) == pytest.approx((lo, hi, vel), abs=1e-9)


@pytest.mark.parametrize("pose", sorted(REFERENCE))
def test_reference_poses_to_1mm(robot, pose):
    q, expected = REFERENCE[pose]
    _set(robot, q, MIRROR * q)
    for link, p_ref in expected.items():
        p_left = _in_torso(robot, link)[0]
        p_right = _in_torso(robot, link.replace("left", "right"))[0]
        np.testing.assert_allclose(p_left, p_ref, atol=1e-3)
        np.testing.assert_allclose(p_right, np.array(p_ref) * [1, -1, 1], atol=1e-3)


def test_mirror_symmetry(robot):
    rng = np.random.default_rng(1)
    lo = np.array([v[0] for v in LIMITS.values()])
    hi = np.array([v[1] for v in LIMITS.values()])
    for _ in range(50):
        q = rng.uniform(lo, hi)
        _set(robot, q, MIRROR * q)
        for link in ("hand", "gripper"):
            p_l = _in_torso(robot, f"left_{link}")[0]
            p_r = _in_torso(robot, f"right_{link}")[0]
            np.testing.assert_allclose(p_r, p_l * [1, -1, 1], atol=1e-6)  # pybullet is float32 inside


def test_gripper_offset_and_mount(robot):
    _set(robot, NEUTRAL, MIRROR * NEUTRAL)
    p_hand, R_hand = _pose(robot, "left_hand")
    p_tip, _ = _pose(robot, "left_gripper")
    np.testing.assert_allclose(R_hand.T @ (p_tip - p_hand), [0, 0, 0.1577], atol=1e-6)
    p_base, _ = _pose(robot, "base_link")
    p_torso, R_torso = _pose(robot, "torso")
    np.testing.assert_allclose(p_torso - p_base, [0.055, 0, 0.445], atol=1e-6)  # chair 0.145 + 0.30
    np.testing.assert_allclose(R_torso, np.eye(3), atol=1e-6)


def test_head_camera(robot):
    p, R = _in_torso(robot, bow.FRAME_CAMERA_OPTICAL)
    np.testing.assert_allclose(p, [0.18839, 0, 0.74968], atol=1e-5)
    z = R[:, 2]  # optical axis: forward, 10.30 deg down
    assert np.degrees(np.arcsin(-z[2])) == pytest.approx(10.30, abs=0.01) and z[0] > 0.98
    np.testing.assert_allclose(R[:, 0], [0, -1, 0], atol=1e-6)  # image x to the robot's right
    assert R[2, 1] < -0.98  # image y points down
