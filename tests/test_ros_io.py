"""Message <-> array conversions: round trips and rejections."""
import math

import numpy as np
import pytest
from geometry_msgs.msg import Twist
from sensor_msgs.msg import JointState

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.ros_io import RejectedInput

RNG = np.random.default_rng(0)


@pytest.mark.parametrize("encoding,shape,dtype", [
    ("rgb8", (5, 7, 3), np.uint8), ("bgr8", (4, 3, 3), np.uint8), ("mono8", (3, 9), np.uint8),
    ("32FC1", (6, 4), np.float32), ("16UC1", (2, 5), np.uint16)])
def test_image_round_trip(encoding, shape, dtype):
    a = (RNG.random(shape) * 200).astype(dtype)
    msg = ros_io.image_msg(a, encoding, ros_io.time_msg(1.5), "cam")
    assert msg.step == shape[1] * (shape[2] if len(shape) == 3 else 1) * np.dtype(dtype).itemsize
    np.testing.assert_array_equal(ros_io.image_from_msg(msg), a)
    assert msg.header.frame_id == "cam" and ros_io.time_from_msg(msg.header.stamp) == 1.5


def test_image_with_row_padding():
    a = RNG.integers(0, 255, (4, 5, 3), dtype=np.uint8)
    msg = ros_io.image_msg(a, "rgb8", ros_io.time_msg(0), "cam")
    padded = np.zeros((4, 16), np.uint8)
    padded[:, :15] = a.reshape(4, 15)
    msg.step, msg.data = 16, padded.tobytes()
    np.testing.assert_array_equal(ros_io.image_from_msg(msg), a)


def test_image_rejections():
    msg = ros_io.image_msg(np.zeros((4, 4), np.float32), "32FC1", ros_io.time_msg(0), "cam")
    with pytest.raises(RejectedInput, match="encoding 'yuv422' not accepted"):
        msg.encoding = "yuv422"
        ros_io.image_from_msg(msg)
    msg.encoding = "32FC1"
    with pytest.raises(RejectedInput, match="not accepted"):
        ros_io.image_from_msg(msg, accept=("16UC1",))
    msg.data = msg.data[:-1]
    with pytest.raises(RejectedInput, match="bytes"):
        ros_io.image_from_msg(msg)


def test_camera_info_round_trip():
    K = np.array([[300.0, 0, 159.5], [0, 310.0, 119.5], [0, 0, 1]])
    msg = ros_io.camera_info_msg(K, 320, 240, ros_io.time_msg(2.0), "cam")
    np.testing.assert_array_equal(ros_io.intrinsics_from_msg(msg), K)
    assert msg.p[0] == 300.0 and msg.p[3] == 0.0 and (msg.width, msg.height) == (320, 240)
    msg.k[0] = 0.0
    with pytest.raises(RejectedInput):
        ros_io.intrinsics_from_msg(msg)


def test_time_msg_round_trip():
    for t in (0.0, 1e-9, 12.345678901, 86400.5):
        assert abs(ros_io.time_from_msg(ros_io.time_msg(t)) - t) < 1e-9


def test_velocity_array_rejections():
    np.testing.assert_array_equal(ros_io.velocity_array_from_msg([0.5] * 14, 14), np.full(14, 0.5))
    with pytest.raises(RejectedInput, match="expected 14 values, got 13"):
        ros_io.velocity_array_from_msg([0.0] * 13, 14)
    with pytest.raises(RejectedInput, match="NaN"):
        ros_io.velocity_array_from_msg([0.0] * 13 + [math.nan], 14)


def test_named_velocities():
    msg = JointState(name=["right_w2", "left_s0"], velocity=[0.3, -0.2])
    u = ros_io.named_velocities_from_msg(msg, bow.ARM_JOINTS)
    assert u[bow.ARM_JOINTS.index("right_w2")] == 0.3 and u[0] == -0.2 and np.count_nonzero(u) == 2
    for bad, reason in [(JointState(name=["left_s9"], velocity=[0.1]), "unknown joint names"),
                        (JointState(name=["left_s0"], velocity=[]), "velocities"),
                        (JointState(name=["left_s0", "left_s0"], velocity=[0.1, 0.1]), "duplicate"),
                        (JointState(name=["left_s0"], velocity=[math.inf]), "inf")]:
        with pytest.raises(RejectedInput, match=reason):
            ros_io.named_velocities_from_msg(bad, bow.ARM_JOINTS)


def test_joint_positions_from_msg_any_order():
    names = list(reversed(bow.JOINT_STATE_NAMES))
    msg = JointState(name=names, position=[float(i) for i in range(len(names))], velocity=[0.0] * len(names))
    q, _ = ros_io.joint_positions_from_msg(msg, bow.ARM_JOINTS)
    assert q[0] == names.index("left_s0")
    with pytest.raises(RejectedInput, match="lacks"):
        ros_io.joint_positions_from_msg(JointState(name=["left_s0"], position=[0.0]), bow.ARM_JOINTS)


def test_base_twist():
    t = Twist()
    t.linear.x, t.angular.z = 0.3, -0.1
    assert ros_io.base_velocity_from_twist(t) == (0.3, -0.1)
    t.linear.y = 0.2
    with pytest.raises(RejectedInput, match="only linear.x and angular.z"):
        ros_io.base_velocity_from_twist(t)
    t.linear.y, t.angular.z = 0.0, math.nan
    with pytest.raises(RejectedInput, match="NaN"):
        ros_io.base_velocity_from_twist(t)
