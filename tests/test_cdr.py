"""The state readers against rclpy's own serialization: every field they return, for messages of every
alignment, and a clear CdrError (never another exception) for bytes that are not the message."""
from __future__ import annotations

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from bow_cloth_control import cdr


def _joint_state(rng, n_names: int, n_pos: int, n_vel: int, frame: str) -> JointState:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = int(rng.integers(0, 2**31)), int(rng.integers(0, 10**9))
    m.header.frame_id = frame
    m.name = ["j" * int(rng.integers(1, 9)) + str(i) for i in range(n_names)]
    m.position = rng.normal(size=n_pos).tolist()
    m.velocity = rng.normal(size=n_vel).tolist()
    m.effort = rng.normal(size=int(rng.integers(0, 3))).tolist()
    return m


@pytest.mark.parametrize("seed", range(20))
def test_joint_state_matches_rclpy(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(0, 16))
    m = _joint_state(rng, n, n if seed % 3 else int(rng.integers(0, 4)), n if seed % 4 else 0,
                     "f" * int(rng.integers(0, 7)))
    view = cdr.joint_state(serialize_message(m))
    assert view.stamp == pytest.approx(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, abs=1e-9)
    assert view.name == tuple(m.name)
    np.testing.assert_array_equal(view.position, np.array(m.position, dtype=float))
    np.testing.assert_array_equal(view.velocity, np.array(m.velocity, dtype=float))


@pytest.mark.parametrize("seed", range(10))
def test_odometry_pose_matches_rclpy(seed):
    rng = np.random.default_rng(100 + seed)
    m = Odometry()
    m.header.stamp.sec, m.header.stamp.nanosec = int(rng.integers(0, 2**31)), int(rng.integers(0, 10**9))
    m.header.frame_id, m.child_frame_id = "o" * int(rng.integers(0, 9)), "b" * int(rng.integers(0, 12))
    p, q = m.pose.pose.position, m.pose.pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = rng.normal(size=7).tolist()
    m.twist.twist.linear.x = 9.0
    view = cdr.odometry_pose(serialize_message(m))
    assert view.stamp == pytest.approx(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, abs=1e-9)
    assert view.position == (p.x, p.y, p.z)
    assert view.orientation == (q.x, q.y, q.z, q.w)


def test_non_finite_values_come_through_for_the_caller_to_reject():
    m = JointState(name=["a", "b"], position=[float("nan"), 1.0], velocity=[float("inf"), 0.0])
    view = cdr.joint_state(serialize_message(m))
    assert np.isnan(view.position[0]) and np.isinf(view.velocity[0])


def test_truncated_or_foreign_bytes_raise_cdr_error():
    rng = np.random.default_rng(7)
    m = _joint_state(rng, 15, 15, 15, "base")
    m.effort = []
    data = serialize_message(m)
    odom = serialize_message(Odometry())
    parsed = []
    for cut in range(len(data) + 1):
        try:
            cdr.joint_state(data[:cut])
            parsed.append(cut)
        except cdr.CdrError:
            pass  # anything else fails the test
    # only the (unread) effort sequence's count and the trailing padding may be missing
    assert parsed and min(parsed) >= len(data) - 8
    for cut in range(4 + 8 + 4 + 1 + 4 + 1 + 7 * 8 - 1):  # header, two strings, the pose: one byte short
        with pytest.raises(cdr.CdrError):
            cdr.odometry_pose(odom[:cut])
    for foreign in (b"", b"\x01\x02", b"\x00\x01\x00\x00" + b"\xff" * 40, bytes(rng.integers(0, 256, 300,
                                                                                           dtype=np.uint8))):
        with pytest.raises(cdr.CdrError):
            cdr.joint_state(foreign)


def test_repeated_names_are_read_again_when_they_or_their_offset_change():
    """The reader reuses the last names while their bytes repeat at the same offset: a change of a name, of
    their number or of the frame_id before them (which moves them) must be read afresh."""
    rng = np.random.default_rng(3)
    base = ["left_s0", "left_s1", "head_pan"]
    cases = [(base, ""), (base, ""), (base, "odom"), (base, "odom"), (["left_s0", "left_s1", "head_pam"], "odom"),
             (base[:2], "odom"), (base + ["x"], "odom"), (base, ""), (base, "abcd"), (base, "abcdefgh")]
    for names, frame in cases:
        m = JointState(name=names, position=rng.normal(size=len(names)).tolist())
        m.header.frame_id = frame
        view = cdr.joint_state(serialize_message(m))
        assert view.name == tuple(names)
        np.testing.assert_array_equal(view.position, np.array(m.position))
