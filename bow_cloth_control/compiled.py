"""The controller's hot path, compiled with numba: both arms' kinematics and the whole-body QP's build.

The step the two controller nodes run each tick is ~150 small array operations; in numpy each costs a
few microseconds of call overhead on 3-vectors and 3 x 3 matrices, far more than its arithmetic (the
step took ~900 us in numpy; a 100 Hz loop beside the rest of the graph needs a few hundred). Here the
same arithmetic is written as plain loops and
compiled once (``cache=True``: the machine code is kept beside this file, so only the first process
after an install pays the compile, ~20 s here); ``nogil=True`` lets the physics thread run meanwhile
when the graph shares one process.

These kernels are the implementation :class:`~bow_cloth_control.kinematics.BowKinematics` and
:func:`~bow_cloth_control.wholebody_qp.build_qp` call; the tests hold them to general-robotics-toolbox's
kinematics, finite differences, pybullet's link states, an exact KKT solve, and the readable numpy
versions in :mod:`bow_cloth_control.reference`.
"""
from __future__ import annotations

import functools
import math
import time

import numba
import numpy as np

from bow_cloth_control.interface import N_U

_jit = numba.njit(cache=True, nogil=True)


@_jit
def bow_kinematics(q, x, y, theta, Ht, K, K2, Pt, R_tool, p_tool, R_bt, p_bt, skeleton):
    """Both arms in odom for arm joints q (2, n) and the base pose (x, y, theta).

    Chains (leading axis the arm): joint axes Ht (2, n, 3), skew(h) K and K^2 (2, n, 3, 3), joint offsets
    Pt (2, n + 1, 3), tool R_tool (2, 3, 3), p_tool (2, 3); T_base_torso = (R_bt, p_bt); skeleton: the
    joints whose origins form the arm's skeleton (k,).

    Returns the grippers' R (2, 3, 3), p (2, 3), J (2, 6, 16) (rows [omega; v], u = [u_L, u_R, v, omega]),
    and the skeleton points (2, k + 1, 3) (the joints', then the tool point) with their linear Jacobians
    (2, k + 1, 3, 16)."""
    n = q.shape[1]
    ns = skeleton.shape[0]
    c, s = math.cos(theta), math.sin(theta)
    R0 = np.empty((3, 3))  # T_odom_torso = planar(x, y, theta) T_base_torso
    for j in range(3):
        R0[0, j] = c * R_bt[0, j] - s * R_bt[1, j]
        R0[1, j] = s * R_bt[0, j] + c * R_bt[1, j]
        R0[2, j] = R_bt[2, j]
    p0 = np.array([x + c * p_bt[0] - s * p_bt[1], y + s * p_bt[0] + c * p_bt[1], p_bt[2]])
    R_out = np.empty((2, 3, 3))
    p_out = np.empty((2, 3))
    J = np.zeros((2, 6, N_U))
    P_sk = np.empty((2, ns + 1, 3))
    J_sk = np.zeros((2, ns + 1, 3, N_U))
    axes = np.empty((n, 3))
    origins = np.empty((n, 3))
    R = np.empty((3, 3))
    Rn = np.empty((3, 3))
    rot = np.empty((3, 3))
    p = np.empty(3)
    tip = np.empty(3)
    for a in range(2):
        R[:, :] = R0
        for r in range(3):
            p[r] = p0[r] + R0[r, 0] * Pt[a, 0, 0] + R0[r, 1] * Pt[a, 0, 1] + R0[r, 2] * Pt[a, 0, 2]
        for i in range(n):  # the frame before joint i: its axis is R h_i, its origin p
            for r in range(3):
                axes[i, r] = R[r, 0] * Ht[a, i, 0] + R[r, 1] * Ht[a, i, 1] + R[r, 2] * Ht[a, i, 2]
                origins[i, r] = p[r]
            si, ci = math.sin(q[a, i]), 1.0 - math.cos(q[a, i])
            for r in range(3):
                for m in range(3):
                    rot[r, m] = (1.0 if r == m else 0.0) + si * K[a, i, r, m] + ci * K2[a, i, r, m]
            for r in range(3):
                for m in range(3):
                    Rn[r, m] = R[r, 0] * rot[0, m] + R[r, 1] * rot[1, m] + R[r, 2] * rot[2, m]
            R[:, :] = Rn
            for r in range(3):
                p[r] += R[r, 0] * Pt[a, i + 1, 0] + R[r, 1] * Pt[a, i + 1, 1] + R[r, 2] * Pt[a, i + 1, 2]
        for r in range(3):
            tip[r] = p[r] + R[r, 0] * p_tool[a, 0] + R[r, 1] * p_tool[a, 1] + R[r, 2] * p_tool[a, 2]
            for m in range(3):
                R_out[a, r, m] = R[r, 0] * R_tool[a, 0, m] + R[r, 1] * R_tool[a, 1, m] + R[r, 2] * R_tool[a, 2, m]
        p_out[a] = tip
        col = n * a
        for i in range(n):  # [omega; v] columns: h_i and h_i x (tip - o_i)
            hx, hy, hz = axes[i, 0], axes[i, 1], axes[i, 2]
            dx, dy, dz = tip[0] - origins[i, 0], tip[1] - origins[i, 1], tip[2] - origins[i, 2]
            J[a, 0, col + i], J[a, 1, col + i], J[a, 2, col + i] = hx, hy, hz
            J[a, 3, col + i] = hy * dz - hz * dy
            J[a, 4, col + i] = hz * dx - hx * dz
            J[a, 5, col + i] = hx * dy - hy * dx
        # the base (eq. 2): v moves every point along the heading, omega turns it about base_link's vertical
        J[a, 3, 14], J[a, 4, 14] = c, s
        J[a, 3, 15], J[a, 4, 15] = -(tip[1] - y), tip[0] - x
        J[a, 2, 15] = 1.0
        for k in range(ns + 1):  # the skeleton: joint origins, then the tool point
            last = skeleton[k] if k < ns else n
            if k < ns:
                P_sk[a, k] = origins[last]
            else:
                P_sk[a, k] = tip
            for i in range(last):  # only the joints before the point move it
                hx, hy, hz = axes[i, 0], axes[i, 1], axes[i, 2]
                dx = P_sk[a, k, 0] - origins[i, 0]
                dy = P_sk[a, k, 1] - origins[i, 1]
                dz = P_sk[a, k, 2] - origins[i, 2]
                J_sk[a, k, 0, col + i] = hy * dz - hz * dy
                J_sk[a, k, 1, col + i] = hz * dx - hx * dz
                J_sk[a, k, 2, col + i] = hx * dy - hy * dx
            J_sk[a, k, 0, 14], J_sk[a, k, 1, 14] = c, s
            J_sk[a, k, 0, 15], J_sk[a, k, 1, 15] = -(P_sk[a, k, 1] - y), P_sk[a, k, 0] - x
    return R_out, p_out, J, P_sk, J_sk


