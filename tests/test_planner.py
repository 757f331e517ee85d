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
from rclpy.node import Node
from scipy.optimize import minimize

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.executor import LeanExecutor
from bow_cloth_control.resources import config_dir
from bow_cloth_control.task_frame import task_frame
from bow_cloth_planner.lookup_node import PoseLookup, frame_msgs
from bow_cloth_planner.optimal_pose import PlannerSettings, RobotPose, SheetEvaluator, carriers, constraints
from bow_cloth_planner.table import FORMAT, PoseTable, build, desired_robot_frame, level_frame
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
    assert meta["build_time_s"] > 0 and meta["cells_resumed"] == 0  # one uninterrupted build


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


def _fresh_V(w_h: float, alpha_deg: float, robot: RobotPose) -> float:
    """V [m^2] at ``robot`` in an evaluator of its own (from the flat sheet: no history of other poses)."""
    return SheetEvaluator().evaluate(w_h, math.radians(alpha_deg), robot)


def _independent_optimum(w_h: float, alpha: float, start: RobotPose, max_evaluations: int = 100):
    """A local optimum of eq. 4 by a search of the test's own, not the builder's (COBYLA, then a compass search):
    scipy's Nelder-Mead over (d_x, d_z, w_R, beta), from ``start`` moved 3 cm (0.1 rad in beta) away so that it has
    to find its way back. The reach's boxes are its bounds; the other constraints make a pose's V infinite.
    w_H [m], alpha [rad] -> (the lowest V found [m^2], its (d_x, d_z, w_R, beta) (4,) [m, m, m, rad])."""
    s = PlannerSettings()
    ev = SheetEvaluator()

    def V(x):
        pose = RobotPose(*x)
        return ev.evaluate(w_h, alpha, pose) if min(constraints(w_h, alpha, pose, s).values()) >= 0 else math.inf

    tilt = math.radians(s.tilt_robot_deg)
    bounds = [(s.min_distance, 1.0), (-0.4, 0.4), s.w_robot, (-tilt, tilt)]
    lo, hi = np.array(bounds).T
    x0 = np.clip(_pose_array(start) + [0.03, -0.03, 0.03, 0.1], lo, hi)
    simplex = np.clip([x0, *(x0 + np.diag([0.03, 0.03, 0.03, 0.1]))], lo, hi)
    r = minimize(V, x0, method="Nelder-Mead", bounds=bounds,
                 options={"initial_simplex": simplex, "maxfev": max_evaluations, "xatol": 1e-3, "fatol": 1e-5})
    return float(r.fun), np.array(r.x)


# corners, middle, both signs of the tilt, both ends of the hand separation (w_H [m], alpha [deg])
SEARCHED_CELLS = ((0.20, -30), (0.20, 30), (0.55, -30), (0.55, 30), (0.375, 0), (0.30, -16), (0.45, 10), (0.40, -24))


@pytest.mark.slow  # ~5 s a cell: up to 100 settles
@pytest.mark.parametrize("w_h,alpha_deg", SEARCHED_CELLS)
def test_an_independent_search_finds_no_notably_lower_V_than_the_cell(w_h, alpha_deg):
    """The cell's pose, evaluated afresh, against Nelder-Mead's optimum near it. Measured over these cells: the
    cell's V 0.03 % below to 0.07 % above the search's (the settle's error after a jump is up to 0.12 %), so 0.2 %;
    V is flat (2 cm in d_z cost 0.1 %, 5 cm 0.8 %), so the poses are compared too: at alpha >= 0 within 3 mm and
    0.027 rad in beta, allowed 1 cm and 0.05 rad. The -alpha cells are mirrored, not optimised there, and their
    optimum lies a little off the mirror image (up to 2.0 cm in d_z, 0.042 rad in beta): allowed 3 cm, 0.07 rad."""
    alpha = math.radians(alpha_deg)
    robot = RobotPose(**_cell(w_h, alpha_deg)["robot"])
    v_cell = _fresh_V(w_h, alpha_deg, robot)
    v_found, x_found = _independent_optimum(w_h, alpha, robot)
    assert v_cell <= (1 + 2e-3) * v_found, f"the search found V = {v_found:.5g}, the cell's pose {v_cell:.5g}"
    assert v_found <= (1 + 5e-3) * v_cell  # the search did reach the optimum: the comparison is not vacuous
    tolerance = [0.01, 0.01, 0.01, 0.05] if alpha_deg >= 0 else [0.015, 0.03, 0.015, 0.07]  # [m, m, m, rad]
    np.testing.assert_array_less(np.abs(x_found - _pose_array(robot)), tolerance)


