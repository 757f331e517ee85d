"""The line-of-sight and person rows of the whole-body QP (eq. 11's form) and the head's pan towards the person:
the segment distance against brute-force sampling, the skeleton Jacobians and the rows against finite
differences, and the QP in closed loop moving an arm out of a sight line while the grippers hold still."""
import math

import numpy as np
import pytest

from bow_cloth_bringup.clearance import arm_clearance
from bow_cloth_control.controller import WholeBodyController
from bow_cloth_control.kinematics import BowKinematics, HeadCamera
from bow_cloth_control.task_controller import TaskCommand
from bow_cloth_control.task_frame import task_frame
from bow_cloth_control.wholebody_qp import (
    N_SIGHT_ROWS,
    SIGHT_SEGMENTS,
    QpLimits,
    Sight,
    build_qp,
    closest_points,
    person_rows,
    sight_rows,
)
from bow_sim_bridge.fake_bow_node import CARRY_ARMS
from bow_sim_bridge.unicycle import Pose2D, integrate


def _segment_distance(a0, a1, b0, b1):
    s, t = closest_points(a0, a1, b0, b1)
    return np.linalg.norm(a0 + s * (a1 - a0) - b0 - t * (b1 - b0))


def test_closest_points_of_two_segments_match_brute_force():
    rng = np.random.default_rng(3)
    grid = np.linspace(0.0, 1.0, 401)
    for _ in range(200):
        a0, a1, b0, b1 = rng.normal(size=(4, 3))
        if rng.random() < 0.2:
            b1 = b0 + rng.random() * (a1 - a0)  # parallel
        pa = a0 + grid[:, None] * (a1 - a0)
        pb = b0 + grid[:, None] * (b1 - b0)
        brute = np.min(np.linalg.norm(pa[:, None] - pb[None], axis=2))
        d = _segment_distance(a0, a1, b0, b1)
        assert d <= brute + 1e-12 and d == pytest.approx(brute, abs=5e-3)
    p = np.array([0.0, 0.0, 0.0])
    assert _segment_distance(p, p, np.array([1.0, -1, 0]), np.array([1.0, 1, 0])) == pytest.approx(1.0)


def _moved(q, base, u, dt):
    b = integrate(Pose2D(*base), u[14], u[15], dt)
    return q + dt * u[:14], (b.x, b.y, b.theta)


def test_skeleton_jacobians_match_finite_differences():
    kin = BowKinematics()
    rng = np.random.default_rng(4)
    q, base = np.array(CARRY_ARMS) + 0.2 * rng.normal(size=14), (0.4, -0.3, 0.8)
    u, dt = rng.normal(size=16), 1e-6
    now = kin.arm_skeletons(q, base)
    plus, minus = kin.arm_skeletons(*_moved(q, base, u, dt)), kin.arm_skeletons(*_moved(q, base, u, -dt))
    for (P, J), (Pp, _), (Pm, _) in zip(now, plus, minus):
        np.testing.assert_allclose(np.einsum("kin,n->ki", J, u), (Pp - Pm) / (2 * dt), atol=1e-6)
    for (P, J), (_, p, Jg) in zip(now, kin.grippers(q, base)):  # the skeleton ends at the gripper tip
        np.testing.assert_allclose(P[-1], p, atol=1e-12)
        np.testing.assert_allclose(J[-1], Jg[3:], atol=1e-12)


def _min_distance(sight, arm, hand):
    P = sight.skeletons[arm][0]
    return min(_segment_distance(P[k], P[k + 1], sight.camera, sight.hands[hand]) for k in range(SIGHT_SEGMENTS))


def test_sight_rows_are_the_rate_of_the_distance():
    c = WholeBodyController()
    rng = np.random.default_rng(5)
    q, base = np.array(CARRY_ARMS), (0.2, 0.1, 0.3)
    hands = np.array([[1.6, 0.45, 0.9], [1.5, 0.05, 0.8]])
    sight = c.sight(q, base, hands)
    C, l, dist = sight_rows(sight, c.limits)
    assert C.shape == (N_SIGHT_ROWS, 16)
    for _ in range(5):
        u, dt = rng.normal(size=16), 1e-6
        qp, bp = _moved(q, base, u, dt)
        qm, bm = _moved(q, base, u, -dt)
        sp, sm = c.sight(qp, bp, hands), c.sight(qm, bm, hands)
        for row in range(N_SIGHT_ROWS):
            arm, hand = divmod(row, 2)
            assert dist[row] == pytest.approx(_min_distance(sight, arm, hand), abs=1e-12)
            rate = (_min_distance(sp, arm, hand) - _min_distance(sm, arm, hand)) / (2 * dt)
            assert C[row] @ u == pytest.approx(rate, abs=1e-5)
        assert np.all(l == np.minimum(-c.limits.collision_gain * (dist - c.limits.sight_clearance),
                                      c.limits.max_recovery))
    C0, l0, _ = sight_rows(None, c.limits)  # no hands known: inactive rows
    assert not np.any(C0) and np.all(l0 < -1e19)