@_jit
def _clip01(v):
    return 0.0 if v < 0.0 else 1.0 if v > 1.0 else v


@_jit
def closest_params(a0, a1, b0, b1):
    """Parameters (s, t) in [0, 1] of the closest points a0 + s (a1 - a0), b0 + t (b1 - b0) of two segments
    (Ericson, Real-Time Collision Detection, 5.1.9); points (3,)."""
    x0, y0, z0 = a1[0] - a0[0], a1[1] - a0[1], a1[2] - a0[2]  # d1
    x1, y1, z1 = b1[0] - b0[0], b1[1] - b0[1], b1[2] - b0[2]  # d2
    xr, yr, zr = a0[0] - b0[0], a0[1] - b0[1], a0[2] - b0[2]  # r
    a, e, f = x0 * x0 + y0 * y0 + z0 * z0, x1 * x1 + y1 * y1 + z1 * z1, x1 * xr + y1 * yr + z1 * zr
    if a <= 1e-12 and e <= 1e-12:
        return 0.0, 0.0
    if a <= 1e-12:
        return 0.0, _clip01(f / e)
    cc = x0 * xr + y0 * yr + z0 * zr
    if e <= 1e-12:
        return _clip01(-cc / a), 0.0
    b = x0 * x1 + y0 * y1 + z0 * z1
    denom = a * e - b * b
    s = _clip01((b * f - cc * e) / denom) if denom > 1e-12 else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t, s = 0.0, _clip01(-cc / a)
    elif t > 1.0:
        t, s = 1.0, _clip01((b - cc) / a)
    return s, t