# off the cells' centres (unequal weights), some where V rises steeply with w_H (9 % a cell at 0.45-0.475 m)
BETWEEN_CELLS = ((0.3075, 12.5), (0.2425, 4.5), (0.4675, 21.5), (0.4125, 28.5), (0.5325, 26.5))


@pytest.mark.slow  # ~5 s a point: up to 100 settles
@pytest.mark.parametrize("w_h,alpha_deg", BETWEEN_CELLS[::2])
def test_between_cells_the_lookup_is_near_the_optimum_found_there(w_h, alpha_deg):
    """Between nodes the interpolated pose against Nelder-Mead's optimum at that very w_H and tilt. Measured: its V
    0.02 % below the search's, at most 2.6 mm from its pose and 0.009 rad in beta (the least determined: V changes
    0.2 % over 5 deg), V* 0.05-0.33 % above its V; allowed 0.2 %, 5 mm, 0.03 rad and 0.5 %."""
    alpha = math.radians(alpha_deg)
    table = PoseTable(TABLE)
    pose, _ = table.lookup(w_h, alpha)
    v_pose = _fresh_V(w_h, alpha_deg, pose)
    v_found, x_found = _independent_optimum(w_h, alpha, pose)
    assert v_pose <= (1 + 2e-3) * v_found, f"the search found V = {v_found:.5g}, the lookup's pose {v_pose:.5g}"
    np.testing.assert_array_less(np.abs(x_found - _pose_array(pose)), [5e-3, 5e-3, 5e-3, 0.03])
    assert table.optimum_V(w_h, alpha) == pytest.approx(v_found, rel=5e-3)


def test_optimum_V_is_the_V_of_the_looked_up_pose():
    """V* (behind every V/V* of the results) against V evaluated afresh at the looked-up pose, at two nodes and
    between nodes (alpha >= 0: the optimised cells). Measured: at the nodes 0.02 %, between them V* 0.05-0.35 %
    above (V is convex in w_H; neighbouring cells' V differ by up to 15 %): 0.5 %."""
    table = PoseTable(TABLE)
    for w_h, alpha_deg in ((0.40, 0), (0.55, 30), *BETWEEN_CELLS):
        alpha = math.radians(alpha_deg)
        pose, _ = table.lookup(w_h, alpha)
        v = _fresh_V(w_h, alpha_deg, pose)
        assert table.optimum_V(w_h, alpha) == pytest.approx(v, rel=5e-3), (w_h, alpha_deg)


# cells (w_H [m], alpha [deg]) whose mirror images (-alpha) are checked: small to large tilt, narrow to wide hands
MIRRORED_CELLS = ((0.25, 10), (0.30, 16), (0.55, 24), (0.40, 30))


def test_mirrored_cells_against_V_evaluated_at_the_mirrored_pose():
    """The -alpha cells take the +alpha cells' poses mirrored (beta -> -beta) and the V evaluated there. At -alpha
    the mirrored pose strains the sheet a little more than the original at +alpha: the simulated sheet is not
    exactly mirror symmetric (measured over all 225 -alpha cells: 0.19 % (2 deg) to 2.7 % (0.40 m, 30 deg); as
    much with both diagonals per quad or 50 solver iterations). Not mirrored, the pose strains it more, so the
    mirror is the right way round."""
    for w_h, a in MIRRORED_CELLS:
        plus, minus = RobotPose(**_cell(w_h, a)["robot"]), RobotPose(**_cell(w_h, -a)["robot"])
        assert minus == RobotPose(plus.d_x, plus.d_z, plus.w, -plus.beta)
        v_plus, v_minus = _fresh_V(w_h, a, plus), _fresh_V(w_h, -a, minus)
        assert v_plus == pytest.approx(_cell(w_h, a)["V"], rel=1e-3)
        assert v_minus == pytest.approx(_cell(w_h, -a)["V"], rel=1e-3)
        assert 1 - 1e-3 <= v_minus / v_plus <= 1.03, (w_h, a, v_plus, v_minus)
        assert _fresh_V(w_h, -a, plus) > v_minus


