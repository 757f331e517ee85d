"""Task controller (eqs. 5-7) and whole-body QP (eqs. 8-11): exactness, limits, closed-loop behaviour."""
import math

import general_robotics_toolbox as rox
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bow_cloth_control import reference
from bow_cloth_control.controller import WholeBodyController
from bow_cloth_control.quaternions import R2q, q2R, quat_multiply
from bow_cloth_control.reference import gripper_velocities, task_velocity
from bow_cloth_control.task_controller import GiveUpRule, TaskController, TaskGains
from bow_cloth_control.task_frame import TaskFrame, task_frame
from bow_sim_bridge.fake_bow_node import CARRY_ARMS
from bow_sim_bridge.unicycle import Pose2D, integrate

RNG = np.random.default_rng(11)


def test_quaternion_helpers_match_rox():
    for _ in range(100):
        R = rox.rot(_unit(), RNG.uniform(-3, 3))
        ours, theirs = R2q(R), rox.R2q(R)
        assert ours[0] >= 0  # ours picks the scalar-positive one of q and -q (the same rotation)
        np.testing.assert_allclose(ours, theirs * np.sign(theirs[0] or 1.0), atol=1e-12)
        np.testing.assert_allclose(rox.q2R(ours), R, atol=1e-12)
        np.testing.assert_allclose(q2R(theirs), rox.q2R(theirs), atol=1e-12)
        a, b = rox.R2q(rox.rot(_unit(), 1.0)), rox.R2q(rox.rot(_unit(), -2.0))
        np.testing.assert_allclose(quat_multiply(a, b), rox.quatproduct(a) @ b, atol=1e-12)


def _unit():
    v = RNG.normal(size=3)
    return v / np.linalg.norm(v)


def test_eq6_is_the_derivative_of_the_hand_positions():
    frame = task_frame(np.array([0.8, 0.25, 0.9]), np.array([0.75, -0.15, 0.8]))
    psi_dot = RNG.normal(size=7)
    v_l, v_r = gripper_velocities(frame, psi_dot)
    h = 1e-7
    R2 = rox.rot(psi_dot[:3] / np.linalg.norm(psi_dot[:3]), np.linalg.norm(psi_dot[:3]) * h) @ frame.R
    moved = TaskFrame(frame.p + psi_dot[3:6] * h, rox.R2q(R2), frame.w + psi_dot[6] * h)
    l2, r2 = moved.hands()
    l1, r1 = frame.hands()
    np.testing.assert_allclose((l2 - l1) / h, v_l, atol=1e-5)
    np.testing.assert_allclose((r2 - r1) / h, v_r, atol=1e-5)


def test_eq5_drives_the_error_down():
    current = task_frame(np.array([0.8, 0.2, 0.85]), np.array([0.8, -0.2, 0.85]))
    desired = TaskFrame(current.p + [0.1, 0.0, 0.0], rox.R2q(rox.rot([0, 0, 1], 0.2)), 0.5)
    psi = task_velocity(current, desired, TaskGains())
    assert psi[5 - 2] > 0 and psi[2] > 0 and psi[6] > 0  # towards +x, turning +z, widening


# Eqs. 5-7 against values derived by hand from the paper (not from either implementation): both the compiled
# law the nodes run (TaskController.command) and the readable one (reference.task_command).
GAINS = TaskGains(1.5, 2.0, 0.7, 3.0)  # orientation, position, width, K_E [1/s]: distinct, so a swap shows


def _both_laws(ctl, R_l, p_l, R_r, p_r, desired, ff=None):
    return ctl.command(R_l, p_l, R_r, p_r, desired, ff), reference.task_command(ctl, R_l, p_l, R_r, p_r, desired, ff)


def _quat(R):
    """Scalar-first unit quaternion of a rotation matrix (3, 3), by scipy."""
    return Rotation.from_matrix(R).as_quat(scalar_first=True)