@_jit
def sight_rows(camera, J_camera, hands, P, J, n_segments, clearance, gain, max_recovery, unbounded):
    """The line-of-sight rows of eq. 11, row 2 arm + hand: the nearer of the arm's first ``n_segments``
    skeleton segments (P (2, k, 3), J (2, k, 3, 16)) to the camera's line to that hand (hands (2, 3)).
    Returns C (4, 16), l (4,), distances (4,); a row whose segment touches the line stays inactive."""
    C = np.zeros((4, N_U))
    lo = np.full(4, -unbounded)
    dist = np.full(4, np.inf)
    pt = np.empty(3)
    for arm in range(2):
        for hand in range(2):
            h = hands[hand]
            best, bk, bs, bt = np.inf, 0, 0.0, 0.0
            bd = np.zeros(3)
            for k in range(n_segments):
                si, ti = closest_params(P[arm, k], P[arm, k + 1], camera, h)
                for r in range(3):
                    pt[r] = P[arm, k, r] + si * (P[arm, k + 1, r] - P[arm, k, r]) - camera[r] - ti * (h[r] - camera[r])
                d = math.sqrt(pt[0] * pt[0] + pt[1] * pt[1] + pt[2] * pt[2])
                if d < best:
                    best, bk, bs, bt = d, k, si, ti
                    bd[:] = pt
            if best < 1e-9:  # on the line: no direction to push in; the neighbouring ticks have one
                continue
            row = 2 * arm + hand
            for col in range(N_U):  # n . (the arm point's Jacobian - the sight line point's)
                acc = 0.0
                for r in range(3):
                    m = (1.0 - bs) * J[arm, bk, r, col] + bs * J[arm, bk + 1, r, col] - (1.0 - bt) * J_camera[r, col]
                    acc += bd[r] / best * m
                C[row, col] = acc
            lo[row] = min(-gain * (best - clearance), max_recovery)
            dist[row] = best
    return C, lo, dist


@_jit
def person_rows(hands, P, J, x, y, theta, keep_out, clearance, behind, gain, max_recovery, min_gain, unbounded):
    """The person's rows (:func:`bow_cloth_control.wholebody_qp.person_rows` says what they are): hands (2, 3)
    left, right; the arms' skeletons P (2, 4, 3) with their Jacobians J (2, 4, 3, 16); the base pose x, y [m],
    theta [rad]. A clearance of 0 leaves its rows out. Returns C (7, 16), l (7,)."""
    C = np.zeros((7, N_U))
    lo = np.full(7, -unbounded)
    mx, my = 0.5 * (hands[0, 0] + hands[1, 0]), 0.5 * (hands[0, 1] + hands[1, 1])
    lx, ly = hands[0, 0] - hands[1, 0], hands[0, 1] - hands[1, 1]  # right to left hand
    n = max(math.sqrt(lx * lx + ly * ly), 1e-9)
    ox, oy = ly / n, -lx / n  # eq. 1's x, out of the person's front
    if keep_out > 0.0:
        dx, dy = x - mx, y - my
        dist = math.sqrt(dx * dx + dy * dy)
        if dist > 1e-9:  # d(dist)/dt = (d / dist) . (cos, sin) v
            r = (dx * math.cos(theta) + dy * math.sin(theta)) / dist
            if abs(r) >= min_gain:
                C[0, 14] = r
                lo[0] = min(-gain * (dist - keep_out), max_recovery * abs(r))
    if clearance > 0.0:
        cx, cy = mx - behind * ox, my - behind * oy  # the body axis
        for arm in range(2):
            for i in range(3):
                ax, ay = P[arm, i, 0], P[arm, i, 1]
                bx, by = P[arm, i + 1, 0] - ax, P[arm, i + 1, 1] - ay
                t = min(max(((cx - ax) * bx + (cy - ay) * by) / max(bx * bx + by * by, 1e-12), 0.0), 1.0)
                dx, dy = ax + t * bx - cx, ay + t * by - cy
                dist = math.sqrt(dx * dx + dy * dy)
                if dist <= 1e-9:
                    continue
                k = 1 + 3 * arm + i
                norm2 = 0.0
                for col in range(N_U):  # (d / dist) . the nearest point's plan-view Jacobian
                    jx = J[arm, i, 0, col] + t * (J[arm, i + 1, 0, col] - J[arm, i, 0, col])
                    jy = J[arm, i, 1, col] + t * (J[arm, i + 1, 1, col] - J[arm, i, 1, col])
                    C[k, col] = (dx * jx + dy * jy) / dist
                    norm2 += C[k, col] * C[k, col]
                g = math.sqrt(norm2)
                if g >= min_gain:
                    lo[k] = min(-gain * (dist - clearance), max_recovery * g)
                else:
                    C[k, :] = 0.0
    return C, lo


