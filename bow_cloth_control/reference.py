"""Readable numpy versions of the compiled kernels: the references the tests hold them to.

The nodes never call these. :mod:`bow_cloth_control.compiled` runs the same arithmetic as loops (the
per-tick cost of numpy on 3-vectors is many times the arithmetic); these say it the way the paper writes it.

- :func:`fk_jacobian`, :func:`points_jacobians`: one arm's product-of-exponentials walk (the compiled
  :func:`~bow_cloth_control.compiled.bow_kinematics`; these in turn are checked against general-robotics-toolbox);
- :func:`task_velocity` (eq. 5), :func:`gripper_velocities` (eq. 6) and :func:`task_command` (eqs. 5-7 with the
  grippers' orientation terms; the compiled :func:`~bow_cloth_control.compiled.task_command`).
"""
from __future__ import annotations

import numpy as np

from bow_cloth_control.kinematics import ArmChain
from bow_cloth_control.quaternions import R2q, quat_angle, quat_conj, quat_error_term, quat_multiply
from bow_cloth_control.task_controller import TaskCommand, TaskController, TaskGains
from bow_cloth_control.task_frame import TaskFrame, task_frame

_I3 = np.eye(3)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def walk(chain: ArmChain, q: np.ndarray):
    """Down the chain for joints q (..., n): every joint's axis and origin (..., n, 3) in the torso frame,
    and the last frame (R (..., 3, 3), p (..., 3))."""
    q = np.asarray(q, dtype=float)
    rot = _I3 + np.sin(q)[..., None, None] * chain.K + (1.0 - np.cos(q))[..., None, None] * chain.K2
    batch = q.shape[:-1]
    R = np.broadcast_to(_I3, batch + (3, 3))
    p = chain.Pt[..., 0, :]
    frames, origins = np.empty(batch + (chain.n, 3, 3)), np.empty(batch + (chain.n, 3))
    for i in range(chain.n):
        frames[..., i, :, :] = R  # frame before joint i: its axis is R h_i
        origins[..., i, :] = p
        R = R @ rot[..., i, :, :]
        p = p + (R @ chain.Pt[..., i + 1, :, None])[..., 0]
    return (frames @ chain.Ht[..., None])[..., 0], origins, R, p


def tool_point(chain: ArmChain, R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The tool point (..., 3) from the last frame of a walk."""
    return p + (R @ chain.p_tool[..., None])[..., 0]


def fk_jacobian(chain: ArmChain, q: np.ndarray):
    """(R (3, 3), p (3,), J (6, n)) of the tool in the torso frame, J in the paper's [omega; v] order: the same
    as ``rox.fwdkin`` / ``rox.robotjacobian`` (stacked chains: a leading arm axis on q and on each output)."""
    axes, origins, R, p = walk(chain, q)
    p_tool = tool_point(chain, R, p)
    J = np.empty(p.shape[:-1] + (6, chain.n))
    J[..., :3, :] = np.swapaxes(axes, -1, -2)
    J[..., 3:, :] = np.swapaxes(cross(axes, p_tool[..., None, :] - origins), -1, -2)
    return R @ chain.R_tool, p_tool, J


def points_jacobians(chain: ArmChain, q: np.ndarray, joints) -> tuple[np.ndarray, np.ndarray]:
    """The origins of the given joints (indices) and the tool point, (..., k + 1, 3) in the torso frame, with
    their linear Jacobians (..., k + 1, 3, n): the arm's skeleton, for clearance constraints."""
    axes, origins, R, p = walk(chain, q)
    points = np.concatenate([origins[..., list(joints), :], tool_point(chain, R, p)[..., None, :]], axis=-2)
    idx = np.array(list(joints) + [chain.n])
    # column j of point k: axis_j x (x_k - o_j), for the joints before the point only
    J = cross(axes[..., None, :, :], points[..., :, None, :] - origins[..., None, :, :])  # (..., k, n, 3)
    J *= (np.arange(chain.n)[None, :] < idx[:, None])[:, :, None]
    return points, np.swapaxes(J, -1, -2)


def task_velocity(current: TaskFrame, desired: TaskFrame, gains: TaskGains,
                  feed_forward: np.ndarray | None = None) -> np.ndarray:
    """Eq. 5: (7,) [omega (3), v (3), w_dot], plus the desired frame's velocity (7,) if given."""
    e = quat_multiply(current.quat_wxyz, quat_conj(desired.quat_wxyz))
    u = -np.concatenate([gains.orientation * quat_error_term(e), gains.position * (current.p - desired.p),
                         [gains.width * (current.w - desired.w)]])
    return u if feed_forward is None else u + feed_forward


def gripper_velocities(frame: TaskFrame, psi_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 6: (v_Rl^d, v_Rr^d) (3,) each from the task velocity (7,)."""
    y0, y1, y2 = frame.R[:, 1].tolist()
    o0, o1, o2, _, _, _, w_dot = np.asarray(psi_dot, dtype=float).tolist()
    k = 0.5 * frame.w
    # (w / 2) y x omega: the hands' velocities from the frame's turn; (w_dot / 2) y: from its stretch
    d = np.array([k * (y1 * o2 - y2 * o1) - 0.5 * w_dot * y0, k * (y2 * o0 - y0 * o2) - 0.5 * w_dot * y1,
                  k * (y0 * o1 - y1 * o0) - 0.5 * w_dot * y2])
    v = psi_dot[3:6]
    return v - d, v + d


def task_command(controller: TaskController, R_left, p_left, R_right, p_right, desired: TaskFrame,
                 feed_forward: np.ndarray | None = None) -> TaskCommand:
    """:meth:`TaskController.command` (eqs. 5-7) composed of :func:`task_velocity` and
    :func:`gripper_velocities`, with the controller's captured orientation offsets."""
    if not controller.ready:
        raise RuntimeError("capture() the gripper orientation offsets first")
    current = task_frame(p_left, p_right)
    psi_dot = task_velocity(current, desired, controller.gains, feed_forward)
    omega_ff = np.zeros(3) if feed_forward is None else feed_forward[:3]
    v_left, v_right = gripper_velocities(current, psi_dot)
    q_d_inv = quat_conj(desired.quat_wxyz)
    omegas = []
    for R, q_off in ((R_left, controller.q_t_left), (R_right, controller.q_t_right)):
        e = quat_multiply(quat_multiply(R2q(R), quat_conj(q_off)), q_d_inv)
        omegas.append(omega_ff - controller.gains.keep_orientation * quat_error_term(e))
    angle = quat_angle(current.quat_wxyz, desired.quat_wxyz)
    return TaskCommand(v_left, v_right, omegas[0], omegas[1], psi_dot,
                       float(np.linalg.norm(current.p - desired.p)), angle, float(current.w - desired.w))
