"""The task controller and whole-body QP nodes drive the fake BOW's grippers to a desired task frame,
stay within limits, and command zero as soon as their input is stale or bad."""
from __future__ import annotations

import math
import time

import general_robotics_toolbox as rox
import numpy as np
import pytest
from conftest import spin_until
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseArray, PoseStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io, task_controller_node
from bow_cloth_control.executor import LeanExecutor
from bow_cloth_control.kinematics import BowKinematics
from bow_cloth_control.task_controller import TaskController, TaskGains
from bow_cloth_control.task_controller_node import TaskControllerNode
from bow_cloth_control.task_frame import TaskFrame, task_frame
from bow_cloth_control.wholebody_qp_node import WholeBodyQpNode
from bow_sim_bridge.fake_bow_node import CARRY_ARMS, FakeBow

SIM = [Parameter("use_sim_time", value=True)]


class Target(Node):
    """Publishes a desired task frame (PoseStamped + PoseArray, one stamp) and records commands."""

    def __init__(self, context):
        super().__init__("target", context=context, parameter_overrides=SIM)
        def p(t):
            return self.create_publisher(ros_io.msg_class(t), t.name, ros_io.qos(t))
        self.pub_frame, self.pub_hands = p(bow.DESIRED_TASK_FRAME), p(bow.DESIRED_HANDS)
        self.arm, self.base, self.diag = [], [], []
        for t, store in ((bow.ARM_VELOCITY_COMMAND, self.arm), (bow.CMD_VEL, self.base), (bow.DIAGNOSTICS, self.diag)):
            self.create_subscription(ros_io.msg_class(t), t.name,
                                     lambda m, s=store: s.append((self.get_clock().now().nanoseconds * 1e-9, m)),
                                     ros_io.qos(t))

    def send(self, frame: TaskFrame, nan: bool = False):
        stamp = self.get_clock().now().to_msg()
        q = frame.quat_wxyz
        msg = PoseStamped(pose=ros_io.pose_msg(frame.p, (q[1], q[2], q[3], q[0])))
        msg.header.stamp, msg.header.frame_id = stamp, bow.FRAME_ODOM
        left, right = frame.hands()
        if nan:
            left = left * math.nan
        hands = PoseArray(poses=[ros_io.pose_msg(left), ros_io.pose_msg(right)])
        hands.header.stamp, hands.header.frame_id = stamp, bow.FRAME_ODOM
        self.pub_frame.publish(msg)
        self.pub_hands.publish(hands)


@pytest.fixture
def graph(ros_context):
    ex = LeanExecutor(context=ros_context)
    # lock-stepped, as in the main job: on a loaded machine (two test workers on two cores) the sim waits for the
    # QP's command at each tick instead of running ahead of the controllers and ageing their inputs
    sim = FakeBow(context=ros_context, parameter_overrides=[
        Parameter("real_time_factor", value=1.0), Parameter("cloth", value=False), Parameter("camera_rate", value=0.0),
        Parameter("lock_step", value=True)])
    task = TaskControllerNode(context=ros_context, parameter_overrides=SIM)
    qp = WholeBodyQpNode(context=ros_context, parameter_overrides=SIM)
    target = Target(ros_context)
    nodes = [sim, task, qp, target]
    for n in nodes:
        ex.add_node(n)
    yield ex, sim, task, qp, target
    for n in reversed(nodes):
        ex.remove_node(n)
        n.destroy_node()
    ex.shutdown()


def _current_frame(sim):
    return task_frame(sim.world.link_pose(bow.LINK_LEFT_GRIPPER)[0], sim.world.link_pose(bow.LINK_RIGHT_GRIPPER)[0])


def _drive(ex, sim, target, frame, seconds, wall_limit=60.0):
    """Send ``frame`` every 10 ms of wall time for ``seconds`` of sim time (failing, not hanging, on a stopped sim)."""
    end, deadline = sim.sim_time + seconds, time.monotonic() + wall_limit
    while sim.sim_time < end:
        assert time.monotonic() < deadline, f"sim time stuck at {sim.sim_time:.3f} s"
        target.send(frame)
        spin_until(ex, lambda: False, 0.01)


