"""The fake BOW node in-process: it obeys commands as the unicycle model and the URDF say, holds joint
limits, stops on a command timeout and never moves on rejected input."""
from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest
from conftest import spin_until
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseArray, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from scipy.integrate import solve_ivp
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64MultiArray, Header

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.executor import LeanExecutor
from bow_sim_bridge.fake_bow_node import FakeBow
from bow_sim_bridge.unicycle import Pose2D

DT = 1.0 / 240.0


class Probe(Node):
    """Records what the fake BOW publishes and sends it commands."""

    def __init__(self, context, cmd_vel_type=TwistStamped):
        super().__init__("probe", context=context)
        self.odom, self.joints, self.diag, self.images, self.infos = [], [], [], {}, {}
        def sub(t, cb):
            return self.create_subscription(ros_io.msg_class(t), t.name, cb, ros_io.qos(t))
        sub(bow.ODOM, self.odom.append)
        sub(bow.JOINT_STATES, self.joints.append)
        sub(bow.DIAGNOSTICS, self.diag.append)
        for t in (bow.COLOR_IMAGE, bow.DEPTH_IMAGE):
            sub(t, lambda m, n=t.name: self.images.setdefault(n, []).append(m))
        for t in (bow.COLOR_INFO, bow.DEPTH_INFO):
            sub(t, lambda m, n=t.name: self.infos.setdefault(n, []).append(m))
        self.cmd_vel = self.create_publisher(cmd_vel_type, bow.CMD_VEL.name, ros_io.qos(bow.CMD_VEL))
        self.arm = self.create_publisher(Float64MultiArray, bow.ARM_VELOCITY_COMMAND.name,
                                         ros_io.qos(bow.ARM_VELOCITY_COMMAND))
        self.named = self.create_publisher(JointState, bow.JOINT_VELOCITY_COMMAND.name,
                                           ros_io.qos(bow.JOINT_VELOCITY_COMMAND))

    def twist(self, v=0.0, omega=0.0, lateral=0.0, stamp=None):
        t = Twist()
        t.linear.x, t.linear.y, t.angular.z = v, lateral, omega
        if self.cmd_vel.msg_type is Twist:
            self.cmd_vel.publish(t)
        else:
            msg = TwistStamped(twist=t)
            if stamp is not None:
                msg.header.stamp = stamp
            self.cmd_vel.publish(msg)

    def arm_velocities(self, values):
        self.arm.publish(Float64MultiArray(data=[float(x) for x in values]))

    def connected(self):
        return (self.cmd_vel.get_subscription_count() > 0 and self.arm.get_subscription_count() > 0
                and len(self.odom) > 0)