def test_the_qp_moves_an_arm_out_of_a_sight_line():
    """A hand placed so that the camera's line to it passes 3 cm from the left forearm: with zero task
    twists the QP opens the distance to the clearance, every tick within its rows; without the line of
    sight the same QP leaves the arm where it is. (With both grippers' poses held, each arm keeps one
    internal degree of freedom, the elbow's swivel, which barely moves the forearm across such a line:
    the grippers give way and the task controller, in the loop, pulls them back as far as the line lets.)"""
    c = WholeBodyController()
    q, base = np.array(CARRY_ARMS), (0.0, 0.0, 0.0)
    c.capture(q, base)
    (P, _), _ = c.kin.arm_skeletons(q, base)
    camera = c.sight(q, base, np.zeros((2, 3))).camera
    mid = 0.5 * (P[1] + P[2])
    normal = np.cross(mid - camera, P[2] - P[1])
    hands = np.array([camera + 3.0 * (mid + 0.03 * normal / np.linalg.norm(normal) - camera), [1.4, -0.2, 0.85]])
    assert _min_distance(c.sight(q, base, hands), 0, 0) == pytest.approx(0.03, abs=1e-3)
    zero = TaskCommand(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(7), math.nan, math.nan, math.nan)
    q0, base0 = q.copy(), base
    for _ in range(50):
        result = c.tick_qp(q, base, c.kin.grippers(q, base), zero, None)
        q, base = _moved(q, base, result.u, 0.01)
    assert _min_distance(c.sight(q, base, hands), 0, 0) == pytest.approx(0.03, abs=1e-3)
    q, base = q0, base0
    for _ in range(600):  # (the rate is the nearer segment's: slower where the nearest one changes)
        sight = c.sight(q, base, hands)
        result = c.tick_qp(q, base, c.kin.grippers(q, base), zero, sight)
        assert result.status == "solved"
        C, l, _ = sight_rows(sight, c.limits)
        assert np.all(C @ result.u >= l - 1e-7)
        q, base = _moved(q, base, result.u, 0.01)
    assert _min_distance(c.sight(q, base, hands), 0, 0) >= c.limits.sight_clearance - 2e-3


def test_head_pan_points_the_camera_at_the_person():
    c = WholeBodyController()
    axis = HeadCamera().axis_origin
    base = (1.0, 2.0, 0.5)
    for angle in (0.0, 0.6, -1.0):
        r = 1.5
        local = axis[:2] + r * np.array([math.cos(angle), math.sin(angle)])
        cs, sn = math.cos(base[2]), math.sin(base[2])
        point = np.array([base[0] + cs * local[0] - sn * local[1], base[1] + sn * local[0] + cs * local[1], 0.9])
        assert c.head_pan_towards(base, point) == pytest.approx(angle, abs=1e-12)
    lo, hi = HeadCamera().limits
    behind = np.array([base[0] - 2 * math.cos(base[2]) + 0.01, base[1] - 2 * math.sin(base[2]), 0.9])
    assert c.head_pan_towards(base, behind) in (pytest.approx(lo + 0.05), pytest.approx(hi - 0.05))


