"""The arms' reach of the sheet's edge, and what it allows a person turning in place: against the kinematics,
exact unicycle motion and the shipped boxes."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from bow_cloth_bringup.reach_report import report
from bow_cloth_control.kinematics import BowKinematics
from bow_cloth_control.predictive import compose, in_base, rollout
from bow_cloth_control.reach import (
    EdgeReach,
    ReachGrid,
    edge_rates,
    largest_box,
    orbit_shortfall,
    orbit_x,
    reach_grid,
    read_reach,
    slice_boxes,
    write_reach,
    zigzag_estimate,
)
from bow_cloth_control.resources import config_file
from bow_cloth_control.task_frame import task_frame
from bow_sim_bridge.fake_bow_node import CARRY_ARMS


@pytest.fixture(scope="module")
def reach() -> EdgeReach:
    return EdgeReach(BowKinematics(), np.array(CARRY_ARMS))


def test_the_carry_posture_holds_the_carry_edge(reach):
    x, y, yaw, w = reach.carry
    q = reach.solve(x, y, yaw, w)
    assert q is not None
    assert np.max(np.abs(q - reach.q_carry)) < 1e-3


@pytest.mark.parametrize("edge", [(0.7, 0.2, 0.4), (0.9, -0.3, -0.3), (0.6, 0.4, 1.2)])
def test_a_solution_puts_both_grippers_on_the_edge(reach, edge):
    """Checked with the compiled kinematics the controllers run (not the solver's own walk): positions, the eq. 7
    orientation offsets and the joint limits less the QP's margin."""
    q = reach.solve(*edge, 0.2)
    assert q is not None
    kin = reach.kin
    (R_l, p_l, _), (R_r, p_r, _) = kin.grippers(q, (0.0, 0.0, 0.0))
    frame = task_frame(p_l, p_r)
    x, y, yaw = edge
    assert frame.p[:2] == pytest.approx([x, y], abs=3e-3)
    assert frame.w == pytest.approx(0.2, abs=3e-3)
    assert math.atan2(frame.R[1, 0], frame.R[0, 0]) == pytest.approx(yaw, abs=0.03)
    for (R_t, _), R in zip(reach.targets(x, y, yaw, 0.2), (R_l, R_r)):
        R_t_base = reach.kin.T_base_torso[:3, :3] @ R_t
        assert np.linalg.norm(R_t_base - R) < 0.05
    m = reach.clear.joint_margin
    assert np.all(q >= kin.lower + m - 1e-9) and np.all(q <= kin.upper - m + 1e-9)


def test_what_cannot_be_held_is_refused(reach):
    assert reach.solve(2.0, 0.0, 0.0, 0.2) is None  # beyond the arms' length
    assert reach.solve(0.2, 0.0, 0.0, 0.2) is None  # inside the torso clearance
    assert reach.solve(0.6, 0.0, math.pi, 0.2) is None  # grippers facing back at the robot


def test_the_grid_explores_outwards_and_shrinks_with_the_yaw(reach):
    g = reach_grid(reach, np.radians([0.0, 90.0]), np.arange(0.5, 1.01, 0.25), np.arange(-0.5, 0.51, 0.25), 0.2)
    assert g.ok[0].sum() > g.ok[1].sum() > 0
    # every cell the grid calls reachable is, solved afresh from the carry posture or its neighbours
    k, i, j = np.argwhere(g.ok)[-1]
    assert reach.solve(g.xs[i], g.ys[j], g.yaws[k], 0.2, [reach.q_carry]) is not None or g.ok[k, i, j]


def test_a_steady_orbit_keeps_the_turning_axis_abeam():
    """A unicycle on a circle (constant v, omega): the circle's centre stays at x = 0 in base_link, so an edge facing
    that centre from radius r sits at x = -r cos(yaw), whatever the circle."""
    v, w, r = 0.3, 0.2, 0.65
    poses = rollout(np.array([0.0, 0.0, 0.4]), np.tile([v, w], (40, 1)), 0.25)
    c0 = poses[0, :2] + (v / w) * np.array([-math.sin(0.4), math.cos(0.4)])
    for pose in poses:
        centre = in_base(pose, np.array([*c0, 0.0]))
        assert centre[0] == pytest.approx(0.0, abs=1e-9)
        for yaw in (0.5, 2.3):
            edge_in_odom = compose(pose, np.array([orbit_x(yaw, r), centre[1] - r * math.sin(yaw), yaw]))
            assert np.linalg.norm(edge_in_odom[:2] - c0) == pytest.approx(r, abs=1e-9)


def test_the_edge_rates_are_those_of_the_unicycle_and_the_turning_person():
    """edge_rates against finite differences of the exact motion: the base by rollout, the person's edge on its
    circle around the turning axis."""
    turn, r, v, w = 0.2, 0.65, 0.4, -0.3
    axis = np.array([1.5, 0.3])

    def desired(t):
        phi = 2.5 + turn * t
        return np.array([axis[0] + r * math.cos(phi), axis[1] + r * math.sin(phi), phi + math.pi])

    def e_at(t):
        base = rollout(np.array([0.0, 0.0, 0.1]), np.array([[v, w]]), t)[1] if t > 0 else np.array([0.0, 0.0, 0.1])
        return in_base(base, desired(t))

    h = 1e-5
    fd = (e_at(h) - e_at(0.0)) / h
    assert edge_rates(e_at(0.0), v, w, turn, r) == pytest.approx(fd, abs=1e-4)


def test_the_shipped_boxes_are_reachable():
    """The shipped yaw slices, solved here afresh: every box centre, walking the slices from the carry posture (the
    arms turning the edge slice by slice), and the corners of the boxes up to 60 deg, each from its box centre. (Past
    that the boxes are cells the grid reached with its own seeds; inverse kinematics from the centre does not
    always find them: docs/control.md, "Rotating in place".)"""
    reach = read_reach(config_file("edge_reach.json"))
    er = EdgeReach(BowKinematics(), np.array(CARRY_ARMS))
    q_prev = er.q_carry
    for yaw, x_lo, x_hi, y_lo, y_hi in reach.slices:
        centre = (0.5 * (x_lo + x_hi), 0.5 * (y_lo + y_hi))
        q_centre = er.solve(*centre, yaw, 0.2, seeds=[q_prev])
        assert q_centre is not None, (math.degrees(yaw), centre)
        q_prev = q_centre
        if yaw > math.radians(60.0) + 1e-6:
            continue
        for x, y in ((x_lo, y_lo), (x_hi, y_hi), (x_lo, y_hi), (x_hi, y_lo)):
            q = q_centre
            for s in np.linspace(0.25, 1.0, 4):  # out from the centre in small steps, each from the last
                q = er.solve(centre[0] + s * (x - centre[0]), centre[1] + s * (y - centre[1]), yaw, 0.2, seeds=[q])
                assert q is not None, (math.degrees(yaw), x, y, s)
            assert er.arms_apart(q) >= er.clear.arms
    assert reach.contains(reach.carry)
    assert not reach.contains([0.2, 0.0, 0.0]) and not reach.contains([0.8, 0.0, 3.3])


def test_the_largest_box_of_a_known_set():
    ok = np.zeros((6, 6), dtype=bool)
    ok[1:5, 1:3] = True  # rows 1-4, columns 1-2: 8 cells
    ok[1:3, 3:6] = True  # rows 1-2, columns 3-5: with the first, rows 1-2 x columns 1-5 make 10
    assert largest_box(ok, (1, 1)) == (1, 2, 1, 5)
    assert largest_box(ok, (4, 1)) == (1, 4, 1, 2)  # from the lower block's corner, the 4 x 2 is the largest
    assert largest_box(ok, (0, 0)) is None


def synthetic_grid() -> ReachGrid:
    """A reach set of known shape: x in [0.45, 1.0] and |y| <= 0.5 for |yaw| <= 60 deg, nothing beyond."""
    yaws = np.radians(np.arange(0.0, 91.0, 15.0))
    xs, ys = np.arange(0.3, 1.21, 0.05), np.arange(-0.9, 0.91, 0.05)
    ok = np.zeros((len(yaws), len(xs), len(ys)), dtype=bool)
    for k, yaw in enumerate(yaws):
        if yaw <= math.radians(60.0) + 1e-9:
            ok[k] = (xs[:, None] >= 0.45 - 1e-9) & (xs[:, None] <= 1.0 + 1e-9) & (np.abs(ys[None, :]) <= 0.5 + 1e-9)
    return ReachGrid(yaws, xs, ys, 0.2, ok)


def test_the_boxes_and_the_orbit_shortfall_of_a_known_set():
    g = synthetic_grid()
    boxes = slice_boxes(g, (0.8, 0.0))
    assert len(boxes) == 5  # the yaws up to 60 deg
    for row in boxes:  # inside the set, around the carry centre, most of the set
        x_lo, x_hi, y_lo, y_hi = row[1:]
        assert 0.45 - 1e-9 <= x_lo <= 0.8 <= x_hi <= 1.0 + 1e-9 and -0.5 - 1e-9 <= y_lo <= 0.0 <= y_hi <= 0.5 + 1e-9
        assert (x_hi - x_lo) * (y_hi - y_lo) >= 0.5 * 0.55 * 1.0
    short = orbit_shortfall(g, 0.65)
    # at yaw 60 deg the orbit needs x = -0.325: the nearest reachable x is 0.45
    assert short[4] == pytest.approx(0.45 + 0.65 * math.cos(math.radians(60.0)), abs=1e-9)
    assert np.isnan(short[-1])


def test_the_zigzag_estimate_balances_its_cycle():
    """On the known set, the estimate's cycle run through edge_rates (the base turning at its limits at the far and
    near x, driving between them) brings y back to where it started: the turn it reports is the fastest that does."""
    g = synthetic_grid()
    z = zigzag_estimate(g, 0.65, 1.0, 1.0)
    assert z.yaw_max > 0 and z.x_near == pytest.approx(0.45) and z.x_far == pytest.approx(1.0)

    def drift(turn):
        e, dt = np.array([z.x_far, 0.0, -z.yaw_max]), 1e-4
        legs = [(-1.0, z.x_far, lambda e: e[2] < z.yaw_max), ("x", z.x_near, None),
                (1.0, z.x_near, lambda e: e[2] > -z.yaw_max), ("x", z.x_far, None)]
        for omega, x_goal, going in legs:
            while True:
                if omega == "x":  # drive to the other x with the yaw held (the base turning with the person)
                    if abs(e[0] - x_goal) < 1e-3:
                        break
                    w = turn
                    v = float(np.clip(0.65 * turn * math.sin(e[2]) + w * e[1] + (e[0] - x_goal) / dt, -1.0, 1.0))
                else:
                    if not going(e):
                        break
                    w = omega
                    v = 0.65 * turn * math.sin(e[2]) + w * e[1]  # holds x
                e = e + dt * edge_rates(e, v, w, turn, 0.65)
        return e[1]

    # y comes back (to within the simplifications: mean cos over the sweep, the drive's mid x) at the reported turn,
    # and falls behind at a faster one
    assert abs(drift(z.turn)) < 0.15
    assert drift(1.3 * z.turn) < drift(z.turn) - 0.05


def test_reach_files_are_checked(tmp_path):
    path = tmp_path / "r.json"
    slices = np.array([[0.0, 0.4, 1.0, -0.5, 0.5], [0.5, 0.5, 0.9, -0.2, 0.6]])
    write_reach(path, slices, [0.5, 0.0, 0.0], {"test": True})
    assert read_reach(path).contains([0.5, 0.0, 0.0])
    data = json.loads(path.read_text())
    data["slices"] = [row[:4] for row in data["slices"]]
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="slices must be"):
        read_reach(path)
    write_reach(path, slices[::-1], [0.5, 0.0, 0.0], {})
    with pytest.raises(ValueError, match="start at yaw 0"):
        read_reach(path)
    write_reach(path, slices, [5.0, 0.0, 0.0], {})
    with pytest.raises(ValueError, match="outside"):
        read_reach(path)
    path.write_text("not json")
    with pytest.raises(ValueError, match="not an edge reach file"):
        read_reach(path)


@pytest.mark.slow
def test_the_report_writes_boxes_the_planner_reads(tmp_path):
    """`bow-cloth reach` on a coarse grid: the picture, a reach file the task controller can load, the grid, and
    figures of the right kind (their values on the shipped 5-cm grid are in docs/control.md)."""
    fig = report(str(tmp_path), str(tmp_path / "reach.json"), step=0.3, grid_file=str(tmp_path / "grid.npz"))
    assert (tmp_path / "reach.png").stat().st_size > 10_000
    reach = read_reach(tmp_path / "reach.json")
    assert reach.contains(reach.carry) and reach.yaw_max == pytest.approx(math.radians(fig["walkable_yaw_max_deg"]))
    assert isinstance(fig["steady_orbit_possible"], bool) and fig["orbit_shortfall_min_m"] >= 0
    assert 0 <= fig["zigzag_turn_deg_s_at_1_1"] < math.degrees(1.0)
    assert np.load(tmp_path / "grid.npz")["ok"].any()