@pytest.mark.slow  # pybullet or whole nodes: the quick set stays under 2 minutes
def test_grippers_reach_the_desired_frame_within_limits(graph):
    ex, sim, task, qp, target = graph
    assert spin_until(ex, lambda: sim.sim_time > 0.3, 10.0)
    start = _current_frame(sim)
    goal = TaskFrame(start.p + [0.06, 0.04, 0.03], rox.R2q(rox.rot([0, 0, 1], 0.08)), start.w + 0.03)
    _drive(ex, sim, target, goal, 8.0)
    reached = _current_frame(sim)
    assert np.linalg.norm(reached.p - goal.p) < 0.01 and abs(reached.w - goal.w) < 0.01
    angle = np.degrees(np.arccos(np.clip((np.trace(goal.R.T @ reached.R) - 1) / 2, -1, 1)))
    assert angle < 1.0
    assert qp.counts["qp_failures"] == 0 and qp.qp_status == "solved" and task.mode == "tracking"
    u = np.array([m.data for _, m in target.arm])
    assert np.all(np.abs(u) <= np.tile([1.5] * 4 + [4.0] * 3, 2) + 1e-9)
    assert sim.counts["arm_rejected"] == 0 and sim.counts["base_rejected"] == 0


def test_stale_or_bad_target_gives_zero_within_one_period(graph):
    ex, sim, task, qp, target = graph
    assert spin_until(ex, lambda: sim.sim_time > 0.3, 10.0)
    start = _current_frame(sim)
    goal = TaskFrame(start.p + [0.3, 0.0, 0.0], start.quat_wxyz, start.w)  # far: commands stay non-zero
    _drive(ex, sim, target, goal, 1.0)
    assert any(abs(m.twist.linear.x) > 0.01 for _, m in target.base[-5:])
    t_last = sim.sim_time
    spin_until(ex, lambda: sim.sim_time > t_last + 0.6, 10.0)  # the target stops coming
    # within target_timeout (0.3 s) + one task period + one QP period of sim time, everything is zero
    late = [(t, m) for t, m in target.base if t > t_last + 0.3 + 0.02 + 0.02]
    assert late and all(m.twist.linear.x == 0.0 and m.twist.angular.z == 0.0 for _, m in late)
    assert all(not any(m.data) for t, m in target.arm if t > t_last + 0.34)
    assert task.mode == "holding" and "old" in task.reason
    # a NaN target is rejected and never acted on
    before = task.counts["rejected"]
    for _ in range(5):
        target.send(goal, nan=True)
        spin_until(ex, lambda: False, 0.02)
    assert task.counts["rejected"] > before and task.mode == "holding"


# --- the task controller alone, on a clock the test steps -------------------------------------------------
PERIOD = 0.01  # [s] the task controller's default control period