@pytest.fixture
def graph(ros_context):
    """(executor, fake BOW factory, probe factory), all torn down after the test."""
    ex = LeanExecutor(context=ros_context)
    nodes = []

    def fake_bow(autostart=True, **params):
        params = {"real_time_factor": 2.0, "camera_rate": 0.0, "cloth": False, **params}
        node = FakeBow(context=ros_context, autostart=autostart,
                       parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        ex.add_node(node)
        nodes.append(node)
        return node

    def probe(**kw):
        node = Probe(ros_context, **kw)
        ex.add_node(node)
        nodes.append(node)
        assert spin_until(ex, node.connected, 10.0), "probe did not connect to the fake BOW"
        return node

    yield ex, fake_bow, probe
    for node in reversed(nodes):
        ex.remove_node(node)
        node.destroy_node()
    ex.shutdown()


def _pose(odom: Odometry) -> Pose2D:
    q = odom.pose.pose.orientation
    return Pose2D(odom.pose.pose.position.x, odom.pose.pose.position.y, 2.0 * math.atan2(q.z, q.w))


def _publish_for(ex, sim, seconds, send, period=0.02, wall_limit=30.0):
    """Call ``send()`` every ``period`` s of wall time until ``seconds`` of sim time have passed (a sim that
    stops fails the test after ``wall_limit`` s instead of hanging it)."""
    end, deadline = sim.sim_time + seconds, time.monotonic() + wall_limit
    while sim.sim_time < end:
        assert time.monotonic() < deadline, f"sim time stuck at {sim.sim_time:.3f} s"
        send()
        spin_until(ex, lambda: False, period)


def _xy(pose: Pose2D) -> tuple[float, float]:
    return pose.x, pose.y


def _unicycle_ode(start: Pose2D, v: float, omega: float, duration: float) -> Pose2D:
    """Eq. 2 solved numerically (RK45 at tight tolerances): independent of the closed-form arc the sim steps."""
    sol = solve_ivp(lambda t, s: [v * math.cos(s[2]), v * math.sin(s[2]), omega], (0.0, duration),
                    [start.x, start.y, start.theta], rtol=1e-12, atol=1e-12)
    return Pose2D(*sol.y[:, -1])


@pytest.mark.parametrize("v,omega", [(0.3, 0.25), (-0.25, -0.196), (0.4, 0.0)])
def test_constant_command_follows_the_unicycle_model(graph, v, omega):
    ex, fake_bow, probe = graph
    sim = fake_bow(initial_base_pose=[0.5, -0.3, 0.4])
    p = probe()
    _publish_for(ex, sim, 4.0, lambda: p.twist(v, omega))
    assert spin_until(ex, lambda: p.odom[-1].twist.twist.linear.x == 0.0 and
                      p.odom[-1].twist.twist.angular.z == 0.0, 5.0), "base did not stop after the timeout"
    moving = [o for o in p.odom if o.twist.twist.linear.x != 0.0 or o.twist.twist.angular.z != 0.0]
    assert all(o.twist.twist.linear.x == pytest.approx(v) and o.twist.twist.angular.z == pytest.approx(omega)
               for o in moving)
    # every physics step between the first and the last moving odometry ran the command: from the first one's
    # pose the ODE must give the last one's, to its integration tolerance (a slip, a wrong heading convention
    # or a lost step is millimetres)
    t0, t1 = (ros_io.time_from_msg(m.header.stamp) for m in (moving[0], moving[-1]))
    duration = round((t1 - t0) / DT) * DT
    predicted = _unicycle_ode(_pose(moving[0]), v, omega, duration)
    final = _pose(moving[-1])
    assert abs(v) * duration > 1.0
    assert math.hypot(final.x - predicted.x, final.y - predicted.y) < 1e-6
    assert abs(math.remainder(final.theta - predicted.theta, 2 * math.pi)) < 1e-6
    # it started from the start pose: the first moving odometry is a whole number of steps on from it, no more than
    # lie between it and the last odometry at rest that arrived (a loaded probe may drop some from its queue) ...
    start = Pose2D(0.5, -0.3, 0.4)
    t_rest = max(ros_io.time_from_msg(o.header.stamp) for o in p.odom if ros_io.time_from_msg(o.header.stamp) < t0)
    steps = range(1, round((t0 - t_rest) / DT) + 2)
    assert min(math.dist(_xy(_pose(moving[0])), _xy(_unicycle_ode(start, v, omega, k * DT))) for k in steps) < 1e-6
    # ... and stopped on the timeout, on the same arc: the pose at rest is the ODE's from the last moving odometry
    # that arrived, a whole number of steps on, no more than lie between it and the first odometry at rest (the
    # loaded probe may have dropped the last moving ones too; a drift after the stop is millimetres off the arc)
    t_stop = min(ros_io.time_from_msg(o.header.stamp) for o in p.odom if ros_io.time_from_msg(o.header.stamp) > t1)
    rest = _pose(p.odom[-1])
    arc = [final, *(_unicycle_ode(final, v, omega, k * DT) for k in range(1, round((t_stop - t1) / DT) + 1))]
    k = min(range(len(arc)), key=lambda i: math.dist(_xy(rest), _xy(arc[i])))
    assert math.dist(_xy(rest), _xy(arc[k])) < 1e-6
    assert abs(math.remainder(rest.theta - arc[k].theta, 2 * math.pi)) < 1e-6


def test_base_velocity_is_clamped(graph):
    ex, fake_bow, probe = graph
    sim = fake_bow(base_max_linear_velocity=0.5, base_max_angular_velocity=0.3)
    p = probe()
    _publish_for(ex, sim, 1.0, lambda: p.twist(2.0, -1.0))
    moving = [o for o in p.odom if o.twist.twist.linear.x != 0.0]
    assert moving and all(o.twist.twist.linear.x == 0.5 and o.twist.twist.angular.z == -0.3 for o in moving)


def test_joint_limits_hold_under_a_command_past_them(graph):
    ex, fake_bow, probe = graph
    sim = fake_bow()
    p = probe()
    lower, upper = sim.world.limits.lower, sim.world.limits.upper
    u = np.zeros(14)
    i_s0, i_e1, i_w1 = (bow.ARM_JOINTS.index(n) for n in ("left_s0", "right_e1", "left_w1"))
    u[i_s0], u[i_e1], u[i_w1] = 1.5, -1.5, 10.0  # w1 far above its 4 rad/s limit
    _publish_for(ex, sim, 2.0, lambda: p.arm_velocities(u))
    q = np.array([ros_io.joint_positions_from_msg(m, bow.ARM_JOINTS)[0] for m in p.joints])
    qd = np.array([ros_io.joint_positions_from_msg(m, bow.ARM_JOINTS)[1] for m in p.joints])
    assert np.all(q >= lower - 1e-12) and np.all(q <= upper + 1e-12)
    assert np.all(np.abs(qd) <= sim.world.limits.velocity + 1e-9)
    assert np.max(qd[:, i_w1]) == pytest.approx(4.0)
    assert q[-1, i_s0] == pytest.approx(upper[i_s0], abs=1e-12)
    assert q[-1, i_e1] == pytest.approx(lower[i_e1], abs=1e-12)
    assert qd[-1, i_s0] == 0.0 and qd[-1, i_e1] == 0.0


def test_command_timeout_stops_arms_and_base(graph):
    ex, fake_bow, probe = graph
    sim = fake_bow(arm_command_timeout=0.2, base_command_timeout=0.5)
    p = probe()
    i = bow.ARM_JOINTS.index("left_w0")
    q_start = sim.world.q[i]
    x_start = sim.world.base.x
    u = np.zeros(14)
    u[i] = 1.0
    p.arm_velocities(u)
    p.twist(0.4, 0.0)
    end = sim.sim_time + 1.5
    assert spin_until(ex, lambda: sim.sim_time > end, 10.0)
    last = p.joints[-1]
    assert max(abs(v) for v in last.velocity) == 0.0 and p.odom[-1].twist.twist.linear.x == 0.0
    # it moved for the timeout, then stopped: one timeout of motion, give or take a physics step
    assert sim.world.q[i] - q_start == pytest.approx(1.0 * 0.2, abs=2 * DT)
    assert sim.world.base.x - x_start == pytest.approx(0.4 * 0.5, abs=0.4 * 2 * DT)
    assert sim.counts["arm_timeouts"] == 1 and sim.counts["base_timeouts"] == 1


def test_wall_clock_watchdog_stops_a_slow_sim(graph):
    """At a real-time factor of 0.1 the sim-time timeouts (0.2 s arm, 0.5 s base) are 2 s and 5 s of wall time;
    one command each, then silence: the wall-clock watchdog stops both after its 0.3 s of wall time."""
    ex, fake_bow, probe = graph
    sim = fake_bow(real_time_factor=0.1, command_watchdog_wall=0.3)
    p = probe()
    i = bow.ARM_JOINTS.index("left_w0")
    u = np.zeros(14)
    u[i] = 1.0
    q0, x0, t0 = sim.world.q[i], sim.world.base.x, sim.sim_time
    p.arm_velocities(u)
    p.twist(0.4, 0.0)
    wall0 = time.monotonic()
    assert spin_until(ex, lambda: sim.counts["arm_watchdog_stops"] and sim.counts["base_watchdog_stops"], 5.0)
    stopped_after, t_stop = time.monotonic() - wall0, sim.sim_time
    spin_until(ex, lambda: False, 0.5)  # and it stays stopped
    moved_for = sim.sim_time - t0
    assert moved_for < 0.2, "the sim-time timeouts could have stopped it: the test shows nothing"
    assert stopped_after >= 0.3
    assert sim.counts["arm_timeouts"] == 0 and sim.counts["base_timeouts"] == 0
    assert sim.counts["arm_watchdog_stops"] == 1 and sim.counts["base_watchdog_stops"] == 1  # one stop, one count
    assert sim.counts["arm_accepted"] == 1 and sim.counts["base_accepted"] == 1
    # it moved until the watchdog fired, then not at all
    dq, dx = sim.world.q[i] - q0, sim.world.base.x - x0
    assert 0.0 < dq <= 1.0 * (t_stop - t0) + 1e-9
    assert 0.0 < dx <= 0.4 * (t_stop - t0) + 1e-9
    assert p.joints[-1].velocity[list(p.joints[-1].name).index("left_w0")] == 0.0
    assert p.odom[-1].twist.twist.linear.x == 0.0


def test_rejected_input_never_moves_the_robot(graph):
    ex, fake_bow, probe = graph
    sim = fake_bow()
    p = probe()
    q0, base0 = sim.world.q.copy(), sim.world.base

    def send_bad():
        p.arm_velocities([0.5] * 13)  # wrong length
        p.arm_velocities([0.5] * 13 + [math.nan])  # NaN
        p.named.publish(JointState(name=["left_s0", "left_elbow"], velocity=[0.5, 0.5]))  # unknown name
        p.twist(0.3, 0.0, lateral=0.2)  # a unicycle cannot slide
        p.twist(math.inf, 0.0)

    _publish_for(ex, sim, 0.5, send_bad)
    end = sim.sim_time + 1.2
    assert spin_until(ex, lambda: sim.sim_time > end and p.diag, 10.0)
    np.testing.assert_array_equal(sim.world.q, q0)
    assert sim.world.base == base0
    assert sim.counts["arm_accepted"] == 0 and sim.counts["base_accepted"] == 0
    assert sim.counts["arm_rejected"] >= 3 and sim.counts["base_rejected"] >= 2
    values = {kv.key: kv.value for kv in p.diag[-1].status[0].values}
    assert int(values["arm_rejected"]) >= 3 and p.diag[-1].status[0].level == DiagnosticStatus.WARN


def test_commands_arriving_together_are_each_checked(graph):
    """A bad and a good arm command sent in one instant (two publishers on one sim tick, as a fault injector
    beside the QP): the robot's 10-deep command queue hands both to the fake BOW, which rejects and counts
    the bad one and acts on the good one (a 1-deep queue dropped the bad one unseen)."""
    ex, fake_bow, probe = graph
    sim = fake_bow()
    p = probe()
    i = bow.ARM_JOINTS.index("left_e1")
    q0 = sim.world.q[i]
    good = np.zeros(14)
    good[i] = 0.5
    bursts = 0

    def send_pair():
        nonlocal bursts
        p.arm_velocities([0.1] * 13)
        p.arm_velocities(good)
        bursts += 1

    _publish_for(ex, sim, 0.3, send_pair)
    assert spin_until(ex, lambda: sim.counts["arm_accepted"] == bursts, 5.0), sim.counts
    assert sim.counts["arm_rejected"] == bursts, (sim.counts, bursts)
    assert sim.world.q[i] > q0 + 0.1  # the good command moved the arm


def test_named_command_and_stale_stamp(graph):
    ex, fake_bow, probe = graph
    sim = fake_bow()
    p = probe()
    i = bow.ARM_JOINTS.index("right_w2")
    q0 = sim.world.q[i]
    _publish_for(ex, sim, 0.5, lambda: p.named.publish(JointState(name=["right_w2"], velocity=[-0.8])))
    assert sim.world.q[i] < q0 - 0.3
    # a TwistStamped stamped a second ago is stale: rejected
    p.twist(0.3, 0.0, stamp=ros_io.time_msg(max(sim.sim_time - 1.0, 1e-3)))
    spin_until(ex, lambda: sim.counts["base_rejected"] > 0, 5.0)
    assert sim.counts["base_rejected"] == 1 and sim.counts["base_accepted"] == 0


def test_plain_twist_mode(graph):
    ex, fake_bow, probe = graph
    sim = fake_bow(cmd_vel_stamped=False)
    p = probe(cmd_vel_type=Twist)
    _publish_for(ex, sim, 0.5, lambda: p.twist(0.2, 0.0))
    assert sim.world.base.x > 0.05 and sim.counts["base_accepted"] > 0


def test_camera_topics_agree(graph):
    ex, fake_bow, probe = graph
    sim = fake_bow(camera_rate=15.0, camera_width=160, camera_height=120)
    p = probe()
    assert spin_until(ex, lambda: all(len(p.images.get(t.name, [])) >= 2 for t in (bow.COLOR_IMAGE, bow.DEPTH_IMAGE))
                      and all(len(p.infos.get(t.name, [])) >= 2 for t in (bow.COLOR_INFO, bow.DEPTH_INFO)), 10.0)
    color, depth = p.images[bow.COLOR_IMAGE.name][-1], p.images[bow.DEPTH_IMAGE.name][-1]
    info = p.infos[bow.COLOR_INFO.name][-1]
    assert color.encoding == "rgb8" and depth.encoding == "32FC1"
    assert ros_io.image_from_msg(color).shape == (120, 160, 3) and ros_io.image_from_msg(depth).shape == (120, 160)
    np.testing.assert_array_equal(ros_io.intrinsics_from_msg(info), sim.camera.K)
    assert info.header.frame_id == color.header.frame_id == bow.FRAME_CAMERA_OPTICAL
    stamps = {ros_io.time_from_msg(m.header.stamp) for m in p.images[bow.COLOR_IMAGE.name]}
    assert stamps & {ros_io.time_from_msg(m.header.stamp) for m in p.images[bow.DEPTH_IMAGE.name]}
    period = np.diff(sorted(stamps))
    np.testing.assert_allclose(period, 16 * DT, atol=1e-6)  # 15 Hz = every 16th physics step


def test_head_pans_to_its_target_at_its_speed_limit_and_rejects_bad_targets(graph):
    ex, fake_bow, probe = graph
    sim = fake_bow()
    p = probe()
    head = p.create_publisher(Float64MultiArray, bow.HEAD_PAN_COMMAND.name, ros_io.qos(bow.HEAD_PAN_COMMAND))
    assert spin_until(ex, lambda: head.get_subscription_count() > 0, 5.0)
    for k, bad in enumerate(([math.nan], [0.3, 0.3], [2.0])):  # NaN, two values, beyond the URDF's +-1.3963
        head.publish(Float64MultiArray(data=bad))  # (command QoS keeps the last one only: one at a time)
        assert spin_until(ex, lambda: sim.counts["head_rejected"] > k, 5.0)
    assert sim.world.head_pan == 0.0 and sim.counts["head_accepted"] == 0
    head.publish(Float64MultiArray(data=[0.8]))  # one command: the head keeps turning to it and holds it
    assert spin_until(ex, lambda: sim.counts["head_accepted"] == 1, 5.0)
    t0, pan0 = sim.sim_time, sim.world.head_pan
    end = t0 + 0.4
    assert spin_until(ex, lambda: sim.sim_time > end, 10.0)
    t1, pan1 = sim.sim_time, sim.world.head_pan
    assert 0.0 < pan1 - pan0 <= 1.0 * (t1 - t0) + 1e-9  # at most 1 rad/s
    end = sim.sim_time + 1.0
    assert spin_until(ex, lambda: sim.sim_time > end, 10.0)
    assert sim.world.head_pan == pytest.approx(0.8, abs=1e-12)
    i = list(p.joints[-1].name).index(bow.HEAD_JOINT)  # and joint_states says so
    assert spin_until(ex, lambda: abs(p.joints[-1].position[i] - 0.8) < 1e-9, 5.0)


class Chain(Node):
    """Stands in for the controllers of a lock-stepped run: an arm command at every state (the lock-step's
    tick), and the perception chain's answer to each colour image (``/robot/desired_hands`` with its stamp)
    from a thread of its own ``work`` s of wall time later, while ``answering`` (the executor goes on taking
    states and sending commands meanwhile: only the wait for the answer can hold the simulation). With
    ``answer_after`` [s of wall time] its answer topic comes up that late (a node still starting)."""

    def __init__(self, context, sim, work: float = 0.02, answer_after: float = 0.0):
        super().__init__("chain", context=context)
        self.sim, self.work, self.answering = sim, work, True
        # answer on one of the topics of a frame that gives nothing further (hand extraction's /human/no_hands,
        # the lookup's /robot/no_desired_hands), not with desired hands; stamped answer_shift [s] after the frame
        self.no_answer_topic, self.answer_shift = None, 0.0
        self.pub_none = {t.name: self.create_publisher(Header, t.name, ros_io.qos(t))
                         for t in (bow.NO_HANDS, bow.NO_DESIRED_HANDS)}
        self.seen = []  # (stamp [s], the simulation's time when the image arrived [s])
        self.held = []  # for each answered image: the simulation had not moved on when the answer went out
        self.answer_timers = []
        self.create_subscription(Image, bow.COLOR_IMAGE.name, self._on_image, ros_io.qos(bow.COLOR_IMAGE))
        for topic in (bow.DEPTH_IMAGE, bow.COLOR_INFO):  # read as hand extraction does, not used
            self.create_subscription(ros_io.msg_class(topic), topic.name, lambda _: None, ros_io.qos(topic))
        self.create_subscription(JointState, bow.JOINT_STATES.name, self._on_state, ros_io.qos(bow.JOINT_STATES))
        self.hands = None
        if answer_after > 0:
            self._late = self.create_timer(answer_after, self._answer_topic)
        else:
            self._answer_topic()
        self.arm = self.create_publisher(Float64MultiArray, bow.ARM_VELOCITY_COMMAND.name,
                                         ros_io.qos(bow.ARM_VELOCITY_COMMAND))

    def _answer_topic(self) -> None:
        if self.hands is None:
            self.hands = self.create_publisher(PoseArray, bow.DESIRED_HANDS.name, ros_io.qos(bow.DESIRED_HANDS))
        if hasattr(self, "_late"):
            self.destroy_timer(self._late)

    def _on_state(self, msg) -> None:
        self.arm.publish(Float64MultiArray(data=[0.0] * bow.N_ARM_JOINTS))

    def _on_image(self, msg) -> None:
        self.seen.append((ros_io.time_from_msg(msg.header.stamp), self.sim.sim_time))
        if self.answering:
            timer = threading.Timer(self.work, self._answer, (msg.header, self.sim.sim_time))
            self.answer_timers.append(timer)
            timer.start()

    def close(self) -> None:
        for timer in self.answer_timers:
            timer.cancel()
            timer.join()
        self.destroy_node()

    def _answer(self, header, t_arrived: float) -> None:
        self.held.append(self.sim.sim_time == t_arrived)  # no step while the chain worked
        stamp = ros_io.time_msg(ros_io.time_from_msg(header.stamp) + self.answer_shift)
        if self.no_answer_topic is not None:
            self.pub_none[self.no_answer_topic.name].publish(Header(stamp=stamp, frame_id=header.frame_id))
        elif self.hands is not None:  # else lost, as a frame's answer from a node still starting
            self.hands.publish(PoseArray(header=Header(stamp=stamp, frame_id=header.frame_id)))


def _frames(ex, chain, n: int, wall: float = 30.0) -> list:
    start = len(chain.seen)
    assert spin_until(ex, lambda: len(chain.seen) >= start + n, wall), f"{len(chain.seen) - start} of {n} frames"
    return chain.seen[start:start + n]


@pytest.mark.parametrize("autostart", [True, False], ids=["built_started", "started_by_its_owner"])
def test_the_clock_waits_for_the_nodes_it_is_told_to(graph, ros_context, autostart):
    """With wait_for_nodes the simulation starts only once those nodes are up, whether the node starts itself
    (ros2 run) or is started by the process it was built in (start_when_up, a run's in-process fake BOW). Up is
    built and spun, not merely listed: a node is listed from the start of its constructor, which may take a
    second more (its model, its kernels), and a clock started then ran the path without it."""
    ex, fake_bow, _ = graph
    sim = fake_bow(autostart=autostart, real_time_factor=0.0, wait_for_nodes="late_one,later_one")
    if not autostart:
        sim.start_when_up()
    nodes = []
    try:
        for name in ("late_one", "later_one"):
            spin_until(ex, lambda: False, 0.5)
            assert sim.sim_time == 0.0
            nodes.append(Node(name, context=ros_context))
            assert spin_until(ex, lambda: name in sim.get_node_names(), 5.0)
            spin_until(ex, lambda: False, 0.5)  # listed, but not spun (as if still in its constructor)
            assert sim.sim_time == 0.0
            ex.add_node(nodes[-1])
        assert spin_until(ex, lambda: sim.sim_time > 0.1, 10.0)
    finally:
        for node in nodes:
            ex.remove_node(node)
            node.destroy_node()


def test_a_lock_stepped_frame_goes_out_at_its_latency_and_waits_for_the_perception_chain(graph, ros_context):
    ex, fake_bow, _ = graph
    # the clock starts once the chain is in the graph, as the bring-up's wait_for_nodes does
    sim = fake_bow(real_time_factor=0.0, lock_step=True, camera_rate=15.0, camera_width=64, camera_height=48,
                   camera_process=False, wait_for_nodes="chain")
    chain = Chain(ros_context, sim)
    ex.add_node(chain)
    try:
        latency = round(sim.params.camera_latency / DT) * DT
        frames = _frames(ex, chain, 6)
        # held from the publication until the answer: every image arrives at exactly its exposure plus the latency
        np.testing.assert_allclose([t_sim - t for t, t_sim in frames], latency, atol=1e-9)
        waits, timeouts = sim.counts["perception_waits"], sim.counts["perception_timeouts"]
        assert waits >= 5 and timeouts == 0  # (the last one counts once it ends)
        assert all(chain.held[:6]), chain.held
        # an answer that does not come: one wait in vain, then the simulation runs on without waiting ...
        chain.answering = False
        _frames(ex, chain, 5)
        assert sim.counts["perception_timeouts"] == timeouts + 1
        waits_unanswered = sim.counts["perception_waits"]
        _frames(ex, chain, 3)
        assert sim.counts["perception_waits"] == waits_unanswered
        # ... until answers come again: held for each frame once more. The first answer re-arms the wait; how
        # many frames go by unheld before it arrives depends on the machine's load (the answer is a thread's).
        chain.answering = True
        assert spin_until(ex, lambda: sim.counts["perception_waits"] > waits_unanswered, 30.0)
        waits_resumed = sim.counts["perception_waits"]
        frames = _frames(ex, chain, 4)
        np.testing.assert_allclose([t_sim - t for t, t_sim in frames], latency, atol=1e-9)
        assert sim.counts["perception_waits"] >= waits_resumed + 3  # (the last one counts once it ends)
        assert sim.counts["perception_timeouts"] == timeouts + 1
    finally:
        ex.remove_node(chain)
        chain.close()


@pytest.mark.parametrize("topic,shift", [(bow.NO_HANDS, 0.0), (bow.NO_DESIRED_HANDS, 0.0), (None, 1.0)],
                         ids=["no_hands", "no_desired_hands", "answers_stamped_1s_late"])
def test_a_frame_that_gives_nothing_further_ends_its_hold_as_an_answer_does(graph, ros_context, topic, shift):
    """Hand extraction's /human/no_hands for a frame (no gloves found: nothing further comes of it), or the
    lookup's /robot/no_desired_hands (its hands rejected, or held back), ends the lock-step's hold on that frame as
    the desired hands do: every frame held, none waited out. Answers stamped 1 s after their frame end that
    frame's hold and no later one's: the frames after it are held too."""
    ex, fake_bow, _ = graph
    sim = fake_bow(real_time_factor=0.0, lock_step=True, camera_rate=15.0, camera_width=64, camera_height=48,
                   camera_process=False, wait_for_nodes="chain")
    chain = Chain(ros_context, sim)
    chain.no_answer_topic, chain.answer_shift = topic, shift
    ex.add_node(chain)
    try:
        latency = round(sim.params.camera_latency / DT) * DT
        frames = _frames(ex, chain, 8)
        np.testing.assert_allclose([t_sim - t for t, t_sim in frames], latency, atol=1e-9)
        assert sim.counts["perception_waits"] >= 7 and sim.counts["perception_timeouts"] == 0
        assert all(chain.held[:7]), chain.held
    finally:
        ex.remove_node(chain)
        chain.close()


@pytest.mark.parametrize("watchdog", [2.0, 0.0])
def test_a_released_lock_step_ends_its_hold_as_a_wait_in_vain_would(graph, ros_context, watchdog):
    """With the controllers gone (a run's end), release_lock_step() ends the hold under way at once and no later
    tick holds. Where the wall-clock watchdog is shorter than the hold (here 2 s against 5 s) the arms and the
    base stop at that tick, as the watchdog would have stopped them at the next step after the hold; with the
    watchdog off the commands run on to their own sim-time timeouts (5 s here), as after any wait in vain. Later
    commands are ignored and counted."""
    ex, fake_bow, _ = graph
    sim = fake_bow(real_time_factor=0.0, lock_step=True, lock_step_wait_wall=5.0, arm_command_timeout=5.0,
                   base_command_timeout=5.0, command_watchdog_wall=watchdog)
    p = Probe(ros_context)  # not the fixture's: that one waits for odometry, which a held simulation may not send
    ex.add_node(p)
    try:
        assert spin_until(ex, lambda: p.arm.get_subscription_count() and p.cmd_vel.get_subscription_count(), 10.0)
        p.arm_velocities([0.3] + [0.0] * 13)
        p.twist(v=0.2)
        assert spin_until(ex, lambda: sim.counts["arm_accepted"] and sim.counts["base_accepted"], 5.0)
        spin_until(ex, lambda: False, 0.5)
        t_held, q_held, x_held = sim.sim_time, float(sim.world.q[0]), sim.world.base.x
        waits = sim.counts["lock_step_waits"]
        assert t_held < 0.1 and waits >= 1  # held at the next control tick for the next command
        sim.release_lock_step()
        assert spin_until(ex, lambda: sim.sim_time > t_held + 1.0, 5.0)  # on at once (else held 5 s a tick)
        sim.stop()  # the physics thread joined: its state read as one
        assert sim.counts["lock_step_timeouts"] == 0 and sim.counts["lock_step_waits"] == waits
        moved = float(sim.world.q[0]) - q_held
        if watchdog:  # stopped at the held tick, not a step further (the watchdog itself: not within 2 s)
            assert moved == 0.0 and sim.world.base.x == x_held
        else:
            assert moved == pytest.approx(0.3 * (sim.sim_time - t_held), abs=0.3 * 0.02)
        p.arm_velocities([0.3] + [0.0] * 13)
        assert spin_until(ex, lambda: sim.counts["arm_after_release"] >= 1, 5.0)
        assert sim.counts["arm_accepted"] == 1
    finally:
        ex.remove_node(p)
        p.destroy_node()


def test_the_first_frame_waits_until_the_perception_chain_is_connected(graph, ros_context):
    """A frame sent before discovery matched the chain's topics is lost and its answer waited for in vain: whether
    a run's first frame counted depended on the machine. The first frame waits for the topics to match."""
    ex, fake_bow, _ = graph
    sim = fake_bow(real_time_factor=0.0, lock_step=True, camera_rate=15.0, camera_width=64, camera_height=48,
                   camera_process=False, wait_for_nodes="chain")
    chain = Chain(ros_context, sim, answer_after=0.5)  # its answer topic well after the first exposure's wall time
    ex.add_node(chain)
    try:
        latency = round(sim.params.camera_latency / DT) * DT
        (first, _, _) = _frames(ex, chain, 3)
        assert first[0] == pytest.approx(1.0 / 15.0, abs=DT) and first[1] - first[0] == pytest.approx(latency)
        assert spin_until(ex, lambda: len(chain.held) >= 3, 5.0)
        assert chain.held[0] and sim.counts["perception_timeouts"] == 0  # answered, not waited for in vain
    finally:
        ex.remove_node(chain)
        chain.close()


def test_a_camera_latency_past_a_camera_period_is_one_period(graph, ros_context):
    ex, fake_bow, _ = graph
    sim = fake_bow(real_time_factor=0.0, lock_step=True, camera_rate=30.0, camera_width=64, camera_height=48,
                   wait_for_nodes="chain")
    chain = Chain(ros_context, sim)
    ex.add_node(chain)
    try:
        frames = _frames(ex, chain, 5)
        np.testing.assert_allclose([t_sim - t for t, t_sim in frames], 8 * DT, atol=1e-9)  # 30 Hz: 8 steps
        assert sim.params.camera_latency > 8 * DT
    finally:
        ex.remove_node(chain)
        chain.close()
