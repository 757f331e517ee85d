"""The planner: eq. 4's optima in the shipped table, the table's interpolation, and the lookup node."""
from __future__ import annotations

import json
import math
from dataclasses import asdict

import numpy as np
import pytest
from conftest import spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.resources import config_dir
from bow_cloth_control.task_frame import task_frame
from bow_cloth_planner.lookup_node import PoseLookup, frame_msgs
from bow_cloth_planner.optimal_pose import PlannerSettings, RobotPose, SheetEvaluator, constraints
from bow_cloth_planner.table import FORMAT, PoseTable, desired_robot_frame, level_frame, mirror_check
from bow_sim_bridge.cloth import ClothSpec

TABLE_FILE = config_dir() / "pose_lookup.json"
TABLE = json.loads(TABLE_FILE.read_text())


def test_shipped_table_matches_the_current_cloth_and_planner():
    assert TABLE["format"] == FORMAT
    assert TABLE["metadata"]["cloth"] == asdict(ClothSpec())
    planner = {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(PlannerSettings()).items()}
    assert TABLE["metadata"]["planner"] == planner
    assert len(TABLE["cells"]) >= 100


def test_stored_optima_satisfy_every_constraint():
    s = PlannerSettings()
    for c in TABLE["cells"]:
        margins = constraints(c["w_h"], c["alpha"], RobotPose(**c["robot"]), s)
        assert min(margins.values()) >= -1e-6, (c["w_h"], c["alpha_deg"], margins)
        assert c["V"] > 0


@pytest.mark.slow  # ~40 s of soft-body settles
@pytest.mark.parametrize("w_h,alpha_deg", [(0.40, 0), (0.30, 15)])
def test_brute_force_search_around_the_optimum_finds_nothing_lower(w_h, alpha_deg):
    cell = next(c for c in TABLE["cells"] if c["w_h"] == w_h and c["alpha_deg"] == alpha_deg)
    best = RobotPose(**cell["robot"])
    ev = SheetEvaluator()
    v_best = ev.evaluate(w_h, math.radians(alpha_deg), best)
    assert v_best == pytest.approx(cell["V"], rel=0.05)  # the stored V is reproduced
    s = PlannerSettings()
    lowest = math.inf
    for dx in (-0.015, 0.0, 0.015):
        for dz in (-0.03, 0.0, 0.03):
            for dw in (-0.03, 0.0, 0.03):
                for db in ((0.0,) if alpha_deg == 0 else (-0.08, 0.0, 0.08)):
                    p = RobotPose(best.d_x + dx, best.d_z + dz, best.w + dw, best.beta + db)
                    if min(constraints(w_h, math.radians(alpha_deg), p, s).values()) < 0:
                        continue
                    lowest = min(lowest, ev.evaluate(w_h, math.radians(alpha_deg), p))
    assert lowest >= 0.95 * v_best, f"found V = {lowest:.3g} below the stored optimum {v_best:.3g}"


def _small_table():
    grid = {"w_h": [0.2, 0.4], "alpha_deg": [-10, 0, 10]}
    cells = []
    for w in grid["w_h"]:
        for a in grid["alpha_deg"]:
            cells.append({"w_h": w, "alpha_deg": a, "alpha": math.radians(a), "V": 1e-4,
                          "robot": {"d_x": 0.5 + w, "d_z": 0.01 * a, "w": w, "beta": -math.radians(a)}})
    return PoseTable({"format": FORMAT, "metadata": {"grid": grid}, "cells": cells})


def test_interpolation_exact_at_nodes_continuous_between_clamped_outside():
    t = _small_table()
    pose, clamped = t.lookup(0.4, math.radians(-10))
    assert (pose.d_x, pose.d_z, pose.w, pose.beta) == pytest.approx((0.9, -0.1, 0.4, math.radians(10))) and not clamped
    mid, _ = t.lookup(0.3, math.radians(5))
    assert mid.d_x == pytest.approx(0.8) and mid.d_z == pytest.approx(0.05)
    for w in np.linspace(0.2, 0.4, 21):  # continuous: small input steps give small output steps
        a, _ = t.lookup(w, 0.0)
        b, _ = t.lookup(w + 1e-6, 1e-6)
        assert abs(a.d_x - b.d_x) < 1e-5 and abs(a.d_z - b.d_z) < 1e-5
    pose, clamped = t.lookup(0.9, math.radians(40))
    assert clamped and pose.w == pytest.approx(0.4) and pose.beta == pytest.approx(-math.radians(10))
    with pytest.raises(ValueError):
        t.lookup(math.nan, 0.0)


def _human(p, yaw, w, alpha):
    c, s = math.cos(yaw), math.sin(yaw)
    y = np.array([-s, c, 0.0])  # the person faces (c, s, 0)
    yh = math.cos(alpha) * y + math.sin(alpha) * np.array([0.0, 0.0, 1.0])
    return task_frame(np.asarray(p) + 0.5 * w * yh, np.asarray(p) - 0.5 * w * yh)