@_jit
def null_projector(M, damping):
    """N N^T (n, n), the orthogonal projector onto the null space of M (m, n), as I - M^T (M M^T + d I)^-1 M."""
    MMt = M @ M.T
    for i in range(MMt.shape[0]):
        MMt[i, i] += damping
    return np.eye(M.shape[1]) - M.T @ np.linalg.solve(MMt, M)


@_jit
def build_qp(J_l, J_r, p_l, p_r, q, q_nominal, R0, p0, v_T, regulariser, internal, posture_gain, joints, scalars,
             has_sight, camera, J_camera, hands, P_sk, J_sk, n_segments, unbounded):
    """The arrays of :func:`bow_cloth_control.wholebody_qp.build_qp` (see its module text for the terms):
    H (16, 16), g (16,), A = J_E (6, 16), C (25, 16), l, u (25,), and the line-of-sight distances (4,).

    ``joints`` (3, 14): lower and upper limits [rad] and velocity limits [rad/s]; ``scalars``: the QpLimits
    fields of :data:`bow_cloth_control.wholebody_qp.LIMIT_SCALARS`, then the sight band; the line of sight
    (camera, J_camera, hands, skeleton points and Jacobians, as :func:`sight_rows`) only if ``has_sight``."""
    joint_lower, joint_upper, joint_velocity = joints[0], joints[1], joints[2]
    base_linear, base_angular, joint_margin, barrier_gain = scalars[0], scalars[1], scalars[2], scalars[3]
    torso_clearance, chair_clearance, gripper_clearance = scalars[4], scalars[5], scalars[6]
    collision_gain, max_recovery, sight_clearance, sight_band = scalars[7], scalars[8], scalars[9], scalars[10]
    if has_sight:
        C_s, l_s, d_s = sight_rows(camera, J_camera, hands, P_sk, J_sk, n_segments, sight_clearance,
                                   collision_gain, max_recovery, unbounded)
    else:
        C_s, l_s, d_s = np.zeros((4, N_U)), np.full(4, -unbounded), np.full(4, np.inf)
    M = np.empty((14, N_U))  # [J_T; J_E; C_base]
    M[0:3], M[3:6], M[6:9], M[9:12] = J_l[3:], J_r[3:], J_l[:3], J_r[:3]
    M[12:] = 0.0
    M[12, 14] = M[13, 15] = 1.0
    NNt = null_projector(M, 1e-10)
    u_post = np.zeros(N_U)
    for i in range(14):
        u_post[i] = posture_gain * (q_nominal[i] - q[i])
    for row in range(C_s.shape[0]):  # the posture never pulls an arm towards a sight line it is near
        if not d_s[row] < sight_clearance + sight_band:
            continue
        toward, norm2 = 0.0, 0.0
        for i in range(14):
            toward += C_s[row, i] * u_post[i]
            norm2 += C_s[row, i] * C_s[row, i]
        if toward < 0.0 and norm2 > 1e-12:
            for i in range(14):
                u_post[i] -= toward / norm2 * C_s[row, i]
    J_T = M[:6]
    H = J_T.T @ J_T + internal * NNt
    for i in range(N_U):
        H[i, i] += regulariser[i]
    g = -(J_T.T @ v_T) - internal * (NNt @ u_post)
    n_in = N_U + 5 + C_s.shape[0]
    C = np.zeros((n_in, N_U))
    lower, upper = np.empty(n_in), np.full(n_in, unbounded)
    for i in range(N_U):
        C[i, i] = 1.0
    for i in range(14):  # joint limits as barriers within the velocity limits: inside the margin, push out
        vmax = joint_velocity[i]
        lo = min(max(-vmax, -barrier_gain * (q[i] - joint_lower[i] - joint_margin)), vmax)
        hi = max(min(vmax, barrier_gain * (joint_upper[i] - joint_margin - q[i])), -vmax)
        if lo > hi:
            lo = hi = 0.5 * (lo + hi)
        lower[i], upper[i] = lo, hi
    lower[14], upper[14], lower[15], upper[15] = -base_linear, base_linear, -base_angular, base_angular
    # self-collision margins in the torso frame (base motion moves torso and grippers together): each
    # gripper's x ahead of the torso and z above the chair
    for k in range(2):
        pk = p_l if k == 0 else p_r
        for j in range(2):
            axis, bound = (0, torso_clearance) if j == 0 else (2, chair_clearance)
            row = N_U + 2 * k + j
            h = 0.0
            for r in range(3):
                h += R0[r, axis] * (pk[r] - p0[r])
            for col in range(14):
                acc = 0.0
                for r in range(3):
                    acc += R0[r, axis] * M[3 * k + r, col]
                C[row, col] = acc
            lower[row] = min(-collision_gain * (h - bound), max_recovery)
    d = p_l - p_r
    dist = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    scale = 1.0 / max(dist, 1e-9)
    for col in range(N_U):
        acc = 0.0
        for r in range(3):
            acc += d[r] * scale * (J_l[3 + r, col] - J_r[3 + r, col])
        C[N_U + 4, col] = acc
    lower[N_U + 4] = min(-collision_gain * (dist - gripper_clearance), max_recovery)
    C[N_U + 5:] = C_s
    lower[N_U + 5:] = l_s
    A = np.empty((6, N_U))
    A[:3], A[3:] = J_l[:3], J_r[:3]
    return H, g, A, C, lower, upper, d_s