def test_optimum_V_at_negative_tilt_is_the_V_of_the_looked_up_pose():
    table = PoseTable(TABLE)
    for w_h, alpha_deg in ((0.30, -16), (0.40, -30)):
        pose, _ = table.lookup(w_h, math.radians(alpha_deg))
        assert table.optimum_V(w_h, math.radians(alpha_deg)) == pytest.approx(_fresh_V(w_h, alpha_deg, pose), rel=1e-3)


@pytest.mark.slow  # pybullet or whole nodes: the quick set stays under 2 minutes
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
    assert cells[-2]["V"] == pytest.approx(_fresh_V(0.40, -2, RobotPose(**cells[-2]["robot"])), rel=1e-3)
    s = PlannerSettings()
    assert cells[2]["evaluations"] <= s.warm_max_evaluations + s.polish_evaluations  # the warm budget
    assert cells[2]["V"] == pytest.approx(_cell(0.40, 2)["V"], rel=1e-3)


def _bilinear_reference(w_grid, alpha_grid, values, w_h: float, alpha: float) -> np.ndarray:
    """Bilinear interpolation written apart from the table's: np.interp along w_H in every alpha column, then along
    alpha (np.interp finds the bracket and clamps to the edges itself). ``values`` (n_w, n_alpha, k) -> (k,)."""
    columns = np.array([[np.interp(w_h, w_grid, values[:, j, k]) for k in range(values.shape[2])]
                        for j in range(len(alpha_grid))])
    return np.array([np.interp(alpha, alpha_grid, columns[:, k]) for k in range(values.shape[2])])


def _pose_array(pose: RobotPose) -> np.ndarray:
    """(d_x, d_z, w_R, beta) as (4,) [m, m, m, rad]."""
    return np.array([pose.d_x, pose.d_z, pose.w, pose.beta])


def test_lookup_on_the_shipped_grid_interpolates_between_its_nodes():
    table = PoseTable(TABLE)
    assert len(table.w) >= 15 and len(table.alpha) >= 31
    for i, j in ((0, 0), (4, 15), (9, 20), (len(table.w) - 1, len(table.alpha) - 1)):
        pose, clamped = table.lookup(table.w[i], table.alpha[j])  # exact at every node
        assert not clamped
        np.testing.assert_allclose(_pose_array(pose), table.values[i, j], atol=1e-12)
    rng = np.random.default_rng(0)
    for _ in range(200):  # between nodes: the pose and V* bilinear in the four surrounding cells
        w, a = rng.uniform(table.w[0], table.w[-1]), rng.uniform(table.alpha[0], table.alpha[-1])
        pose, clamped = table.lookup(w, a)
        assert not clamped
        np.testing.assert_allclose(_pose_array(pose), _bilinear_reference(table.w, table.alpha, table.values, w, a),
                                   atol=1e-12)
        assert table.optimum_V(w, a) == pytest.approx(
            _bilinear_reference(table.w, table.alpha, table.V[..., None], w, a)[0], abs=1e-12)


def _curved(w_h: float, alpha_deg: float) -> dict:
    """Cell values curved in both coordinates (squares, a sine, a product with a square): no plane or bilinear
    patch fits two neighbouring cells, so a lookup in the wrong cell, with swapped weights or a wrong bracket
    gives another answer. w_H [m], alpha [deg] -> the pose [m, rad] and V [m^2]."""
    a = math.radians(alpha_deg)
    return {"robot": {"d_x": 0.3 + 2.0 * w_h ** 2 + 0.05 * math.sin(5.0 * a), "d_z": 0.2 * a ** 2 - 0.3 * w_h * a,
                      "w": 0.2 + 3.0 * (w_h - 0.3) ** 2 + 0.1 * a ** 2, "beta": -0.8 * a + 2.0 * w_h * a ** 2},
            "V": 0.1 + w_h ** 3 + 0.05 * a ** 2 + 0.4 * w_h * a ** 2}