class Bench(Node):
    """A robot that stands still at the carry pose and a clock the test steps: publishes /clock, /joint_states,
    /odom and desired frames; records the gripper twists (stamp [s], v (3,), w (3,)) and /diagnostics."""

    def __init__(self, context):
        super().__init__("bench", context=context)
        def p(t):
            return self.create_publisher(ros_io.msg_class(t), t.name, ros_io.qos(t))
        self.pub_clock, self.pub_joints, self.pub_odom = p(bow.CLOCK), p(bow.JOINT_STATES), p(bow.ODOM)
        self.pub_frame, self.pub_hands = p(bow.DESIRED_TASK_FRAME), p(bow.DESIRED_HANDS)
        self.left, self.right, self.diag = [], [], []
        for t, store in ((bow.LEFT_GRIPPER_TWIST, self.left), (bow.RIGHT_GRIPPER_TWIST, self.right)):
            self.create_subscription(ros_io.msg_class(t), t.name, lambda m, s=store: s.append(_twist(m)),
                                     ros_io.qos(t))
        self.create_subscription(ros_io.msg_class(bow.DIAGNOSTICS), bow.DIAGNOSTICS.name, self.diag.append,
                                 ros_io.qos(bow.DIAGNOSTICS))
        self.t = 1.0
        self.q = np.array(CARRY_ARMS)
        self.base = (0.0, 0.0, 0.0)

    def publishers(self):
        return (self.pub_clock, self.pub_joints, self.pub_odom, self.pub_frame, self.pub_hands)

    def step(self, ex, task) -> None:
        """Advance the clock one control period with a fresh robot state; wait for the tick's twists."""
        self.t = round(self.t + PERIOD, 9)
        stamp = ros_io.time_msg(self.t)
        self.pub_clock.publish(Clock(clock=stamp))
        names = bow.JOINT_STATE_NAMES
        self.pub_joints.publish(ros_io.joint_state_msg(names, np.append(self.q, 0.0), np.zeros(len(names)), stamp))
        odom = Odometry()
        odom.header.stamp, odom.header.frame_id, odom.child_frame_id = stamp, bow.FRAME_ODOM, bow.FRAME_BASE
        odom.pose.pose.orientation.w = 1.0
        self.pub_odom.publish(odom)
        n = len(self.left)
        spin_until(ex, lambda: len(self.left) > n and len(self.right) == len(self.left), 2.0, step=0.002)

    def messages(self, frame: TaskFrame, offset=(0.0, 0.0, 0.0), frame_id=bow.FRAME_ODOM,
                 hands_frame_id=bow.FRAME_ODOM):
        """(PoseStamped, PoseArray) of ``frame`` stamped now; the pose ``offset`` [m] from the hands' mid-point."""
        stamp = ros_io.time_msg(self.t)
        q = frame.quat_wxyz
        pose = PoseStamped(pose=ros_io.pose_msg(frame.p + np.asarray(offset), (q[1], q[2], q[3], q[0])))
        pose.header.stamp, pose.header.frame_id = stamp, frame_id
        left, right = frame.hands()
        hands = PoseArray(poses=[ros_io.pose_msg(left), ros_io.pose_msg(right)])
        hands.header.stamp, hands.header.frame_id = stamp, hands_frame_id
        return pose, hands

    def send(self, frame: TaskFrame, **kwargs) -> None:
        pose, hands = self.messages(frame, **kwargs)
        self.pub_frame.publish(pose)
        self.pub_hands.publish(hands)

    def drive(self, ex, task, frame: TaskFrame | None, seconds: float, **kwargs) -> list:
        """Step ``seconds`` of sim time, sending ``frame`` (unless None) every period; the left twists of them."""
        first = len(self.left)
        for _ in range(int(round(seconds / PERIOD))):
            if frame is not None:
                self.send(frame, **kwargs)
            self.step(ex, task)
        return self.left[first:]

    def grippers(self):
        """Per gripper (R (3, 3), p (3,)) in odom of the standing robot."""
        (R_l, p_l, _), (R_r, p_r, _) = BowKinematics().grippers(self.q, self.base)
        return R_l, p_l, R_r, p_r

    def current_frame(self) -> TaskFrame:
        _, p_l, _, p_r = self.grippers()
        return task_frame(p_l, p_r)


def _twist(msg):
    t, v, w = msg.header.stamp, msg.twist.linear, msg.twist.angular
    return ros_io.time_from_msg(t), np.array([v.x, v.y, v.z]), np.array([w.x, w.y, w.z])


def _moving(twists) -> bool:
    return any(np.any(v) or np.any(w) for _, v, w in twists)


@pytest.fixture
def bench(ros_context, request):
    """(executor, task controller with the test's parameters, Bench), connected and ticking."""
    params = getattr(request, "param", {})
    ex = LeanExecutor(context=ros_context)
    task = TaskControllerNode(context=ros_context, parameter_overrides=SIM + [
        Parameter(k, value=v) for k, v in params.items()])
    b = Bench(ros_context)
    for n in (task, b):
        ex.add_node(n)
    assert spin_until(ex, lambda: all(p.get_subscription_count() > 0 for p in b.publishers())
                      and task.pub_left.get_subscription_count() > 0, 10.0)
    for _ in range(5):  # the first state: the controller captures the grippers' orientation offsets
        b.step(ex, task)
    assert task.controller.ready
    yield ex, task, b
    for n in (b, task):
        ex.remove_node(n)
        n.destroy_node()
    ex.shutdown()


