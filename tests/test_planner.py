"""The planner: V in the sheet solver, eq. 4's optima in the shipped table, its build and interpolation, the node."""
from __future__ import annotations

import io
import json
import math
import tempfile
from dataclasses import asdict
from pathlib import Path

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
from bow_cloth_planner.optimal_pose import PlannerSettings, RobotPose, SheetEvaluator, carriers, constraints
from bow_cloth_planner.table import FORMAT, PoseTable, build, desired_robot_frame, level_frame, mirror_check
from bow_sim_bridge.cloth import ClothMesh, ClothSpec, SheetSettings
from bow_sim_bridge.sheet_solver import SheetSolver

TABLE_FILE = config_dir() / "pose_lookup.json"
TABLE = json.loads(TABLE_FILE.read_text())


def _jsonable(d: dict) -> dict:
    return json.loads(json.dumps(d))  # as the table stores it: tuples as lists


def _cell(w_h: float, alpha_deg: int) -> dict:
    return next(c for c in TABLE["cells"] if c["w_h"] == w_h and c["alpha_deg"] == alpha_deg)


def test_shipped_table_matches_the_current_cloth_solver_and_planner():
    assert TABLE["format"] == FORMAT
    meta = TABLE["metadata"]
    assert meta["cloth"] == _jsonable(asdict(ClothSpec()))  # with the solver settings the fake BOW steps
    assert ClothSpec.from_dict(meta["cloth"]) == ClothSpec()
    assert meta["planner"] == _jsonable(asdict(PlannerSettings()))
    assert "strain_all_links" in meta["V"]
    assert len(TABLE["cells"]) >= 400 and PoseTable(TABLE).V.size == len(TABLE["cells"])
    assert 0 < meta["build_time_s"] <= 300 and meta["cells_resumed"] == 0  # one uninterrupted build


def test_stored_optima_satisfy_every_constraint():
    s = PlannerSettings()
    for c in TABLE["cells"]:
        margins = constraints(c["w_h"], c["alpha"], RobotPose(**c["robot"]), s)
        assert min(margins.values()) >= -1e-6, (c["w_h"], c["alpha_deg"], margins)
        assert c["V"] > 0 and c["converged"]


def _direct_V(w_h: float, alpha: float, robot: RobotPose, move_steps: int = 120, settle_steps: int = 3000) -> float:
    """V of a SheetSolver of its own: flat sheet, carriers straight to the pose, then a long settle (25 s)."""
    mesh = ClothMesh.build(ClothSpec())
    lift = np.eye(4)
    lift[2, 3] = PlannerSettings().hand_height  # the fake BOW's hands, so its floor is where the fake BOW's is
    flat = np.eye(4)
    flat[:3, :3], flat[:3, 3] = np.diag([-1.0, -1.0, 1.0]), [mesh.spec.span, 0.0, 0.0]
    solver = SheetSolver(mesh, T_world_sheet=lift @ flat)
    start = carriers(mesh.spec.edge_held, 0.0, RobotPose(mesh.spec.span, 0.0, mesh.spec.edge_held))
    target = carriers(w_h, alpha, robot)
    for corner, T in start.items():
        solver.attach(corner, lift @ T)
    for k in range(1, move_steps + 1):
        for corner in target:
            T = start[corner] + k / move_steps * (target[corner] - start[corner])
            u, _, vt = np.linalg.svd(T[:3, :3])
            T[:3, :3] = u @ vt
            solver.move(corner, lift @ T)
        solver.step()
    for _ in range(settle_steps):
        solver.step()
    return solver.strain_all_links().V


def test_evaluator_V_is_the_sheets_equilibrium_whatever_came_before():
    """The evaluator's V (short settle from the previous pose's sheet) against a solver of its own settled 25 s
    from the flat sheet, at the paper's grip's optimum and at a tilted, wider one; then again from the cache."""
    ev = SheetEvaluator()
    ev.evaluate(0.5, math.radians(-20), RobotPose(0.45, -0.05, 0.5, 0.3))  # somewhere else first
    for w_h, alpha_deg in ((0.40, 0), (0.50, 24)):
        robot = RobotPose(**_cell(w_h, alpha_deg)["robot"])
        alpha = math.radians(alpha_deg)
        v = ev.evaluate(w_h, alpha, robot)
        assert v == pytest.approx(_direct_V(w_h, alpha, robot), rel=1e-3)
        assert ev.strain().V == pytest.approx(v, rel=1e-3)
        n = ev.evaluations
        assert ev.evaluate(w_h, alpha, robot) == v and ev.evaluations == n  # cached
    carried = carriers(0.50, math.radians(24), RobotPose(**_cell(0.50, 24)["robot"]))
    p = ev.positions()  # in the level frame L: each grasped corner node where its carrier holds it
    for corner, node in ev.mesh.corners.items():
        np.testing.assert_allclose(p[node], carried[corner][:3, 3], atol=1e-9)


def test_V_at_the_paper_grip_is_within_a_factor_2_of_the_papers():
    """Hands 0.4 m apart and level: V at the table's optimum against the paper's 0.108 m^2 (fig. 5), and the
    stored V reproduced by the evaluator; the flat sheet's pose (robot at the sheet's span) strains it more."""
    c = _cell(0.40, 0)
    assert 0.108 / 2 <= c["V"] <= 0.108 * 2
    ev = SheetEvaluator()
    assert ev.evaluate(0.40, 0.0, RobotPose(**c["robot"])) == pytest.approx(c["V"], rel=1e-3)
    assert ev.evaluate(0.40, 0.0, RobotPose(ev.mesh.spec.span, 0.0, 0.40)) > 1.5 * c["V"]