def _curved_table() -> PoseTable:
    """A table over an uneven grid (4 x 6 cells) of :func:`_curved`'s values."""
    grid = {"w_h": [0.20, 0.26, 0.40, 0.45], "alpha_deg": [-24, -10, -4, 0, 6, 20]}
    cells = [dict(_curved(w, a), w_h=w, alpha_deg=a, alpha=math.radians(a))
             for w in grid["w_h"] for a in grid["alpha_deg"]]
    return PoseTable({"format": FORMAT, "metadata": {"grid": grid}, "cells": cells})


def test_lookup_and_optimum_V_are_bilinear_on_a_curved_uneven_table():
    """Lookups and V* at every node, at random points inside and at points outside (clamped) against the
    reference bilinear interpolation of the same cells."""
    t = _curved_table()
    w_grid, a_grid = np.array([0.20, 0.26, 0.40, 0.45]), np.radians([-24, -10, -4, 0, 6, 20])
    fields = np.array([[list(_curved(w, a)["robot"].values()) for a in np.degrees(a_grid)] for w in w_grid])
    V = np.array([[[_curved(w, a)["V"]] for a in np.degrees(a_grid)] for w in w_grid])
    rng = np.random.default_rng(1)
    inside = [(w, a) for w in w_grid for a in a_grid] + list(zip(rng.uniform(0.2, 0.45, 300),
                                                                 rng.uniform(a_grid[0], a_grid[-1], 300)))
    outside = [(0.1, 0.0), (0.6, 0.1), (0.3, -0.8), (0.3, 0.6), (0.0, 1.0), (1.0, -1.0)]
    for w, a in inside + outside:
        pose, clamped = t.lookup(w, a)
        assert clamped == ((w, a) in outside)
        np.testing.assert_allclose(_pose_array(pose), _bilinear_reference(w_grid, a_grid, fields, w, a),
                                   atol=1e-12, err_msg=f"w_H {w}, alpha {a}")
        assert t.optimum_V(w, a) == pytest.approx(_bilinear_reference(w_grid, a_grid, V, w, a)[0], abs=1e-12)


def _small_table():
    """Two w_H x three alpha cells; d_x, d_z and V curved in alpha, so each alpha cell has its own answer."""
    grid = {"w_h": [0.2, 0.4], "alpha_deg": [-10, 0, 10]}
    cells = []
    for w in grid["w_h"]:
        for a in grid["alpha_deg"]:
            cells.append({"w_h": w, "alpha_deg": a, "alpha": math.radians(a), "V": 0.1 + w ** 2 + 1e-3 * a ** 2,
                          "robot": {"d_x": 0.5 + 2 * w ** 2 + 1e-3 * a ** 2, "d_z": 0.01 * a + 1e-3 * a ** 2, "w": w,
                                    "beta": -math.radians(a)}})
    return PoseTable({"format": FORMAT, "metadata": {"grid": grid}, "cells": cells})


def test_interpolation_exact_at_nodes_continuous_between_clamped_outside():
    t = _small_table()
    pose, clamped = t.lookup(0.4, math.radians(-10))
    assert (pose.d_x, pose.d_z, pose.w, pose.beta) == pytest.approx((0.92, 0.0, 0.4, math.radians(10))) and not clamped
    # the centre of the cell (0.2..0.4 m, 0..10 deg): the mean of its four corners, worked out by hand
    mid, _ = t.lookup(0.3, math.radians(5))
    assert mid.d_x == pytest.approx(0.75) and mid.d_z == pytest.approx(0.1) and mid.w == pytest.approx(0.3)
    assert t.optimum_V(0.3, math.radians(5)) == pytest.approx(0.25)
    # a quarter of the way in w_H, three quarters in alpha: the corner (0.2 m, 10 deg) weighs 9/16
    q, _ = t.lookup(0.25, math.radians(7.5))
    assert q.d_x == pytest.approx(0.5 + 2 * (0.75 * 0.04 + 0.25 * 0.16) + 0.075)
    assert q.d_z == pytest.approx(0.75 * 0.2)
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
    ex = LeanExecutor(context=ros_context)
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
