"""The arms bridge against stand-ins of the lab's Baxter hosts: what the host is told, read from the host itself."""
from __future__ import annotations

import math
import socket
import time

import numpy as np
import pytest
from conftest import spin_until
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from robot_standins import StandIn, host_view, velocities
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_robot_bridge.arms_node import ArmsBridge


@pytest.fixture
def hosts():
    arms, head = StandIn("arms"), StandIn("peripherals")
    try:
        yield arms, head
    finally:
        arms.close()
        head.close()


class Graph:
    """The bridge, a controller's command publishers and what the bridge publishes, on one executor."""

    def __init__(self, ctx, arms_url: str, head_url: str, **params):
        overrides = [("baxter_url", arms_url), ("peripherals_url", head_url), ("reconnect_min", 0.1),
                     ("reconnect_max", 0.2), *params.items()]
        self.node = ArmsBridge(context=ctx, parameter_overrides=[Parameter("use_sim_time", value=False)]
                               + [Parameter(k, value=v) for k, v in overrides])
        self.probe = Node("probe", context=ctx)
        self.states: list[JointState] = []
        self.diag: list = []
        self.probe.create_subscription(JointState, bow.JOINT_STATES.relative, self.states.append,
                                       ros_io.qos(bow.JOINT_STATES))
        self.probe.create_subscription(DiagnosticArray, bow.DIAGNOSTICS.relative,
                                       lambda m: self.diag.extend(s for s in m.status
                                                                  if s.name.endswith("arms bridge")),
                                       ros_io.qos(bow.DIAGNOSTICS))
        self.arm_pub = self.probe.create_publisher(Float64MultiArray, bow.ARM_VELOCITY_COMMAND.relative,
                                                   ros_io.qos(bow.ARM_VELOCITY_COMMAND))
        self.head_pub = self.probe.create_publisher(Float64MultiArray, bow.HEAD_PAN_COMMAND.relative,
                                                    ros_io.qos(bow.HEAD_PAN_COMMAND))
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)

    def spin_until(self, predicate, timeout: float) -> bool:
        return spin_until(self.executor, predicate, timeout)

    def command(self, u, for_s: float, rate: float = 50.0) -> None:
        """Publish ``u`` (14 values) at ``rate`` for ``for_s`` seconds of wall time, spinning meanwhile."""
        end = time.monotonic() + for_s
        while time.monotonic() < end:
            self.arm_pub.publish(Float64MultiArray(data=[float(x) for x in u]))
            spin_until(self.executor, lambda: False, 1.0 / rate)

    def values(self) -> dict:
        return {kv.key: kv.value for kv in self.diag[-1].values} if self.diag else {}

    def level(self) -> int | None:
        if not self.diag:
            return None
        level = self.diag[-1].level
        return level[0] if isinstance(level, bytes) else int(level)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.probe.destroy_node()


@pytest.fixture
def graph(ros_context, hosts):
    g = Graph(ros_context, hosts[0].url, hosts[1].url, diagnostics_period=0.1)
    # connected (the host's joints come through) before a test commands: on a loaded machine the first connect
    # took longer than a test's first 0.4-s command
    assert g.spin_until(lambda: len(g.states) > 0, 10.0), "the bridge never published the host's joints"
    yield g
    g.close()


def _u(joint: int, value: float) -> np.ndarray:
    u = np.zeros(bow.N_ARM_JOINTS)
    u[joint] = value
    return u


def test_a_commanded_joint_moves_on_the_host_and_in_joint_states(graph, hosts):
    host = host_view(hosts[0])
    assert graph.spin_until(lambda: len(graph.states) > 20, 5.0)
    s = graph.states[-1]
    assert tuple(s.name) == bow.JOINT_STATE_NAMES
    q0 = np.asarray(host.joint_positions)
    np.testing.assert_allclose(s.position[:14], q0, atol=1e-9)  # nothing moves while nothing is commanded
    graph.command(_u(3, 0.3), 1.0)  # left_e1 at 0.3 rad/s for 1 s
    q1 = np.asarray(host.joint_positions)
    assert q1[3] - q0[3] == pytest.approx(0.3, abs=0.05)  # the host integrated it (its 100 Hz loop)
    np.testing.assert_allclose(np.delete(q1, 3), np.delete(q0, 3), atol=1e-12)
    # /joint_states shows the host's joints: the newest within one tick of motion (0.3 rad/s x 10 ms)
    assert graph.spin_until(lambda: abs(graph.states[-1].position[3] - np.asarray(host.joint_positions)[3]) < 0.004,
                            1.0)
    stamp = ros_io.time_from_msg(graph.states[-1].header.stamp)
    assert abs(stamp - time.time()) < 0.1  # wall-clock stamps