@_jit
def all_finite(H, A, C, g, b, lo, up):
    """Whether every entry of the QP's arrays is finite (no NaN, no inf; proxsuite's "no bound" is 1e20)."""
    for X in (H, A, C):
        for v in X.ravel():
            if not math.isfinite(v):
                return False
    for x in (g, b, lo, up):
        for v in x:
            if not math.isfinite(v):
                return False
    return True


@_jit
def violation(C, lo, up, A, b, x, with_equality):
    """The largest violation of l <= C x <= u (and of A x = b if asked) [the rows' units], 0 if none."""
    worst = 0.0
    for i in range(C.shape[0]):
        v = 0.0
        for j in range(C.shape[1]):
            v += C[i, j] * x[j]
        worst = max(worst, lo[i] - v, v - up[i])
    if with_equality:
        for i in range(A.shape[0]):
            v = -b[i]
            for j in range(A.shape[1]):
                v += A[i, j] * x[j]
            worst = max(worst, abs(v))
    return worst


@_jit
def hand_frame(p_left, p_right, min_horizontal):
    """R_OX_t of eq. 1 (3, 3) from two hand (or gripper) positions (3,), and a status: 0 ok, 1 the hands
    coincide or are not finite, 2 the line between them is vertical (no outward axis)."""
    px, py, pz = p_left[0] - p_right[0], p_left[1] - p_right[1], p_left[2] - p_right[2]  # p_rl
    w = math.sqrt(px * px + py * py + pz * pz)
    R = np.zeros((3, 3))
    if not math.isfinite(w) or w < 1e-9:
        return R, 1
    h = math.hypot(px, py)  # |p_rl x z|
    if h < min_horizontal * w:
        return R, 2
    x0, x1 = py / h, -px / h  # x = p_rl x z / |p_rl x z| (x2 = 0)
    y0, y1, y2 = px / w, py / w, pz / w  # y = p_rl / |p_rl|
    R[0, 0], R[0, 1], R[0, 2] = x0, y0, x1 * y2  # z = x cross y
    R[1, 0], R[1, 1], R[1, 2] = x1, y1, -x0 * y2
    R[2, 0], R[2, 1], R[2, 2] = 0.0, y2, x0 * y1 - x1 * y0
    return R, 0