def _goal(start: TaskFrame, dp=(0.12, -0.1, 0.08), angle=0.3, axis=(0.36, -0.48, 0.8)) -> TaskFrame:
    """``start`` moved by ``dp`` [m] and turned by ``angle`` [rad] about the unit ``axis`` (in odom); the
    defaults are off every axis so that a command's direction is a test of its own."""
    return TaskFrame(start.p + np.asarray(dp), rox.R2q(rox.rot(np.asarray(axis), angle) @ start.R), start.w + 0.02)


def _expected_command(b: Bench, goal: TaskFrame, task: TaskControllerNode):
    """The unclamped eqs. 5-7 command of the pure controller, with the node's gains, for the bench's robot and
    ``goal`` (as the node reads it back from the messages)."""
    p = task.params
    controller = TaskController(TaskGains(p.gain_orientation, p.gain_position, p.gain_width, p.gain_keep_orientation))
    R_l, p_l, R_r, p_r = b.grippers()
    controller.capture(R_l, R_r, p_l, p_r)
    desired = ros_io.desired_frame_from_msgs(*b.messages(goal))
    return controller.command(R_l, p_l, R_r, p_r, desired, None)


@pytest.mark.parametrize("bench", [{"feed_forward": False, "max_linear_speed": 0.05, "max_angular_speed": 0.1}],
                         indirect=True)
def test_speed_clamps_keep_the_direction(bench):
    """A command beyond a limit is scaled to exactly that limit, in its own direction."""
    ex, task, b = bench
    goal = _goal(b.current_frame())
    raw = _expected_command(b, goal, task)
    twists = b.drive(ex, task, goal, 0.1)
    assert task.mode == "tracking"
    for (_, v, w), (v_raw, w_raw) in ((twists[-1], (raw.v_left, raw.omega_left)),
                                      (b.right[-1], (raw.v_right, raw.omega_right))):
        assert np.linalg.norm(v_raw) > 0.1 and np.linalg.norm(w_raw) > 0.2  # both well beyond their limit
        assert np.all(np.abs(v_raw) > 1e-3) and np.all(np.abs(w_raw) > 1e-3)  # no component zero
        assert np.linalg.norm(v) == pytest.approx(0.05, rel=1e-12)
        assert np.linalg.norm(w) == pytest.approx(0.1, rel=1e-12)
        np.testing.assert_allclose(v / 0.05, v_raw / np.linalg.norm(v_raw), atol=1e-9)
        np.testing.assert_allclose(w / 0.1, w_raw / np.linalg.norm(w_raw), atol=1e-9)