def test_the_arms_get_zero_once_the_commands_stop(graph, hosts):
    host = host_view(hosts[0])
    graph.command(_u(0, 0.2), 0.5)
    assert velocities(host)[0] == pytest.approx(0.2)
    t_last = time.monotonic()
    assert graph.spin_until(lambda: velocities(host)[0] == 0.0, 1.0)
    stopped_after = time.monotonic() - t_last
    # after command_timeout (0.2 s; the gate's own test pins the timing): not at once, and not left running
    assert 0.1 < stopped_after < 1.0
    assert graph.spin_until(lambda: graph.values().get("arm_timeouts") == "1", 1.0)


@pytest.mark.parametrize("bad", [[math.nan] + [0.0] * 13, [0.1] * 13, [0.1] * 15, [2.0] + [0.0] * 13],
                         ids=["nan", "13_values", "15_values", "above_the_limit"])
def test_a_bad_command_is_never_forwarded_and_zeroes_the_arms(graph, hosts, bad):
    host = host_view(hosts[0])
    graph.command(_u(1, 0.25), 0.4)
    assert velocities(host)[1] == pytest.approx(0.25)
    graph.arm_pub.publish(Float64MultiArray(data=[float(x) for x in bad]))
    t_bad = time.monotonic()
    # the good command would stay in force 0.2 s more: a rejection ends it at once (a tick and a call)
    assert graph.spin_until(lambda: np.all(velocities(host) == 0.0), 1.0)
    assert time.monotonic() - t_bad < 0.15
    graph.command(bad, 0.3)
    # every one counted (~15 sent; the diagnostics' count may trail the last few)
    assert graph.spin_until(lambda: int(graph.values().get("arm_rejected", "0")) >= 10, 1.0)
    assert graph.values()["last_rejection"]


def test_the_head_turns_to_its_target_within_the_urdf_limits(graph, hosts):
    assert graph.spin_until(lambda: len(graph.states) > 5, 5.0)
    graph.head_pub.publish(Float64MultiArray(data=[0.4]))
    assert graph.spin_until(lambda: abs(graph.states[-1].position[14] - 0.4) < 1e-3, 2.0)
    graph.head_pub.publish(Float64MultiArray(data=[2.0]))  # beyond the URDF's 1.3963
    graph.head_pub.publish(Float64MultiArray(data=[math.nan]))
    assert graph.spin_until(lambda: graph.values().get("head_rejected") == "2", 1.0)
    assert abs(graph.states[-1].position[14] - 0.4) < 1e-3


def test_the_bridge_recovers_when_the_host_is_restarted(graph, hosts):
    host = host_view(hosts[0])
    assert graph.spin_until(lambda: len(graph.states) > 5, 5.0)
    hosts[0].say("down")
    n = len(graph.states)
    graph.diag.clear()  # what the bridge says from now on
    assert graph.spin_until(lambda: graph.level() == DiagnosticStatus.ERROR[0], 2.0)
    message = graph.diag[-1].message
    assert hosts[0].url in message
    graph.command(_u(2, 0.3), 0.5)  # while the host is down: never sent, not even once it is back
    assert len(graph.states) <= n + 1  # nothing published as current
    hosts[0].say("up")
    host = host_view(hosts[0])
    assert graph.spin_until(lambda: len(graph.states) > n + 10, 3.0)
    assert np.all(velocities(host) == 0.0)
    graph.command(_u(2, 0.3), 0.5)
    assert velocities(host)[2] == pytest.approx(0.3)
    assert graph.spin_until(lambda: int(graph.values().get("connects", "0")) >= 3, 1.0)  # arms twice, head once


def test_an_unreachable_host_is_named_and_nothing_is_published(ros_context, hosts):
    with socket.socket() as s:  # a port nobody serves
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    dead = f"tcp://localhost:{port}/BaxterJointServer/Baxter"
    g = Graph(ros_context, dead, hosts[1].url, diagnostics_period=0.1)
    try:
        # the URL is named once the first attempt has failed (on a loaded machine that can take a few periods)
        assert g.spin_until(lambda: bool(g.diag) and dead in g.diag[-1].message, 5.0), g.diag[-1:]
        assert g.level() == DiagnosticStatus.ERROR[0]
        assert not g.states
        # it keeps trying (every 0.1-0.2 s here)
        assert g.spin_until(lambda: int(g.values().get("connect_failures", "0")) >= 3, 3.0)
    finally:
        g.close()


def test_shut_down_zeroes_the_arms_and_holds_them(ros_context, hosts):
    host = host_view(hosts[0])
    g = Graph(ros_context, hosts[0].url, hosts[1].url)
    g.command(_u(5, 0.5), 0.5)
    assert velocities(host)[5] == pytest.approx(0.5)
    g.close()  # while the command is still fresh
    # the host's own loop (100 Hz, at nice 10) shows the new command at its next tick; without the zero it would
    # go on re-sending 0.5 rad/s
    deadline = time.monotonic() + 0.5
    while not np.all(velocities(host) == 0.0) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert np.all(velocities(host) == 0.0), velocities(host)
    q = np.asarray(host.joint_positions)
    time.sleep(0.3)
    np.testing.assert_allclose(np.asarray(host.joint_positions), q, atol=1e-9)  # position mode, holding
