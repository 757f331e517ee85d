"""The compiled hot path (bow_cloth_control/compiled.py) against independent computations: the arms'
walk against the readable numpy chain (itself checked against general-robotics-toolbox in
test_kinematics), and the QP's self-collision rows against finite differences of the distances they
guard (the joint-limit rows and the QP's solutions in test_wholebody_qp, the task law in test_controller, the
line-of-sight rows in test_line_of_sight)."""
import numpy as np

from bow_cloth_control import reference
from bow_cloth_control.controller import WholeBodyController
from bow_cloth_control.kinematics import SKELETON_JOINTS, BowKinematics, planar_transform
from bow_cloth_control.task_controller import TaskCommand
from bow_cloth_control.wholebody_qp import N_U, ROW_NAMES, build_qp
from bow_sim_bridge.fake_bow_node import CARRY_ARMS
from bow_sim_bridge.unicycle import Pose2D, integrate

KIN = BowKinematics()


def test_compiled_walk_equals_the_numpy_chain():
    rng = np.random.default_rng(11)
    for _ in range(100):
        q = rng.uniform(KIN.lower, KIN.upper)
        base = tuple(rng.uniform(-3.0, 3.0, 3))
        T = planar_transform(*base) @ KIN.T_base_torso
        R0, p0 = T[:3, :3], T[:3, 3]
        skeletons = KIN.arm_skeletons(q, base)
        for k, (chain, (R, p, J)) in enumerate(zip((KIN.left, KIN.right), KIN.grippers(q, base))):
            qq = q[7 * k:7 * k + 7]
            R_t, p_t, J_t = reference.fk_jacobian(chain, qq)  # torso frame, [omega; v]
            np.testing.assert_allclose(R, R0 @ R_t, atol=1e-12)
            np.testing.assert_allclose(p, R0 @ p_t + p0, atol=1e-12)
            np.testing.assert_allclose(J[:3, 7 * k:7 * k + 7], R0 @ J_t[:3], atol=1e-12)
            np.testing.assert_allclose(J[3:, 7 * k:7 * k + 7], R0 @ J_t[3:], atol=1e-12)
            other = slice(7, 14) if k == 0 else slice(0, 7)
            assert not J[:, other].any()  # one arm does not move the other's gripper
            P, Jp = reference.points_jacobians(chain, qq, SKELETON_JOINTS)
            np.testing.assert_allclose(skeletons[k][0], P @ R0.T + p0, atol=1e-12)
            np.testing.assert_allclose(skeletons[k][1][:, :, 7 * k:7 * k + 7], R0 @ Jp, atol=1e-12)


def _moved(q, base, u, dt):
    b = integrate(Pose2D(*base), u[14], u[15], dt)
    return q + dt * u[:14], (b.x, b.y, b.theta)


def _clearances(c, q, base):
    """The distances the self-collision rows guard: per gripper x and z in the torso frame, the grippers' gap."""
    T = c.T_odom_torso(base)
    (_, p_l, _), (_, p_r, _) = c.kin.grippers(q, base)
    local = [T[:3, :3].T @ (p - T[:3, 3]) for p in (p_l, p_r)]
    return np.array([local[0][0], local[0][2], local[1][0], local[1][2], np.linalg.norm(p_l - p_r)])


def test_self_collision_rows_are_the_rates_of_their_distances():
    c = WholeBodyController()
    c.capture(np.array(CARRY_ARMS), (0.0, 0.0, 0.0))
    rows = [ROW_NAMES.index(n) for n in ("left gripper ahead of the torso", "left gripper above the chair",
                                         "right gripper ahead of the torso", "right gripper above the chair",
                                         "grippers apart")]
    bounds = [c.limits.torso_clearance, c.limits.chair_clearance] * 2 + [c.limits.gripper_clearance]
    rng = np.random.default_rng(12)
    zero = TaskCommand(*(np.zeros(3) for _ in range(4)), np.zeros(7), 0.0, 0.0, 0.0)
    for _ in range(50):
        q = np.clip(np.array(CARRY_ARMS) + 0.3 * rng.normal(size=14), c.kin.lower, c.kin.upper)
        base = tuple(rng.uniform(-2.0, 2.0, 3))
        p = build_qp(c.kin.grippers(q, base), q, c.q_nominal, c.T_odom_torso(base), zero, c.limits, c.weights)
        u, dt = rng.normal(size=N_U), 1e-6
        rate = (_clearances(c, *_moved(q, base, u, dt)) - _clearances(c, *_moved(q, base, u, -dt))) / (2 * dt)
        np.testing.assert_allclose(p.C[rows] @ u, rate, atol=1e-6)
        h = _clearances(c, q, base) - bounds  # the barrier: h_dot >= -gain h, capped at the recovery speed
        np.testing.assert_allclose(p.l[rows], np.minimum(-c.limits.collision_gain * h, c.limits.max_recovery),
                                   atol=1e-12)
        assert np.all(p.u[rows] >= 1e19)


def test_compiled_task_law_equals_the_readable_one():
    """Eqs. 5-7 as the nodes run them (compiled) against the module's own functions composed in Python."""
    import general_robotics_toolbox as rox
    import pytest

    from bow_cloth_control.task_controller import TaskController, TaskGains
    from bow_cloth_control.task_frame import TaskFrame, TaskFrameError

    rng = np.random.default_rng(13)
    ctl = TaskController(TaskGains(1.5, 2.0, 0.7, 3.0))
    q = np.array(CARRY_ARMS)
    (R_l, p_l, _), (R_r, p_r, _) = KIN.grippers(q, (0.0, 0.0, 0.0))
    ctl.capture(R_l, R_r, p_l, p_r)
    for k in range(200):
        qq = np.clip(q + 0.3 * rng.normal(size=14), KIN.lower, KIN.upper)
        (R_l, p_l, _), (R_r, p_r, _) = KIN.grippers(qq, tuple(rng.uniform(-1.0, 1.0, 3)))
        quat = rox.R2q(rox.rot(rng.normal(size=3) / 1.0, rng.uniform(-np.pi, np.pi)))
        desired = TaskFrame(rng.normal(size=3), quat, float(rng.uniform(0.2, 0.6)))
        ff = None if k % 2 else rng.normal(size=7)
        new = ctl.command(R_l, p_l, R_r, p_r, desired, ff)
        ref = reference.task_command(ctl, R_l, p_l, R_r, p_r, desired, ff)
        for name in ("v_left", "v_right", "omega_left", "omega_right", "task_velocity"):
            np.testing.assert_allclose(getattr(new, name), getattr(ref, name), atol=1e-12, err_msg=name)
        for name in ("position_error", "orientation_error", "width_error"):
            assert getattr(new, name) == pytest.approx(getattr(ref, name), abs=1e-12), name
    with pytest.raises(TaskFrameError, match="coincide"):
        ctl.command(R_l, p_l, R_r, p_l, desired)
    with pytest.raises(TaskFrameError, match="vertical"):
        ctl.command(R_l, p_l, R_r, p_l - [0.0, 0.0, 0.3], desired)
