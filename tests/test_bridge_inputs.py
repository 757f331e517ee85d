"""The bridge nodes against hosts that misbehave: slow, malformed or frozen answers (fake clients in place of a
Robot Raconteur connection, recording every call the node makes)."""
from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64MultiArray

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.node_params import ParameterError
from bow_robot_bridge import robdef
from bow_robot_bridge.arms_node import ArmsBridge
from bow_robot_bridge.commanded_odom_node import CommandedOdom
from bow_robot_bridge.kinect_node import KinectBridge
from bow_robot_bridge.kinect_standin import KinectStandIn
from bow_robot_bridge.registration import nominal_calibration
from bow_robot_bridge.service_link import ensure_client_node, register_service_types


class FakeLink:
    """A connected :class:`~bow_robot_bridge.service_link.ServiceLink` to ``client``, which is any object."""

    def __init__(self, client):
        self.client_object, self.url, self.error, self.connects, self.failures = client, "fake://", "", 1, 0
        self.lost_errors = []

    connected = property(lambda self: True)
    current = property(lambda self: self.client_object)

    def client(self):
        return self.client_object

    def lost(self, err):
        self.lost_errors.append(err)

    def close(self):
        pass


def _with_hosts(node_class, by_what: dict):
    """``node_class`` whose links lead to the objects of ``by_what`` (link name -> object)."""
    return type(node_class.__name__, (node_class,),
                {"link_class": staticmethod(lambda url, defs, what, *a, **k: FakeLink(by_what[what]))})


class FakeArms:
    """The host's side as the bridge calls it; ``delay`` [s] per read, ``q`` what it answers."""

    def __init__(self, q=None, delay: float = 0.0):
        self.q = np.zeros(14) if q is None else np.asarray(q, dtype=float)
        self.delay = delay
        self.sent: list[tuple[str, np.ndarray]] = []

    @property
    def joint_positions(self):
        time.sleep(self.delay)
        return self.q

    @property
    def joint_velocities(self):
        return np.zeros(self.q.size)

    def setControlMode(self, mode):
        pass

    def setJointCommand(self, limb, command):
        self.sent.append((limb, np.asarray(command, dtype=float)))


class FakeHead:
    def getHeadPanAngle(self):
        return 0.0

    def panHead(self, angle):
        pass


def _arms_graph(ctx, fake: FakeArms, **params):
    bridge = _with_hosts(ArmsBridge, {"Baxter joint": fake, "Baxter peripherals": FakeHead()})
    node = bridge(context=ctx, parameter_overrides=[Parameter("use_sim_time", value=False),
                                                     *[Parameter(k, value=v) for k, v in params.items()]])
    probe = Node("probe", context=ctx)
    states = []
    probe.create_subscription(JointState, bow.JOINT_STATES.relative, states.append, ros_io.qos(bow.JOINT_STATES))
    pub = probe.create_publisher(Float64MultiArray, bow.ARM_VELOCITY_COMMAND.relative,
                                 ros_io.qos(bow.ARM_VELOCITY_COMMAND))
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(probe)
    return node, probe, ex, states, pub