@pytest.mark.parametrize("bench", [{"feed_forward": False}], indirect=True)
def test_speed_limits_change_at_run_time_and_bad_updates_are_refused(bench):
    ex, task, b = bench
    goal = _goal(b.current_frame())
    raw = _expected_command(b, goal, task)
    _, v, w = b.drive(ex, task, goal, 0.05)[-1]
    assert np.linalg.norm(raw.v_left) < 1.0 and np.linalg.norm(raw.omega_left) < 2.0  # within the defaults
    np.testing.assert_allclose(v, raw.v_left, atol=1e-12)
    np.testing.assert_allclose(w, raw.omega_left, atol=1e-12)
    # valid: accepted, and the next ticks obey the new limits
    results = task.set_parameters([Parameter("max_linear_speed", value=0.05),
                                   Parameter("max_angular_speed", value=0.1)])
    assert all(r.successful for r in results)
    assert task.get_parameter("max_linear_speed").value == 0.05
    _, v, w = b.drive(ex, task, goal, 0.05)[-1]
    assert np.linalg.norm(v) == pytest.approx(0.05, rel=1e-12) and np.linalg.norm(w) == pytest.approx(0.1, rel=1e-12)
    np.testing.assert_allclose(v / 0.05, raw.v_left / np.linalg.norm(raw.v_left), atol=1e-9)
    # invalid: refused with a reason, and nothing changes
    # (the range and read-only flag are the parameters' descriptors: rclpy refuses with its own words)
    for name, value, reason in [("max_linear_speed", -1.0, "max_linear_speed out of range Min: 0.0, Max: 10.0"),
                                ("max_linear_speed", math.nan, "max_linear_speed out of range"),
                                ("max_angular_speed", "fast", "'max_angular_speed' = 'fast': expected float"),
                                ("control_rate", 50.0, "read-only parameter: control_rate"),
                                ("gain_position", 2.0, "read-only parameter: gain_position")]:
        result = task.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful and reason in result.reason, (name, result.reason)
    assert task.get_parameter("max_linear_speed").value == 0.05
    assert task.get_parameter("control_rate").value == 100.0 and task.params.control_rate == 100.0
    _, v, w = b.drive(ex, task, goal, 0.05)[-1]
    assert np.linalg.norm(v) == pytest.approx(0.05, rel=1e-12) and np.linalg.norm(w) == pytest.approx(0.1, rel=1e-12)


@pytest.mark.parametrize("bench", [{"reject_hold": 0.5}], indirect=True)
def test_reject_hold_keeps_the_output_zero_after_a_bad_frame(bench):
    """After a rejected desired frame the output stays zero for reject_hold even though good frames keep
    coming, then follows them again."""
    ex, task, b = bench
    goal = _goal(b.current_frame(), dp=(0.1, 0.0, 0.0), angle=0.0)
    assert _moving(b.drive(ex, task, goal, 0.1))
    before = task.counts["rejected"]
    t_bad = b.t
    b.send(goal, offset=(0.0, 0.0, math.nan))
    assert spin_until(ex, lambda: task.counts["rejected"] == before + 1, 5.0)
    twists = b.drive(ex, task, goal, 0.8)
    assert task.counts["rejected"] == before + 1
    held = [tw for tw in twists if tw[0] < t_bad + 0.5 - 1e-6]
    after = [tw for tw in twists if tw[0] >= t_bad + 0.5 + 2 * PERIOD]
    assert len(held) >= 45 and not _moving(held)
    assert len(after) >= 20 and all(np.any(v) for _, v, _ in after)
    assert task.mode == "tracking"


@pytest.mark.parametrize("bench", [{"diagnostics_period": 0.05}], indirect=True)
def test_the_status_says_since_which_tick_the_mode_has_held(bench):
    """``mode_since_s``: the tick at which the task controller began to track or to hold, against the twists it
    sent (a run's monitor times a hold by it, at the ticks' resolution rather than the status's period)."""
    ex, task, b = bench
    goal = _goal(b.current_frame(), dp=(0.1, 0.0, 0.0), angle=0.0)

    def first(twists, moving: bool) -> float:
        return next(t for t, v, w in twists if bool(np.any(v) or np.any(w)) == moving)
    tracked = first(b.drive(ex, task, goal, 0.3), True)
    held = first(b.drive(ex, task, None, 0.6), False)  # the frames stop: held once target_timeout old
    resumed = first(b.drive(ex, task, goal, 0.3), True)
    b.drive(ex, task, goal, 0.1)  # the last status
    assert tracked < held < resumed and held - tracked > task.params.target_timeout
    statuses = []
    for m in b.diag:
        for st in m.status:
            values = {kv.key: kv.value for kv in st.values}
            if st.name.startswith("task_controller"):
                statuses.append((ros_io.time_from_msg(m.header.stamp), values["mode"], float(values["mode_since_s"])))
    for lo, hi, mode, since in ((tracked + 1e-6, held - 1e-6, "tracking", tracked),
                                (held + 1e-6, resumed - 1e-6, "holding", held),
                                (resumed + 1e-6, b.t, "tracking", resumed)):
        inside = [(m, x) for t, m, x in statuses if lo < t < hi]
        assert len(inside) >= 3 and all(m == mode and x == pytest.approx(since, abs=1e-6) for m, x in inside), inside


