"""Task controller (eqs. 5-7) and whole-body QP (eqs. 8-11): exactness, limits, closed-loop behaviour."""
import math

import general_robotics_toolbox as rox
import numpy as np
import pytest

from bow_cloth_control.controller import WholeBodyController
from bow_cloth_control.quaternions import R2q, q2R, quat_multiply
from bow_cloth_control.reference import gripper_velocities, task_velocity
from bow_cloth_control.task_controller import TaskGains
from bow_cloth_control.task_frame import TaskFrame, task_frame
from bow_cloth_control.wholebody_qp import QpProblem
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


def _controller():
    c = WholeBodyController()
    q = np.array(CARRY_ARMS)
    c.capture(q, (0.0, 0.0, 0.0))
    return c, q


def _kkt_exact(p: QpProblem, z: np.ndarray, tol: float = 1e-7):
    """The exact optimum for the active set proxsuite found: the KKT linear system with the active rows as
    equalities; returns x and whether it is a certified optimum (feasible, multipliers of the right sign)."""
    active_lo = z < -tol
    active_hi = z > tol
    rows = np.flatnonzero(active_lo | active_hi)
    A = np.vstack([p.A, p.C[rows]])
    b = np.concatenate([p.b, np.where(active_lo[rows], p.l[rows], p.u[rows])])
    n, m = 16, len(b)
    K = np.block([[p.H, A.T], [A, np.zeros((m, m))]])
    rhs = np.concatenate([-p.g, b])
    try:
        sol = np.linalg.solve(K, rhs)
    except np.linalg.LinAlgError:  # dependent active rows (two sight rows alike): x is still unique
        sol = np.linalg.lstsq(K, rhs, rcond=None)[0]
        if np.max(np.abs(K @ sol - rhs)) > 1e-9:
            return sol[:16], False
    x, lam = sol[:n], sol[n:]
    Cx = p.C @ x
    feasible = np.all(Cx >= p.l - 1e-7) and np.all(Cx <= p.u + 1e-7)
    mult = lam[len(p.b):]
    # H x + g + A^T lam = 0: an active lower bound has lam <= 0, an active upper bound lam >= 0
    signs = np.all(np.where(active_lo[rows], mult <= 1e-7, mult >= -1e-7))
    return x, bool(feasible and signs)


def test_qp_solution_equals_an_exact_kkt_solve_over_random_states():
    c, _ = _controller()
    worst, certified = 0.0, 0
    carry = np.array(CARRY_ARMS)
    for _ in range(300):  # around the carry pose, where the robot works (some states at joint limits)
        q = np.clip(carry + RNG.normal(scale=0.5, size=14), c.kin.lower, c.kin.upper)
        base = (RNG.uniform(-1, 1), RNG.uniform(-1, 1), RNG.uniform(-3, 3))
        c.capture(q, base)
        (_, p_l, _), (_, p_r, _) = c.kin.grippers(q, base)
        f = task_frame(p_l, p_r)
        desired = TaskFrame(f.p + RNG.normal(scale=0.1, size=3), rox.R2q(rox.rot(_unit(), RNG.normal(scale=0.2)) @ f.R),
                            f.w + RNG.normal(scale=0.05))
        from bow_cloth_control.wholebody_qp import build_qp
        grippers, cmd = c.tick_task(q, base, desired)
        hands = np.array(desired.hands()) + desired.R[:, 0] * RNG.uniform(0.3, 0.8)  # the person, ahead
        sight = c.sight(q, base, hands) if RNG.random() < 0.5 else None  # with and without the sight rows
        problem = build_qp(grippers, q, c.q_nominal, c.T_odom_torso(base), cmd, c.limits, c.weights, sight)
        result = c.solver.solve(problem)
        # the constraints always hold
        Cu = problem.C @ result.u
        assert np.all(Cu >= problem.l - 1e-6) and np.all(Cu <= problem.u + 1e-6)
        if result.status != "solved":
            continue
        np.testing.assert_allclose(problem.A @ result.u, problem.b, atol=1e-6)
        x, ok = _kkt_exact(problem, result.z)
        if ok:
            certified += 1
            worst = max(worst, float(np.max(np.abs(x - result.u))))
    print(f"{certified} of 300 certified, worst {worst:.1e}")
    assert certified >= 250, f"only {certified} of 300 solutions certified by KKT"
    assert worst <= 1e-6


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