def _drive(ex, pub, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        u = np.zeros(14)
        u[0] = 0.3
        pub.publish(Float64MultiArray(data=list(u)))
        spin_until(ex, lambda: False, 0.02)


@pytest.mark.parametrize("case", ["slow", "nan", "short"])
def test_a_bad_joint_state_is_not_published_and_the_arms_get_zero(ros_context, case):
    fake = {"slow": FakeArms(delay=0.12), "nan": FakeArms(q=[np.nan] + [0.0] * 13),
            "short": FakeArms(q=np.zeros(13))}[case]
    node, probe, ex, states, pub = _arms_graph(ros_context, fake)
    try:
        _drive(ex, pub, 1.0)
        assert not states  # never published as current
        assert len(fake.sent) > 4  # the bridge kept sending...
        assert all(np.all(c == 0.0) for _, c in fake.sent)  # ...zero: the controller's 0.3 rad/s never went out
        counted = node.counts["stale_states" if case == "slow" else "bad_states"]
        assert counted > 4
    finally:
        ex.shutdown()
        node.destroy_node()
        probe.destroy_node()


def test_with_a_good_host_the_same_command_goes_out(ros_context):
    # the control case of the test above: the same drive, a well-behaved host
    fake = FakeArms()
    node, probe, ex, states, pub = _arms_graph(ros_context, fake)
    try:
        _drive(ex, pub, 1.0)
        assert states
        assert any(limb == "left" and c[0] == 0.3 for limb, c in fake.sent)
    finally:
        ex.shutdown()
        node.destroy_node()
        probe.destroy_node()


class FrozenKinect(KinectStandIn):
    """Serves the same depth frame every time, as a host whose camera stopped."""

    def getCurrentDepthImage(self):
        if not hasattr(self, "_frozen"):
            self._frozen = super().getCurrentDepthImage()
        return self._frozen


class WrongSizeKinect(KinectStandIn):
    """Says its colour image is 1280 wide (it is 1920: the data does not match, nor does the calibration)."""

    def getCurrentColorImage(self):
        im = super().getCurrentColorImage()
        im.width = 1280
        return im


@pytest.mark.parametrize("host, counter", [(FrozenKinect, "repeated_frames"), (WrongSizeKinect, "bad_frames")])
def test_a_frozen_or_wrong_camera_publishes_nothing_as_current(ros_context, host, counter):
    import RobotRaconteur as RR  # noqa: F401 - the structures the fakes build need the service type registered

    ensure_client_node()
    register_service_types(robdef.KINECT2)
    node = _with_hosts(KinectBridge, {"Kinect": host()})(
        context=ros_context, parameter_overrides=[Parameter("use_sim_time", value=False)])
    assert node.calib.color.size == nominal_calibration().color.size
    probe = Node("probe", context=ros_context)
    images = []
    probe.create_subscription(Image, bow.DEPTH_IMAGE.relative, images.append, ros_io.qos(bow.DEPTH_IMAGE))
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    ex.add_node(probe)
    try:
        spin_until(ex, lambda: False, 1.5)
        assert len(images) <= (1 if host is FrozenKinect else 0)  # the frozen host's first frame was new
        assert node.counts[counter] >= 5
        assert node.last_problem
    finally:
        ex.shutdown()
        node.destroy_node()
        probe.destroy_node()


class FailingReadArms(FakeArms):
    """Answers the first ``n`` reads, then times out on reads (commands still go through, as when only the
    replies are lost)."""

    def __init__(self, n: int):
        super().__init__()
        self.n = n

    @property
    def joint_positions(self):
        self.n -= 1
        if self.n < 0:
            raise TimeoutError("request timed out")
        return self.q


def test_a_failed_read_sends_one_last_zero_through_the_same_connection(ros_context):
    fake = FailingReadArms(n=40)
    node, probe, ex, states, pub = _arms_graph(ros_context, fake)
    try:
        _drive(ex, pub, 1.0)
        moving = [i for i, (_, c) in enumerate(fake.sent) if c[0] == 0.3]
        assert moving  # the controller's command went out while the reads worked...
        after = fake.sent[moving[-1] + 1:]
        assert after and all(np.all(c == 0.0) for _, c in after)  # ...and only zero once they failed
        assert node.baxter.lost_errors  # the link was reported lost (and is remade)
    finally:
        ex.shutdown()
        node.destroy_node()
        probe.destroy_node()


@pytest.mark.parametrize("node_class", [ArmsBridge, KinectBridge, CommandedOdom])
def test_a_bridge_node_on_sim_time_is_refused(ros_context, node_class):
    with pytest.raises(ParameterError, match="use_sim_time must be false"):
        node_class(context=ros_context, parameter_overrides=[Parameter("use_sim_time", value=True)])