def test_a_frame_off_the_hands_mid_point_is_rejected(bench):
    """The desired frame's position must be its hands' mid-point within 1 mm."""
    ex, task, b = bench
    goal = _goal(b.current_frame(), dp=(0.1, 0.0, 0.0), angle=0.0)
    assert _moving(b.drive(ex, task, goal, 0.1, offset=(0.0, 0.0005, 0.0)))  # 0.5 mm: accepted
    assert task.counts["rejected"] == 0 and task.mode == "tracking"
    twists = b.drive(ex, task, goal, 0.1, offset=(0.0, 0.0, 0.005))  # 5 mm: rejected, every time
    assert task.counts["rejected"] >= 9 and "not the mid-point of the desired hands" in task.last_rejection
    assert not _moving(twists[2:]) and task.mode == "holding"


@pytest.mark.parametrize("bench", [{"reject_hold": 0.1, "diagnostics_period": 0.05}], indirect=True)
def test_desired_frames_in_another_frame_are_rejected(bench):
    ex, task, b = bench
    goal = _goal(b.current_frame(), dp=(0.1, 0.0, 0.0), angle=0.0)
    assert _moving(b.drive(ex, task, goal, 0.1))
    for count, kwargs, what in [(1, {"frame_id": "map"}, "desired task frame in frame 'map'"),
                                (2, {"hands_frame_id": bow.FRAME_BASE}, "desired hands in frame 'base_link'"),
                                (3, {"frame_id": ""}, "desired task frame in frame ''")]:
        b.send(goal, **kwargs)
        assert spin_until(ex, lambda: task.counts["wrong_frame"] == count, 5.0)
        assert task.counts["rejected"] == count and what + ", expected 'odom'" in task.last_rejection
        # not used: zero from the next tick on (no older target is acted on either), held for reject_hold
        assert not _moving(b.drive(ex, task, goal, 0.1 - PERIOD))
        assert _moving(b.drive(ex, task, goal, 0.1))  # the right frame is still accepted
        assert task.counts["wrong_frame"] == count
    assert task.mode == "tracking"

    def reported():
        values = {kv.key: kv.value for m in b.diag[-1:] for kv in m.status[0].values}
        return values.get("wrong_frame") == "3" and "frame ''" in values.get("last_rejection", "")
    assert spin_until(ex, reported, 5.0)


@pytest.mark.parametrize("bench", [{"give_up": True, "give_up_time": 0.5}, {"give_up": False, "give_up_time": 0.5}],
                         indirect=True, ids=["give_up", "paper: never"])
def test_an_error_beyond_the_give_up_limits_latches_a_stop_only_with_give_up(bench):
    """The bench's robot never moves: a goal 0.5 m off (beyond the 0.35 m limit, within reach) keeps the error up.
    With ``give_up`` the node stops (zero twists) after give_up_time; without it (the paper's) it tracks on."""
    ex, task, b = bench
    goal = _goal(b.current_frame(), dp=(0.5, 0.0, 0.0), angle=0.0)
    t0 = b.t
    twists = b.drive(ex, task, goal, 1.5)
    assert task.counts["rejected"] == 0
    early = [tw for tw in twists if tw[0] < t0 + 0.45]
    late = [tw for tw in twists if tw[0] > t0 + 0.6]
    assert len(early) >= 40 and len(late) >= 80 and _moving(early)
    if task.params.give_up:
        assert task.mode == "stopped" and task.counts["give_ups"] == 1
        assert not _moving(late)
    else:
        assert task.mode == "tracking" and task.counts["give_ups"] == 0
        assert all(np.any(v) for _, v, _ in late)


