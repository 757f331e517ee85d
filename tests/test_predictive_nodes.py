"""The predictive layer in the nodes: the task controller publishes its base plan only from a motion it can
explain, and the whole-body QP follows a fresh plan and rejects a bad one."""
from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import TwistStamped
from rclpy.parameter import Parameter
from test_control_nodes import SIM, Bench, bench  # noqa: F401 (the fixture)

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.controller import WholeBodyController
from bow_cloth_control.task_controller import TaskCommand
from bow_cloth_control.task_frame import TaskFrame
from bow_cloth_control.wholebody_qp_node import WholeBodyQpNode
from bow_sim_bridge.fake_bow_node import CARRY_ARMS


def _plans(b: Bench) -> list:
    if not hasattr(b, "plans"):
        b.plans = []
        b.create_subscription(TwistStamped, bow.BASE_PLAN.name, b.plans.append, ros_io.qos(bow.BASE_PLAN))
    return b.plans


def _walk(ex, task, b: Bench, start: TaskFrame, seconds: float, speed=0.2, jump_at: float | None = None):
    """Send a desired frame walking straight ahead (odom x) at ``speed``; from ``jump_at`` [s] on, 0.4 m aside."""
    t0 = b.t
    for _ in range(int(round(seconds / 0.01))):
        dt = b.t - t0
        offset = np.array([speed * dt, 0.4 if jump_at is not None and dt >= jump_at else 0.0, 0.0])
        b.send(TaskFrame(start.p + offset, start.quat_wxyz, start.w))
        b.step(ex, task)


def test_a_walk_ahead_gives_a_forward_base_plan(bench):  # noqa: F811
    ex, task, b = bench
    plans = _plans(b)
    _walk(ex, task, b, b.current_frame(), 1.5)
    assert task.predictive.counts["plans"] > 0, task.predictive.reason
    assert plans and all(m.header.frame_id == bow.FRAME_BASE for m in plans)
    v = np.array([m.twist.linear.x for m in plans[-20:]])
    w = np.array([m.twist.angular.z for m in plans[-20:]])
    # the robot stands still in the bench, so the plan drives forward to catch the walking frame
    assert np.all(v > 0.1) and np.all(np.abs(w) < 0.1)


def test_a_jump_stops_the_prediction(bench):  # noqa: F811
    """A desired frame 0.4 m aside from one sample to the next is no constant twist: no plan while it is in the
    model's window, and /diagnostics says why; the reactive law goes on (the twists keep coming)."""
    ex, task, b = bench
    plans = _plans(b)
    _walk(ex, task, b, b.current_frame(), 2.0, speed=0.05, jump_at=1.2)
    refused = task.predictive.counts["plan_refused"]
    stamps = [ros_io.time_from_msg(m.header.stamp) for m in plans]
    t_jump = b.t - 0.8
    assert any(t < t_jump for t in stamps)
    assert not [t for t in stamps if t_jump + 0.15 < t], "a plan was published after the jump"
    assert refused > 0 and "jumped" in task.predictive.reason
    n = len(b.left)
    b.drive(ex, task, None, 0.05)
    assert len(b.left) > n


@pytest.mark.parametrize("bench", [{"predict": False}], indirect=True)
def test_without_predict_there_is_no_plan(bench):  # noqa: F811
    ex, task, b = bench
    plans = _plans(b)
    _walk(ex, task, b, b.current_frame(), 1.2)
    assert task.predictive is None and not plans