def test_the_person_rows_are_the_time_derivatives_of_their_distances():
    """Each person row's C u against finite differences of the distance it bounds, the base driven as a unicycle
    and the arms integrated; its bound against the barrier's formula."""
    c = WholeBodyController()
    limits = QpLimits(c.kin.lower, c.kin.upper, c.kin.velocity, person_keep_out=1.1, person_clearance=0.4)
    rng = np.random.default_rng(8)
    for _ in range(20):
        q = np.clip(np.array(CARRY_ARMS) + rng.normal(scale=0.3, size=14), c.kin.lower, c.kin.upper)
        base = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-3, 3)])
        facing = base[2] + math.pi + rng.normal(scale=0.5)  # the person faces the robot, about
        body = base[:2] + rng.uniform(1.2, 1.8) * np.array([math.cos(base[2]), math.sin(base[2])])
        ahead = np.array([math.cos(facing), math.sin(facing)])
        left = np.array([-ahead[1], ahead[0]])
        hands = np.array([np.r_[body + 0.35 * ahead + 0.2 * left, 0.85], np.r_[body + 0.35 * ahead - 0.2 * left, 0.85]])
        sight = c.sight(q, tuple(base), hands)
        C, lo, up = person_rows(sight, limits)
        u = rng.normal(scale=0.3, size=16)
        dt = 1e-6

        def distances(qq, bb):
            d_base = float(np.linalg.norm(bb[:2] - hands.mean(axis=0)[:2]))
            P = c.kin.arm_skeletons_stacked(qq, tuple(bb))[0]
            arms = [arm_clearance(P[a:a + 1, i:i + 2], body, 0.0) for a in range(2) for i in range(3)]
            return np.array([d_base] + arms)

        after = base + dt * np.array([u[14] * math.cos(base[2]), u[14] * math.sin(base[2]), u[15]])
        rate = (distances(q + dt * u[:14], after) - distances(q, base)) / dt
        assert C @ u == pytest.approx(rate, abs=1e-4)
        h = distances(q, base) - np.array([1.1] + [0.4] * 6)
        escape = limits.max_recovery * np.linalg.norm(C, axis=1)
        assert lo == pytest.approx(np.minimum(-limits.collision_gain * h, escape))
        assert np.all(up >= 1e19)


def test_the_person_rows_are_inactive_without_hands_base_or_clearances():
    c = WholeBodyController()
    hands = np.array([[1.6, 0.2, 0.85], [1.6, -0.2, 0.85]])
    sight = c.sight(np.array(CARRY_ARMS), (0.0, 0.0, 0.0), hands)
    on = QpLimits(c.kin.lower, c.kin.upper, c.kin.velocity, person_keep_out=1.0, person_clearance=0.4)
    blind = Sight(sight.camera, sight.J_camera, sight.hands, sight.points, sight.jacobians)  # no base pose
    for limits, s in ((QpLimits(c.kin.lower, c.kin.upper, c.kin.velocity), sight), (on, None), (on, blind)):
        C, lo, up = person_rows(s, limits)
        assert not np.any(C) and np.all(lo <= -1e19) and np.all(up >= 1e19)
    arms_only = QpLimits(c.kin.lower, c.kin.upper, c.kin.velocity, person_clearance=0.4)
    C, lo, _ = person_rows(sight, arms_only)
    assert not np.any(C[0]) and lo[0] <= -1e19 and np.all(np.any(C[1:], axis=1))
    short = Sight(sight.camera, sight.J_camera, sight.hands, sight.points[:, :3], sight.jacobians[:, :3], sight.base)
    with pytest.raises(ValueError, match="skeletons"):  # the compiled rows index four points an arm
        person_rows(short, on)


def test_a_person_side_on_to_the_base_inside_its_keep_out_leaves_the_qp_solvable():
    """Side-on, only v moves base_link and it cannot move it from the person: the row is left out (a zero row
    with a positive bound is infeasible, and near it proxsuite was seen not to return); just off side-on it asks
    for an escape the base can give."""
    c = WholeBodyController()
    c.capture(np.array(CARRY_ARMS), (0.0, 0.0, 0.0))
    limits = QpLimits(c.kin.lower, c.kin.upper, c.kin.velocity, person_keep_out=1.1)
    for heading in (math.pi / 2, math.pi / 2 - 1e-9, math.pi / 2 - 0.05, 0.0):
        hands = np.array([[0.2, 0.9, 0.85], [-0.2, 0.9, 0.85]])  # 0.9 m to the left of the base: inside 1.1
        base = (0.0, 0.0, math.pi / 2 - heading)
        sight = c.sight(np.array(CARRY_ARMS), base, hands)
        C, lo, _ = person_rows(sight, limits)
        gain = abs(C[0, 14])
        assert (gain == 0.0 and lo[0] <= -1e19) if abs(math.cos(heading)) < 1e-6 else lo[0] == pytest.approx(
            min(limits.collision_gain * 0.2, limits.max_recovery * gain))
        grippers, cmd = c.tick_task(np.array(CARRY_ARMS), base, task_frame(*[g[1] for g in c.kin.grippers(
            np.array(CARRY_ARMS), base)]))
        problem = build_qp(grippers, np.array(CARRY_ARMS), c.q_nominal, c.T_odom_torso(base), cmd, limits, c.weights,
                           sight)
        u = c.solver.solve(problem).u  # raises QpError if infeasible
        assert abs(u[14]) <= limits.max_recovery + 1e-6 and C[0] @ u >= lo[0] - 1e-6