@_jit
def R2q(R):
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method), scalar part >= 0."""
    m00, m11, m22 = R[0, 0], R[1, 1], R[2, 2]
    tr = m00 + m11 + m22
    q = np.empty(4)
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q[0], q[1], q[2], q[3] = 0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q[0], q[1], q[2], q[3] = (R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q[0], q[1], q[2], q[3] = (R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q[0], q[1], q[2], q[3] = (R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s
    if q[0] < 0:
        q *= -1.0
    return q


@_jit
def _qmul_conj(a, b):
    """a (x) conj(b), scalar-first."""
    a0, a1, a2, a3 = a[0], a[1], a[2], a[3]
    b0, b1, b2, b3 = b[0], -b[1], -b[2], -b[3]
    return np.array([a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
                     a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1, a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0])


@_jit
def task_command(p_l, R_l, p_r, R_r, p_d, q_d, w_d, q_t_left, q_t_right, gains, feed_forward, min_horizontal):
    """Eqs. 5-7 (the readable version: :func:`bow_cloth_control.reference.task_command`).

    The grippers' poses; the desired frame (p_d, q_d, w_d); the captured offsets q_RtRl, q_RtRr; gains
    (K_orientation, K_position, K_width, K_E); feed_forward (7,) (zeros for none). Returns (out (22,), status
    of eq. 1 as :func:`hand_frame`): out = v_left (3), v_right (3), omega_left (3), omega_right (3), the task
    velocity [omega; v; w_dot] (7), position error [m], orientation error [rad], width error [m]."""
    out = np.zeros(22)
    R, status = hand_frame(p_l, p_r, min_horizontal)
    if status != 0:
        return out, status
    p = np.empty(3)
    for r in range(3):
        p[r] = 0.5 * (p_l[r] + p_r[r])
    dx, dy, dz = p_l[0] - p_r[0], p_l[1] - p_r[1], p_l[2] - p_r[2]
    w = math.sqrt(dx * dx + dy * dy + dz * dz)
    q = R2q(R)
    e = _qmul_conj(q, q_d)  # eq. 5: e_q = q (x) conj(q^d)
    psi = out[12:19]
    for r in range(3):
        psi[r] = -gains[0] * e[0] * e[1 + r] + feed_forward[r]
        psi[3 + r] = -gains[1] * (p[r] - p_d[r]) + feed_forward[3 + r]
    psi[6] = -gains[2] * (w - w_d) + feed_forward[6]
    # eq. 6: (w / 2) y x omega from the frame's turn, (w_dot / 2) y from its stretch
    y0, y1, y2 = R[0, 1], R[1, 1], R[2, 1]
    o0, o1, o2, w_dot, k = psi[0], psi[1], psi[2], psi[6], 0.5 * w
    d0 = k * (y1 * o2 - y2 * o1) - 0.5 * w_dot * y0
    d1 = k * (y2 * o0 - y0 * o2) - 0.5 * w_dot * y1
    d2 = k * (y0 * o1 - y1 * o0) - 0.5 * w_dot * y2
    out[0], out[1], out[2] = psi[3] - d0, psi[4] - d1, psi[5] - d2
    out[3], out[4], out[5] = psi[3] + d0, psi[4] + d1, psi[5] + d2
    # eq. 7: e_ql = q_ORl (x) conj(q_RtRl) (x) conj(q^d), omega = omega_ff - K_E e_q0 e_qv
    for side in range(2):
        Rs, off = (R_l, q_t_left) if side == 0 else (R_r, q_t_right)
        es = _qmul_conj(_qmul_conj(R2q(Rs), off), q_d)
        for r in range(3):
            out[6 + 3 * side + r] = feed_forward[r] - gains[3] * es[0] * es[1 + r]
    out[19] = math.sqrt((p[0] - p_d[0]) ** 2 + (p[1] - p_d[1]) ** 2 + (p[2] - p_d[2]) ** 2)
    out[20] = 2.0 * math.atan2(math.sqrt(e[1] * e[1] + e[2] * e[2] + e[3] * e[3]), abs(e[0]))
    out[21] = w - w_d
    return out, 0


@functools.cache
def warm_up() -> float:
    """Run every kernel once on arrays of the types the controller passes, so that no control tick waits for
    numba: loading the cached machine code takes ~0.4 s per process, compiling it (the first process after
    an install or a change of this file) ~20 s. Returns the seconds it took (once per process)."""
    t0 = time.perf_counter()
    warm_up_kinematics()
    warm_up_qp()
    return time.perf_counter() - t0


def warm_up_kinematics() -> None:
    """The task controller's kernels and the arms' kinematics: about half of :func:`warm_up`'s compile, which
    :mod:`bow_cloth_bringup.kernels` runs beside :func:`warm_up_qp` in another process."""
    z = np.zeros
    bow_kinematics(z((2, 7)), 0.0, 0.0, 0.0, z((2, 7, 3)), z((2, 7, 3, 3)), z((2, 7, 3, 3)), z((2, 8, 3)),
                   z((2, 3, 3)), z((2, 3)), z((3, 3)), z(3), np.array([1, 3, 5], dtype=np.int64))
    p, R = z(3), np.eye(3)
    task_command(p, R, np.ones(3), R, p, np.ones(4), 0.5, np.ones(4), np.ones(4), np.ones(4), z(7), 1e-6)
    hand_frame(p, np.ones(3), 1e-6)
    closest_params(p, p, p, p)


def warm_up_qp() -> None:
    """The whole-body QP's kernels (its build, the null-space projector, the sight and person rows, the checks)."""
    z = np.zeros
    J, p, R0 = z((6, N_U)), z(3), np.eye(3)
    for has_sight in (False, True):
        H, g, A, C, lo, up, _ = build_qp(J, J, p, p, z(14), z(14), R0, p, z(6), np.ones(N_U), 1.0, 1.0,
                                         z((3, 14)), z(11), has_sight, p, z((3, N_U)), z((2, 3)), z((2, 4, 3)),
                                         z((2, 4, 3, N_U)), 2, 1e20)
        all_finite(H, A, C, g, z(6), lo, up)
        violation(C, lo, up, A, z(6), g, has_sight)
    sight_rows(p, z((3, N_U)), z((2, 3)), z((2, 4, 3)), z((2, 4, 3, N_U)), 2, 0.1, 1.0, 0.1, 1e20)
    person_rows(np.ones((2, 3)), z((2, 4, 3)), z((2, 4, 3, N_U)), 0.0, 0.0, 0.0, 1.0, 0.4, 0.35, 5.0, 0.05, 1e-6,
                1e20)
    null_projector(z((14, N_U)), 1e-10)


def compile_note(seconds: float) -> str | None:
    """The line a node logs when :func:`warm_up` took ``seconds``: None when the kernels came from the cache."""
    if seconds <= 2.0:
        return None
    return f"compiled the controller's kernels in {seconds:.0f} s (once after an install: numba caches them)"