def test_the_qp_follows_the_plan_as_weighted():
    """The plan term pulls the base towards the plan: weight 0 is the plain QP to the last digit, a heavy weight
    gives the plan's command (feasible here), and the arms then take on the grippers' task: closer to it than
    the plan's base motion with the arms still."""
    c = WholeBodyController()
    q, base = np.array(CARRY_ARMS), (0.0, 0.0, 0.0)
    c.capture(q, base)
    grippers = c.kin.grippers(q, base)
    cmd = TaskCommand(np.array([0.1, 0.0, 0.0]), np.array([0.1, 0.0, 0.0]), np.zeros(3), np.zeros(3), np.zeros(7),
                      0.0, 0.0, 0.0)
    plain = c.tick_qp(q, base, grippers, cmd)
    same = c.tick_qp(q, base, grippers, cmd, base_plan=np.array([0.3, 0.2]), plan_weight=0.0)
    assert same.u == pytest.approx(plain.u, abs=1e-9)
    plan = np.array([0.0, 0.2])  # stand and turn, while the grippers are asked to move ahead
    heavy = c.tick_qp(q, base, grippers, cmd, base_plan=plan, plan_weight=1e4)
    assert heavy.u[14:] == pytest.approx(plan, abs=1e-3)
    (_, _, J_l), (_, _, J_r) = grippers
    still = np.concatenate([np.zeros(14), plan])
    for J, v in ((J_l, cmd.v_left), (J_r, cmd.v_right)):
        assert np.linalg.norm((J @ heavy.u)[3:] - v) < 0.7 * np.linalg.norm((J @ still)[3:] - v)
    some = c.tick_qp(q, base, grippers, cmd, base_plan=plan, plan_weight=1.0)
    assert abs(some.u[15] - plan[1]) < abs(plain.u[15] - plan[1])


def _plan_msg(v, w, frame=bow.FRAME_BASE, stamp=1.0):
    m = TwistStamped()
    m.header.stamp, m.header.frame_id = ros_io.time_msg(stamp), frame
    m.twist.linear.x, m.twist.angular.z = v, w
    return m


def test_the_qp_node_rejects_a_bad_plan_and_forgets_a_stale_one(ros_context):
    qp = WholeBodyQpNode(context=ros_context, parameter_overrides=SIM + [Parameter("input_timeout", value=0.1)])
    try:
        qp._on_base_plan(_plan_msg(0.3, 0.1))
        assert qp._fresh_plan(1.05) == pytest.approx([0.3, 0.1])
        assert qp._fresh_plan(1.2) is None  # older than input_timeout
        for bad in (_plan_msg(math.nan, 0.1), _plan_msg(0.3, 0.1, frame=bow.FRAME_ODOM)):
            before = qp.counts["rejected"]
            qp._on_base_plan(bad)
            assert qp.counts["rejected"] == before + 1 and qp._fresh_plan(1.05) is None
        assert qp.counts["wrong_frame"] == 1
    finally:
        qp.destroy_node()


def test_a_re_plan_comes_after_the_ticks_twists(bench):  # noqa: F811
    """A solve takes milliseconds; made before the twists, it delayed the QP's tick by as much every tenth tick.
    Each re-plan comes after both twists of its tick are out, and the plan's command at that tick is the
    previous plan's."""
    ex, task, b = bench
    plans = _plans(b)
    events = []  # (what, the tick it came in)
    for name, pub in (("left", task.pub_left), ("right", task.pub_right), ("plan", task.pub_plan)):
        pub.publish = (lambda f, n: lambda msg: (events.append((n, task.counts["ticks"])), f(msg)))(pub.publish, name)
    update = task.predictive.update

    def update_and_note(*a):
        update(*a)
        events.append(("update" if task.predictive.plan is not None else "no plan", task.counts["ticks"]))
    task.predictive.update = update_and_note
    _walk(ex, task, b, b.current_frame(), 1.5)
    solves = [i for i, (e, _) in enumerate(events) if e in ("update", "no plan")]
    planned = [i for i in solves if events[i][0] == "update"]
    assert task.predictive.counts["plans"] > 2 and plans and len(planned) > 2
    for i in solves:
        k = events[i][1]
        assert events[i - 2:i] == [("left", k), ("right", k)], events[i - 3:i + 1]  # this tick's twists first
    for i in planned[:-1]:
        k = events[i][1]
        nxt = [e for e in events[i + 1:] if e[1] == k + 1]
        assert nxt[0] == ("plan", k + 1), nxt  # the next tick leads with the new plan's command
