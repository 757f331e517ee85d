"""Eq. 1 against hand-computed cases."""
import subprocess
import sys

import numpy as np
import pytest

from bow_cloth_control.task_frame import TaskFrameError, rotation_from_hands, task_frame


def test_robot_facing_forward():
    f = task_frame(np.array([0.8, 0.2, 0.85]), np.array([0.8, -0.2, 0.85]))
    np.testing.assert_allclose(f.R, np.eye(3), atol=1e-12)  # x forward (outwards), y left, z up
    np.testing.assert_allclose(f.p, [0.8, 0.0, 0.85])
    assert f.w == pytest.approx(0.4)
    np.testing.assert_allclose(f.quat_wxyz, [1, 0, 0, 0], atol=1e-12)


def test_person_facing_the_robot():
    # the person at x = 1.75 faces -x: their left hand is at -y
    f = task_frame(np.array([1.4, -0.2, 0.85]), np.array([1.4, 0.2, 0.85]))
    np.testing.assert_allclose(f.R[:, 0], [-1, 0, 0], atol=1e-12)  # outwards from the person: to the robot
    np.testing.assert_allclose(f.R[:, 1], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(np.abs(f.quat_wxyz), [0, 0, 0, 1], atol=1e-12)  # 180 deg about z


def test_tilted_hand_line():
    left, right = np.array([0.0, 0.3, 1.0]), np.array([0.0, -0.1, 0.6])  # left hand 0.4 m higher
    R = rotation_from_hands(left, right)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R[:, 1], (left - right) / np.linalg.norm(left - right))
    assert abs(R[2, 0]) < 1e-12  # x stays horizontal
    np.testing.assert_allclose(R[:, 0], [1, 0, 0], atol=1e-12)
    assert R[2, 2] > 0  # z up-ish


def test_hands_round_trip_random():
    rng = np.random.default_rng(2)
    for _ in range(100):
        left, right = rng.normal(size=3), rng.normal(size=3)
        f = task_frame(left, right)
        l2, r2 = f.hands()
        np.testing.assert_allclose(l2, left, atol=1e-12)
        np.testing.assert_allclose(r2, right, atol=1e-12)
        np.testing.assert_allclose(f.R, np.column_stack([np.cross(left - right, [0, 0, 1]) /
                                                        np.linalg.norm(np.cross(left - right, [0, 0, 1])),
                                                        (left - right) / f.w, f.R[:, 2]]), atol=1e-9)


def test_degenerate_hands():
    with pytest.raises(TaskFrameError, match="coincide"):
        task_frame(np.ones(3), np.ones(3))
    with pytest.raises(TaskFrameError, match="vertical"):
        task_frame(np.array([0, 0, 1.0]), np.array([0, 0, 0.5]))
    with pytest.raises(TaskFrameError):
        task_frame(np.array([np.nan, 0, 1.0]), np.zeros(3))


@pytest.mark.parametrize("module, cls", [("bow_cloth_planner.lookup_node", "PoseLookup"),
                                         ("bow_sim_bridge.ground_truth_hands", "GroundTruthHands"),
                                         ("bow_cloth_perception.hand_extraction_node", "HandExtraction")])
def test_frame_nodes_load_the_kernels_before_their_first_message(module, cls):
    # a fresh process: in this one an earlier test has long loaded them
    code = (f"import rclpy; from {module} import {cls}; from bow_cloth_control import compiled\n"
            "assert not compiled.hand_frame.signatures\n"
            f"rclpy.init(); node = {cls}(); print(len(compiled.hand_frame.signatures)); node.destroy_node()\n"
            "rclpy.shutdown()")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert int(out.stdout.split()[-1]) >= 1