def test_a_sheet_that_diverges_is_rebuilt_and_approached_slowly():
    """A jump the solver's stretch limit stops (3.0 here; the flat sheet's links reach 1.9 settled, 3.5 in this
    jump): the evaluator starts again from the flat sheet and moves four times slower, to the same V."""
    pose = RobotPose(0.30, 0.0, 0.70)
    strict = SheetEvaluator(ClothSpec(solver=SheetSettings(max_stretch_abort=3.0)))
    v = strict.evaluate(0.55, 0.0, pose)
    assert strict.restarts == 1
    assert v == pytest.approx(SheetEvaluator().evaluate(0.55, 0.0, pose), rel=1e-3)


@pytest.mark.slow  # ~15 s: 45 to 135 settles around each of three optima
@pytest.mark.parametrize("w_h,alpha_deg", [(0.40, 0), (0.30, 16), (0.55, 30)])
def test_brute_force_search_around_the_optimum_finds_nothing_lower(w_h, alpha_deg):
    best = RobotPose(**_cell(w_h, alpha_deg)["robot"])
    alpha = math.radians(alpha_deg)
    ev = SheetEvaluator()
    v_best = ev.evaluate(w_h, alpha, best)
    assert v_best == pytest.approx(_cell(w_h, alpha_deg)["V"], rel=1e-3)  # the stored V is reproduced
    s = PlannerSettings()
    lowest, searched = math.inf, 0
    steps = (-0.04, -0.02, 0.0, 0.02, 0.04)  # [m]
    for dx in steps:
        for dz in steps:
            for dw in steps:
                for db in ((0.0,) if alpha_deg == 0 else (-0.1, 0.0, 0.1)):  # [rad]
                    p = RobotPose(best.d_x + dx, best.d_z + dz, best.w + dw, best.beta + db)
                    if min(constraints(w_h, alpha, p, s).values()) < 0:
                        continue
                    lowest = min(lowest, ev.evaluate(w_h, alpha, p))
                    searched += 1
    assert searched >= 10
    # V is flat near the optimum (0.1 % over centimetres): the margin is the settle's error, not 5 %
    assert lowest >= (1 - 1e-3) * v_best, f"found V = {lowest:.5g} below the stored optimum {v_best:.5g}"


def test_build_resumes_from_the_partial_file_and_mirrors():
    """A one-row build interrupted after its first cell: only the second is optimised (warm-started from the
    first), the -alpha cell is the +alpha cell mirrored, and the progress line counts the cells."""
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "table.json"
        first = dict(_cell(0.40, 0), spec=_jsonable(asdict(ClothSpec())), settings=_jsonable(asdict(PlannerSettings())))
        out.with_suffix(".json.partial.jsonl").write_text(json.dumps(first) + "\n" + '{"cut sh')
        progress = io.StringIO()
        table = build(str(out), jobs=1, w_grid=(0.40,), alpha_grid_deg=(-2, 0, 2), log=lambda _: None,
                      progress=progress)
        assert not out.with_suffix(".json.partial.jsonl").exists()
        assert json.loads(out.read_text()) == table
    meta = table["metadata"]
    assert meta["cells_optimised"] == 2 and meta["cells_resumed"] == 1
    assert "2/2 cells" in progress.getvalue() and "elapsed" in progress.getvalue()
    cells = {c["alpha_deg"]: c for c in table["cells"]}
    assert cells[0]["robot"] == _cell(0.40, 0)["robot"]
    assert cells[-2]["robot"] == dict(cells[2]["robot"], beta=-cells[2]["robot"]["beta"])
    s = PlannerSettings()
    assert cells[2]["evaluations"] <= s.warm_max_evaluations + s.polish_evaluations  # the warm budget
    assert cells[2]["V"] == pytest.approx(_cell(0.40, 2)["V"], rel=1e-3)
    assert mirror_check(PoseTable(table)) == 0.0


def test_lookup_on_the_shipped_grid_interpolates_between_its_nodes():
    table = PoseTable(TABLE)
    assert len(table.w) >= 15 and len(table.alpha) >= 31
    for i, j in ((0, 0), (4, 15), (9, 20), (len(table.w) - 1, len(table.alpha) - 1)):
        pose, clamped = table.lookup(table.w[i], table.alpha[j])  # exact at every node
        assert not clamped
        np.testing.assert_allclose([pose.d_x, pose.d_z, pose.w, pose.beta], table.values[i, j], atol=1e-12)
    rng = np.random.default_rng(0)
    for _ in range(200):  # between nodes: within the four surrounding cells' range, bilinear in each coordinate
        w, a = rng.uniform(table.w[0], table.w[-1]), rng.uniform(table.alpha[0], table.alpha[-1])
        i = min(int(np.searchsorted(table.w, w)) - 1, len(table.w) - 2)
        j = min(int(np.searchsorted(table.alpha, a)) - 1, len(table.alpha) - 2)
        around = table.values[i:i + 2, j:j + 2].reshape(4, 4)
        pose, clamped = table.lookup(w, a)
        x = np.array([pose.d_x, pose.d_z, pose.w, pose.beta])
        assert not clamped and np.all(x >= around.min(0) - 1e-12) and np.all(x <= around.max(0) + 1e-12)
        assert table.optimum_V(w, a) == pytest.approx(
            np.interp(a, table.alpha[j:j + 2], [np.interp(w, table.w[i:i + 2], table.V[i:i + 2, jj])
                                                for jj in (j, j + 1)]))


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