def test_the_camera_drivers_error_holds_the_robot_until_it_clears(bench):
    """An ERROR in the status named by camera_status (the Kinect bridge's, said the moment its host is lost)
    makes the twists zero from the next tick though the desired frames are fresh; another node's ERROR does
    not; the status back to OK, the robot follows again."""
    ex, task, b = bench
    camera = b.create_publisher(ros_io.msg_class(bow.DIAGNOSTICS), bow.DIAGNOSTICS.name, ros_io.qos(bow.DIAGNOSTICS))
    assert spin_until(ex, lambda: task.count_publishers(bow.DIAGNOSTICS.name) >= 2, 5.0)

    def status(name, level, message, taken=lambda: True):
        """Publish one status; back once the bench has its copy and ``taken()`` says the task controller has."""
        n = len(b.diag)
        camera.publish(ros_io.status_msg(name, "kinect2", level, message, {}, ros_io.time_msg(b.t)))
        assert spin_until(ex, lambda: taken() and any(s.message == message for m in b.diag[n:] for s in m.status),
                          2.0)
        spin_until(ex, lambda: False, 0.02)  # the task controller's copy of another node's status, too

    goal = _goal(b.current_frame(), dp=(0.1, 0.0, 0.0), angle=0.0)
    assert _moving(b.drive(ex, task, goal, 0.1))
    status("lookup: pose lookup", DiagnosticStatus.ERROR, "not the camera")
    assert all(np.any(v) for _, v, _ in b.drive(ex, task, goal, 0.05))
    status(task.params.camera_status, DiagnosticStatus.ERROR, "lost the Kinect service at tcp://...",
           lambda: bool(task.camera_error))
    held = b.drive(ex, task, goal, 0.2)
    assert len(held) >= 19 and not _moving(held)
    assert task.mode == "holding" and "lost the Kinect service" in task.reason
    status(task.params.camera_status, DiagnosticStatus.OK, "streaming", lambda: not task.camera_error)
    assert all(np.any(v) for _, v, _ in b.drive(ex, task, goal, 0.1))


@pytest.mark.parametrize("status_name", [None, "kinect: Kinect bridge", "kinect_left: Kinect bridge"])
def test_on_the_wall_clock_a_camera_status_that_never_comes_is_reported(ros_context, monkeypatch, capfd,
                                                                        status_name):
    """Against the robot (wall clock), a camera_status no driver publishes (none, or a renamed bridge's) is said
    once, CAMERA_STATUS_WAIT after the start, and in /diagnostics: the hold on the driver's ERROR cannot act."""
    monkeypatch.setattr(task_controller_node, "CAMERA_STATUS_WAIT", 3.0)  # time to match and publish, under load
    ex = LeanExecutor(context=ros_context)
    task = TaskControllerNode(context=ros_context, parameter_overrides=[Parameter("use_sim_time", value=False)])
    driver = Node("driver", context=ros_context)
    pub = driver.create_publisher(ros_io.msg_class(bow.DIAGNOSTICS), bow.DIAGNOSTICS.name, ros_io.qos(bow.DIAGNOSTICS))
    for n in (task, driver):
        ex.add_node(n)
    try:
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0, 5.0)
        if status_name is not None:
            pub.publish(ros_io.status_msg(status_name, "kinect2", DiagnosticStatus.OK, "streaming", {},
                                          ros_io.time_msg(time.time())))
        seen = status_name == task.params.camera_status
        assert spin_until(ex, lambda: task.camera_seen, 2.0) is seen  # before the wait is over
        assert spin_until(ex, lambda: task._camera_check.is_canceled(), 10.0)
        spin_until(ex, lambda: False, 3.5)  # a second wait passes: said once only
        warned = capfd.readouterr().err.count("no /diagnostics status named 'kinect: Kinect bridge' in 3 s")
        assert warned == (0 if seen else 1)
    finally:
        for n in (driver, task):
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()


@pytest.mark.parametrize("bench", [{"camera_status": ""}], indirect=True)
def test_without_a_camera_status_no_diagnostics_are_taken(bench):
    ex, task, b = bench
    assert not [s for s in task.subscriptions if s.topic_name == bow.DIAGNOSTICS.name]