def _half_sine(R_error):
    """e_0 e_v of the error quaternion of the rotation R_error (3, 3): cos(theta/2) sin(theta/2) k =
    sin(theta) k / 2, from scipy's axis-angle (3,)."""
    r = Rotation.from_matrix(R_error).as_rotvec()
    theta = float(np.linalg.norm(r))
    return 0.5 * math.sin(theta) * r / theta if theta > 0 else np.zeros(3)


def _hands(rng):
    """Random left and right hand positions (3,) about 0.3-0.6 m apart, their line far from vertical."""
    centre = np.array([0.8, 0.0, 0.9]) + rng.normal(scale=0.2, size=3)
    half = np.array([rng.normal(scale=0.1), rng.uniform(0.15, 0.3), rng.normal(scale=0.1)])
    return centre + half, centre - half


def _hand_frame(p_l, p_r):
    """R (3, 3) of eq. 1 written out: y from the right hand to the left, x = y x z_odom (horizontal), z = x x y."""
    y = (p_l - p_r) / np.linalg.norm(p_l - p_r)
    x = np.cross(y, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    return np.column_stack([x, y, np.cross(x, y)])


def test_eq5_is_the_gain_times_a_translation_and_width_error():
    """A desired frame shifted by d and widened by dw, not turned: [omega; v; w_dot] = [0; K_p d; K_w dw]
    (+ the feed-forward), the grippers move at v +- (w_dot / 2) y (eq. 6) and, held at their captured offsets,
    do not turn (eq. 7)."""
    rng = np.random.default_rng(21)
    ctl = TaskController(GAINS)
    for k in range(50):
        p_l, p_r = _hands(rng)
        R_l, R_r = Rotation.random(2, random_state=rng).as_matrix()
        ctl.capture(R_l, R_r, p_l, p_r)
        R, p, w = _hand_frame(p_l, p_r), (p_l + p_r) / 2, float(np.linalg.norm(p_l - p_r))
        d, dw = rng.normal(scale=0.1, size=3), float(rng.normal(scale=0.05))
        ff = rng.normal(size=7) if k % 2 else np.zeros(7)
        expected = ff + np.concatenate([np.zeros(3), GAINS.position * d, [GAINS.width * dw]])
        for cmd in _both_laws(ctl, R_l, p_l, R_r, p_r, TaskFrame(p + d, _quat(R), w + dw), ff if k % 2 else None):
            np.testing.assert_allclose(cmd.task_velocity, expected, atol=1e-12)
            stretch = 0.5 * expected[6] * R[:, 1]
            turn = 0.5 * w * np.cross(ff[:3], R[:, 1])  # the feed-forward's turn moves the hands too
            np.testing.assert_allclose(cmd.v_left, expected[3:6] + turn + stretch, atol=1e-12)
            np.testing.assert_allclose(cmd.v_right, expected[3:6] - turn - stretch, atol=1e-12)
            np.testing.assert_allclose(cmd.omega_left, ff[:3], atol=1e-12)
            np.testing.assert_allclose(cmd.omega_right, ff[:3], atol=1e-12)
            assert cmd.position_error == pytest.approx(np.linalg.norm(d), abs=1e-12)
            assert cmd.width_error == pytest.approx(-dw, abs=1e-12) and cmd.orientation_error < 1e-7


def test_eq5_turns_at_half_the_gain_times_the_sine_of_the_rotation_error():
    """The current frame turned by theta about k from the desired one (e_q = q (x) conj(q^d) = [cos theta/2,
    sin theta/2 k]): omega = -K_o sin(theta) k / 2, the hands move at +-(w / 2) omega x y, and grippers at their
    captured offsets turn with the frame at -K_E sin(theta) k / 2."""
    rng = np.random.default_rng(22)
    ctl = TaskController(GAINS)
    for _ in range(50):
        p_l, p_r = _hands(rng)
        R_l, R_r = Rotation.random(2, random_state=rng).as_matrix()
        ctl.capture(R_l, R_r, p_l, p_r)
        R, p, w = _hand_frame(p_l, p_r), (p_l + p_r) / 2, float(np.linalg.norm(p_l - p_r))
        k = rng.normal(size=3)
        k /= np.linalg.norm(k)
        theta = float(rng.uniform(0.01, 3.1))
        R_d = Rotation.from_rotvec(-theta * k).as_matrix() @ R  # so that R = rot(k, theta) R_d
        omega = -GAINS.orientation * 0.5 * math.sin(theta) * k
        for cmd in _both_laws(ctl, R_l, p_l, R_r, p_r, TaskFrame(p, _quat(R_d), w)):
            np.testing.assert_allclose(cmd.task_velocity, np.concatenate([omega, np.zeros(4)]), atol=1e-12)
            np.testing.assert_allclose(cmd.v_left, 0.5 * w * np.cross(omega, R[:, 1]), atol=1e-12)
            np.testing.assert_allclose(cmd.v_right, -0.5 * w * np.cross(omega, R[:, 1]), atol=1e-12)
            for omega_gripper in (cmd.omega_left, cmd.omega_right):
                np.testing.assert_allclose(omega_gripper, -GAINS.keep_orientation * 0.5 * math.sin(theta) * k,
                                           atol=1e-12)
            assert cmd.orientation_error == pytest.approx(theta, abs=1e-9)


def test_eq7_holds_each_gripper_at_its_captured_offset():
    """Offsets captured from one pose (R_RtRl = R_t^T R_l), then any gripper orientations and desired frame:
    omega_l = omega_ff - K_E e_0 e_v of R_l (R_d R_RtRl)^T, the rotation from where eq. 7 wants the gripper to
    where it is; the same for the right with its own offset."""
    rng = np.random.default_rng(23)
    ctl = TaskController(GAINS)
    for k in range(100):
        p_l, p_r = _hands(rng)
        R_l0, R_r0 = Rotation.random(2, random_state=rng).as_matrix()
        ctl.capture(R_l0, R_r0, p_l, p_r)
        R_t = _hand_frame(p_l, p_r)
        offsets = (R_t.T @ R_l0, R_t.T @ R_r0)
        p_l, p_r = _hands(rng)  # elsewhere now, turned any way
        R_l, R_r = Rotation.random(2, random_state=rng).as_matrix()
        R_d = Rotation.random(random_state=rng).as_matrix()
        desired = TaskFrame(rng.normal(size=3), _quat(R_d), float(rng.uniform(0.2, 0.6)))
        ff = rng.normal(size=7) if k % 2 else np.zeros(7)
        for cmd in _both_laws(ctl, R_l, p_l, R_r, p_r, desired, ff if k % 2 else None):
            for omega, R_g, R_off in ((cmd.omega_left, R_l, offsets[0]), (cmd.omega_right, R_r, offsets[1])):
                expected = ff[:3] - GAINS.keep_orientation * _half_sine(R_g @ (R_d @ R_off).T)
                np.testing.assert_allclose(omega, expected, atol=1e-12)


def _errors(p_l, R_l, p_r, R_r, desired_R, desired_p, desired_w, offsets):
    """The errors eqs. 5 and 7 drive down: position (3,) [m], width [m], the task frame's angle from the desired
    one [rad], and each gripper's angle from where eq. 7 wants it [rad]; angles by scipy."""
    R = _hand_frame(p_l, p_r)
    angle = Rotation.from_matrix(R @ desired_R.T).magnitude()
    grippers = [Rotation.from_matrix(R_g @ (desired_R @ R_off).T).magnitude()
                for R_g, R_off in ((R_l, offsets[0]), (R_r, offsets[1]))]
    return (p_l + p_r) / 2 - desired_p, float(np.linalg.norm(p_l - p_r)) - desired_w, angle, grippers


def test_the_commanded_velocities_reduce_the_errors_at_their_gains():
    """Hands and grippers moved along the command for +-dt: the position and width errors change at -K e,
    the frame's angle at -K_o sin(theta) / 2 and each gripper's at -K_E sin(theta_g) / 2 (central differences).
    Level hands and a turn about an axis normal to the hand line, so that eq. 1's frame can follow it."""
    rng = np.random.default_rng(24)
    ctl = TaskController(GAINS)
    p_l, p_r = np.array([0.8, 0.2, 0.85]), np.array([0.8, -0.2, 0.85])
    R_l0, R_r0 = Rotation.random(2, random_state=rng).as_matrix()
    ctl.capture(R_l0, R_r0, p_l, p_r)
    offsets = (R_l0, R_r0)  # the frame of level hands along odom's y is the identity
    for axis, theta in (([0.0, 0.0, 1.0], 0.4), ([1.0, 0.0, 0.0], 0.3), ([0.6, 0.0, 0.8], 0.7)):
        R_d = Rotation.from_rotvec(-theta * np.array(axis)).as_matrix()
        p_d, w_d = np.array([0.9, -0.05, 0.8]), 0.5
        R_l = Rotation.from_rotvec(rng.normal(scale=0.3, size=3)).as_matrix() @ R_l0  # off their offsets
        R_r = Rotation.from_rotvec(rng.normal(scale=0.3, size=3)).as_matrix() @ R_r0
        cmd = ctl.command(R_l, p_l, R_r, p_r, TaskFrame(p_d, _quat(R_d), w_d))
        e_p, e_w, angle, grippers = _errors(p_l, R_l, p_r, R_r, R_d, p_d, w_d, offsets)
        dt = 1e-5
        later, earlier = (_errors(p_l + s * cmd.v_left, Rotation.from_rotvec(s * cmd.omega_left).as_matrix() @ R_l,
                                  p_r + s * cmd.v_right, Rotation.from_rotvec(s * cmd.omega_right).as_matrix() @ R_r,
                                  R_d, p_d, w_d, offsets) for s in (dt, -dt))
        rates = [(a - b) / (2 * dt) for a, b in zip(later[:3], earlier[:3])]
        np.testing.assert_allclose(rates[0], -GAINS.position * e_p, atol=1e-8)
        assert rates[1] == pytest.approx(-GAINS.width * e_w, abs=1e-8)
        assert angle == pytest.approx(theta, abs=1e-12)
        assert rates[2] == pytest.approx(-GAINS.orientation * 0.5 * math.sin(angle), abs=1e-8)
        for g in range(2):
            rate = (later[3][g] - earlier[3][g]) / (2 * dt)
            assert rate == pytest.approx(-GAINS.keep_orientation * 0.5 * math.sin(grippers[g]), abs=1e-8)


def _controller():
    c = WholeBodyController()
    q = np.array(CARRY_ARMS)
    c.capture(q, (0.0, 0.0, 0.0))
    return c, q


def _rollout(c, q, base, target, seconds, dt=0.01):
    log = []
    for k in range(int(seconds / dt)):
        tick = c.tick(q, (base.x, base.y, base.theta), target(k * dt))
        u = tick.result.u
        assert np.all(np.abs(u[:14]) <= c.kin.velocity + 1e-9) and abs(u[14]) <= 1.0 + 1e-9
        q = q + u[:14] * dt
        assert np.all(q >= c.kin.lower - 1e-9) and np.all(q <= c.kin.upper + 1e-9), "a joint limit was crossed"
        base = integrate(base, u[14], u[15], dt)
        log.append((tick.command.position_error, tick.command.orientation_error, abs(tick.command.width_error), u))
    return q, base, log


def test_static_target_converges_monotonically():
    c, q = _controller()
    (_, p_l, _), (_, p_r, _) = c.kin.grippers(q, (0, 0, 0))
    f = task_frame(p_l, p_r)
    target = TaskFrame(f.p + [0.05, 0.03, 0.04], rox.R2q(rox.rot([0, 0, 1], 0.1)), f.w + 0.03)
    _, _, log = _rollout(c, q, Pose2D(), lambda t: target, 15.0)
    pos = [e[0] for e in log]
    assert all(b <= a + 1e-9 for a, b in zip(pos, pos[1:])), "position error not monotone"
    assert pos[-1] < 1e-3 and math.degrees(log[-1][1]) < 0.5 and log[-1][2] < 1e-3


def test_base_leads_straight_ahead_and_arms_engage_sideways():
    c, q = _controller()
    (_, p_l, _), (_, p_r, _) = c.kin.grippers(q, (0, 0, 0))
    f = task_frame(p_l, p_r)
    def ahead(t):
        return TaskFrame(f.p + [0.25 * t, 0.0, 0.0], f.quat_wxyz, f.w)
    _, _, log = _rollout(c, q, Pose2D(), ahead, 6.0)
    u = log[-1][3]
    assert u[14] > 0.2 and np.max(np.abs(u[:14])) < 0.1  # the base moves the task; arms nearly still
    c, q = _controller()
    def sideways(t):
        return TaskFrame(f.p + [0.0, 0.15, 0.0], f.quat_wxyz, f.w)
    _, _, log = _rollout(c, q, Pose2D(), sideways, 3.0)
    arm_motion = max(np.max(np.abs(e[3][:14])) for e in log)
    assert arm_motion > 0.1 and log[-1][0] < 0.02  # the arms reach where the base cannot slide


def test_joint_limit_is_held():
    c, q = _controller()
    (_, p_l, _), (_, p_r, _) = c.kin.grippers(q, (0, 0, 0))
    f = task_frame(p_l, p_r)
    # far up and wide: unreachable by the arms alone within their limits
    target = TaskFrame(f.p + [0.0, 0.0, 0.8], f.quat_wxyz, f.w + 0.8)
    q_end, _, log = _rollout(c, q, Pose2D(), lambda t: target, 5.0)
    margin = np.min(np.minimum(q_end - c.kin.lower, c.kin.upper - q_end))
    assert margin >= 0.0 and margin < 0.2  # pressed against a limit, not across it


def test_null_projector_matches_the_svd_basis():
    from bow_cloth_control.wholebody_qp import null_projector, null_space
    for _ in range(50):
        M = RNG.normal(size=(14, 16))
        N = null_space(M)
        np.testing.assert_allclose(null_projector(M), N @ N.T, atol=1e-8)


def test_a_qp_holding_nan_or_inf_is_refused_without_solving():
    from bow_cloth_control.wholebody_qp import QpError, build_qp

    c, _ = _controller()
    q, base = np.array(CARRY_ARMS), (0.0, 0.0, 0.0)
    c.capture(q, base)
    grippers, cmd = c.tick_task(q, base, task_frame(*[g[1] for g in c.kin.grippers(q, base)]))
    for field, value in (("g", math.nan), ("H", math.inf), ("C", -math.inf), ("b", math.nan)):
        problem = build_qp(grippers, q, c.q_nominal, c.T_odom_torso(base), cmd, c.limits, c.weights)
        getattr(problem, field).flat[3] = value
        failures = c.solver.failures
        with pytest.raises(QpError, match="NaN or inf"):
            c.solver.solve(problem)
        assert c.solver.failures == failures + 1


def test_the_give_up_rule_latches_after_its_hold_and_lets_go_below_half():
    rule = GiveUpRule(0.35, 45.0, 1.0)
    assert not rule.update(0.0, 0.36, 0.0)  # beyond, from t = 0
    assert not rule.update(0.99, 0.10, math.radians(46.0)) and rule.since == 0.0  # beyond by orientation too
    assert rule.update(1.0, 0.36, 0.0) and "cannot follow" in rule.reason
    assert rule.update(5.0, 0.20, 0.0)  # latched: 0.20 m is above half the limit
    assert not rule.update(5.01, 0.17, math.radians(20.0)) and rule.released and not rule.reason
    assert not rule.update(5.02, 0.36, 0.0) and not rule.released  # beyond again: a new hold starts
    assert not rule.update(5.5, 0.34, 0.0) and rule.since is None  # within: the hold restarts