def test_output_is_the_table_composed_with_a_moving_human_frame():
    table = PoseTable(TABLE)
    for k in range(20):
        human = _human([0.1 * k, -0.05 * k, 0.85], 0.3 * k, 0.35, math.radians(12))
        desired, clamped = desired_robot_frame(human, table)
        R_ol, alpha = level_frame(human)
        assert alpha == pytest.approx(math.radians(12))
        pose, _ = table.lookup(0.35, alpha)
        p, R = pose.frame()
        np.testing.assert_allclose(R_ol.T @ (desired.p - human.p), p, atol=1e-12)  # the same relative pose
        np.testing.assert_allclose(R_ol.T @ desired.R, R, atol=1e-9)
        assert desired.w == pytest.approx(pose.w) and not clamped


def test_symmetric_human_poses_give_mirrored_robot_poses():
    table = PoseTable(TABLE)
    assert mirror_check(table) == 0.0
    M = np.diag([1.0, -1.0, 1.0])  # mirror about the vertical plane through both frames (x-z)
    a, _ = desired_robot_frame(_human([0, 0, 0.85], 0.0, 0.35, math.radians(20)), table)
    b, _ = desired_robot_frame(_human([0, 0, 0.85], 0.0, 0.35, math.radians(-20)), table)
    left_a, right_a = a.hands()
    left_b, right_b = b.hands()
    np.testing.assert_allclose(M @ left_a, right_b, atol=1e-9)  # the mirror swaps left and right
    np.testing.assert_allclose(M @ right_a, left_b, atol=1e-9)


class Human(Node):
    def __init__(self, context):
        super().__init__("human", context=context)
        def p(t):
            return self.create_publisher(ros_io.msg_class(t), t.name, ros_io.qos(t))
        self.pub_frame, self.pub_hands = p(bow.HUMAN_TASK_FRAME), p(bow.HUMAN_HANDS)
        self.frames, self.hands = [], []
        self.create_subscription(ros_io.msg_class(bow.DESIRED_TASK_FRAME), bow.DESIRED_TASK_FRAME.name,
                                 self.frames.append, ros_io.qos(bow.DESIRED_TASK_FRAME))
        self.create_subscription(ros_io.msg_class(bow.DESIRED_HANDS), bow.DESIRED_HANDS.name,
                                 self.hands.append, ros_io.qos(bow.DESIRED_HANDS))

    def send(self, frame, t, nan=False):
        pose, hands = frame_msgs(frame, ros_io.time_msg(t))
        if nan:
            hands.poses[0].position.x = math.nan
        self.pub_frame.publish(pose)
        self.pub_hands.publish(hands)


def test_lookup_node(ros_context):
    ex = SingleThreadedExecutor(context=ros_context)
    node, human = PoseLookup(context=ros_context), Human(ros_context)
    ex.add_node(node)
    ex.add_node(human)
    try:
        assert spin_until(ex, lambda: human.pub_frame.get_subscription_count() > 0, 10.0)
        table = PoseTable(TABLE)
        for k in range(5):
            frame = _human([1.5 + 0.05 * k, 0.0, 0.85], math.pi + 0.02 * k, 0.35, 0.0)
            human.send(frame, 1.0 + 0.1 * k)
            assert spin_until(ex, lambda: len(human.frames) == k + 1 and len(human.hands) == k + 1, 5.0)
            out = human.frames[-1]
            assert ros_io.time_from_msg(out.header.stamp) == pytest.approx(1.0 + 0.1 * k)  # the input's stamp
            expected, _ = desired_robot_frame(frame, table)
            np.testing.assert_allclose(ros_io.position_from_msg(out.pose), expected.p, atol=1e-9)
        spin_until(ex, lambda: False, 0.3)
        assert len(human.frames) == 5  # no input, no output: nothing stale is re-stamped
        human.send(frame, 1.2)  # older than the last: rejected
        human.send(_human([1.5, 0, 0.85], math.pi, 0.35, 0.0), 3.0, nan=True)
        assert spin_until(ex, lambda: node.counts["rejected"] >= 2, 5.0) and len(human.frames) == 5
        # after an invalid frame the source is not trusted for reject_hold (0.5 s): a good frame is held back
        human.send(_human([1.5, 0, 0.85], math.pi, 0.35, 0.0), 3.5)
        assert spin_until(ex, lambda: node.counts["held"] == 1, 5.0) and len(human.frames) == 5
        spin_until(ex, lambda: False, 0.6)
        human.send(_human([1.5, 0, 0.85], math.pi, 0.9, 0.0), 4.0)  # hands 0.9 m apart: outside the table
        assert spin_until(ex, lambda: len(human.frames) == 6, 5.0)
        assert node.counts["clamped"] == 1 and node.last_clamped
    finally:
        for n in (human, node):
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()
