"""The whole-body QP of section III-B (eqs. 8-11), built by a pure function, solved by proxsuite.

Decision variable u = [u_L (7), u_R (7), v, omega] (16): arm joint velocities [rad/s] and the unicycle
base command (eq. 2). With J_T the stacked linear Jacobians of the two grippers, J_E the angular ones and
C the base selector (u_B = C u), the cost is eq. 10 plus two documented regularisers,

    |J_T u - v_T^d|^2 + l1 |N^T (u - u_post)|^2 + l2 |C u|^2 + l3 |u_arm|^2 + eps |u|^2

where N is an orthonormal basis of the null space of [J_T; J_E; C] (the internal motion, J_TEC^perp) and
u_post = k_p (q_nom - q) on the arms: the internal motion is not only penalised but steered towards the
carry posture, without disturbing the task (it acts in the null space only). ``l3`` (arm effort) makes the
base the cheaper way to move the task forward, as the paper observes on the straight segments; it vanishes
with the task error, so it slows convergence without biasing it. ``eps`` keeps H positive definite.

The orientation law (eq. 7) is an equality constraint, J_E u = omega_E^d, rather than eq. 9's null-space
parameterisation: the same exact orientation whenever it is feasible, one QP over u with the limits
written directly on u, and no pseudo-inverse near singularities. When the limits make it infeasible, the
solver is asked again with the orientation as a heavily weighted cost (the closest feasible command),
and the result says so.

Inequalities (eq. 11), each row  l <= C u <= u:
- joint limits as barriers: -gamma (q - q_min - margin) <= u_i <= gamma (q_max - margin - q), within the
  joint velocity limits; base |v|, |omega| limits;
- self-collision: each gripper stays ahead of the torso (x_torso >= d_torso) and above the chair
  (z_torso >= z_chair); the grippers stay d_grippers apart: dh/du u >= -gamma_c h;
- line of sight (beyond the paper, in eq. 11's form): each arm's upper arm and forearm (segments s1-e1,
  e1-w1; the wrist and gripper hold the sheet's corner, which the person holds too) stay
  ``sight_clearance`` away from the head camera's sight line to each of the person's hands, h = d(arm, camera->hand) - d_sight, so that the arms never hide the gloves the robot
  follows. Four rows (arm x hand), the nearest segment each; zero rows when no hands are known.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import proxsuite

from bow_cloth_control.task_controller import TaskCommand

N_U = 16
UNBOUNDED = 1e20  # proxsuite's "no bound" (it takes no inf)


class QpError(RuntimeError):
    """The QP could not be solved even relaxed; carries the problem for inspection."""

    def __init__(self, message: str, problem: "QpProblem"):
        super().__init__(message)
        self.problem = problem


@dataclass(frozen=True)
class QpWeights:
    internal: float = 1.0  # l1
    base: float = 0.1  # l2 (the authors' demo value)
    arm_effort: float = 0.04  # l3
    posture_gain: float = 1.0  # k_p [1/s] of u_post
    damping: float = 1e-6  # eps
    relaxed_orientation: float = 1e3  # weight of |J_E u - omega_E^d|^2 when the equality is infeasible


@dataclass(frozen=True)
class QpLimits:
    joint_lower: np.ndarray  # (14,) [rad]
    joint_upper: np.ndarray
    joint_velocity: np.ndarray  # (14,) [rad/s]
    base_linear: float = 1.0  # [m/s]
    base_angular: float = 1.0  # [rad/s]
    joint_margin: float = 0.05  # [rad] kept from every limit
    barrier_gain: float = 5.0  # gamma [1/s]
    torso_clearance: float = 0.30  # [m] gripper x in the torso frame (the torso's front is at 0.20)
    chair_clearance: float = -0.05  # [m] gripper z in the torso frame (the chair top is at -0.0615)
    gripper_clearance: float = 0.10  # [m] between the grippers
    collision_gain: float = 5.0  # [1/s]
    max_recovery: float = 0.05  # [m/s] fastest escape demanded when a clearance is already violated
    sight_clearance: float = 0.10  # [m] arm skeleton to a camera->hand sight line (link radius + margin)


N_SIGHT_ROWS = 4  # (left, right arm) x (left, right hand)
SIGHT_BAND = 0.05  # [m] within this of the clearance the posture target gives way to the line of sight
SIGHT_SEGMENTS = 2  # upper arm and forearm: the wrist and gripper sit at the sheet's corner, in front of the person
N_INEQUALITY = N_U + 5 + N_SIGHT_ROWS  # box, 2 x 2 torso/chair, grippers apart, line of sight


@dataclass(frozen=True)
class Sight:
    """What the camera must keep seeing, in odom: its origin with its Jacobian (3, 16), the person's hands
    (2, 3), and the arms' skeletons [(points (k, 3), Jacobians (k, 3, 16))] (``BowKinematics.arm_skeletons``)."""

    camera: np.ndarray
    J_camera: np.ndarray
    hands: np.ndarray
    skeletons: list


def _clip01(x: float) -> float:
    return 0.0 if x < 0.0 else 1.0 if x > 1.0 else x


def closest_points(a0, a1, b0, b1) -> tuple[float, float]:
    """Parameters (s, t) in [0, 1] of the closest points a0 + s (a1 - a0), b0 + t (b1 - b0) of two segments
    (Ericson, Real-Time Collision Detection, 5.1.9); points (3,)."""
    return _closest_points(*(np.asarray(x, dtype=float).tolist() for x in (a0, a1, b0, b1)))


def _closest_points(a0: list, a1: list, b0: list, b1: list) -> tuple[float, float]:
    """closest_points on lists of Python floats (on 3-vectors numpy's per-call cost is ten times the
    arithmetic: the line-of-sight rows run this 8 times a tick)."""
    x0, y0, z0 = a1[0] - a0[0], a1[1] - a0[1], a1[2] - a0[2]  # d1
    x1, y1, z1 = b1[0] - b0[0], b1[1] - b0[1], b1[2] - b0[2]  # d2
    xr, yr, zr = a0[0] - b0[0], a0[1] - b0[1], a0[2] - b0[2]  # r
    a, e, f = x0 * x0 + y0 * y0 + z0 * z0, x1 * x1 + y1 * y1 + z1 * z1, x1 * xr + y1 * yr + z1 * zr
    if a <= 1e-12 and e <= 1e-12:
        return 0.0, 0.0
    if a <= 1e-12:
        return 0.0, _clip01(f / e)
    c = x0 * xr + y0 * yr + z0 * zr
    if e <= 1e-12:
        return _clip01(-c / a), 0.0
    b = x0 * x1 + y0 * y1 + z0 * z1
    denom = a * e - b * b
    s = _clip01((b * f - c * e) / denom) if denom > 1e-12 else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t, s = 0.0, _clip01(-c / a)
    elif t > 1.0:
        t, s = 1.0, _clip01((b - c) / a)
    return s, t


def sight_rows(sight: Sight | None, limits: "QpLimits"):
    """The line-of-sight rows of eq. 11: (C (4, 16), l (4,), distances (4,)); inactive rows without hands.
    Row 2 arm + hand: the nearer of the arm's segments to the camera's line to that hand."""
    C, l, dist = np.zeros((N_SIGHT_ROWS, N_U)), np.full(N_SIGHT_ROWS, -UNBOUNDED), np.full(N_SIGHT_ROWS, np.inf)
    if sight is None:
        return C, l, dist
    c = np.asarray(sight.camera, dtype=float).tolist()
    hands = np.asarray(sight.hands, dtype=float).tolist()
    chosen = []  # (row, arm, segment, s, t, unit normal, distance)
    for arm, (P, _) in enumerate(sight.skeletons):
        P = np.asarray(P, dtype=float).tolist()
        for hand, h in enumerate(hands):
            best = None
            for k in range(SIGHT_SEGMENTS):
                p0, p1 = P[k], P[k + 1]
                si, ti = _closest_points(p0, p1, c, h)
                diff = [p0[0] + si * (p1[0] - p0[0]) - c[0] - ti * (h[0] - c[0]),
                        p0[1] + si * (p1[1] - p0[1]) - c[1] - ti * (h[1] - c[1]),
                        p0[2] + si * (p1[2] - p0[2]) - c[2] - ti * (h[2] - c[2])]
                d = math.sqrt(diff[0] * diff[0] + diff[1] * diff[1] + diff[2] * diff[2])
                if best is None or d < best[0]:
                    best = (d, k, si, ti, diff)
            d, k, si, ti, diff = best
            if d >= 1e-9:  # on the line: no direction to push in; the neighbouring ticks have one
                chosen.append((2 * arm + hand, arm, k, si, ti, [x / d for x in diff], d))
    if not chosen:
        return C, l, dist
    rows, arms, ks, s, t, n, d = (np.array(x) for x in zip(*chosen))
    J = np.stack([j for _, j in sight.skeletons])  # (arm, point, 3, 16)
    # the point's Jacobian on the arm less the sight line's point's (the hand end is the person's)
    M = (1.0 - s)[:, None, None] * J[arms, ks] + s[:, None, None] * J[arms, ks + 1] \
        - (1.0 - t)[:, None, None] * sight.J_camera
    C[rows] = np.einsum("ri,rin->rn", n, M)
    l[rows] = np.minimum(-limits.collision_gain * (d - limits.sight_clearance), limits.max_recovery)
    dist[rows] = d
    return C, l, dist


@dataclass
class QpProblem:
    """min 1/2 u^T H u + g^T u  s.t.  A u = b,  l <= C u <= u_up; the rows of C are named in ``rows``."""

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    l: np.ndarray
    u: np.ndarray
    rows: list = field(default_factory=list)


_EYE = np.eye(N_U)
_C_BASE = _EYE[14:16]  # u_B = C u
ROW_NAMES = tuple([f"joint {i}" for i in range(14)] + ["base v", "base omega"]
                  + [f"{side} gripper {what}" for side in ("left", "right")
                     for what in ("ahead of the torso", "above the chair")]
                  + ["grippers apart"]
                  + [f"{arm} arm clear of the sight line to the {hand} hand" for arm in ("left", "right")
                     for hand in ("left", "right")])  # the rows of C, in order
_ROW_SIGHT = N_U + 5
_UPPER_OPEN = np.full(N_INEQUALITY - N_U, UNBOUNDED)  # the clearance rows are one-sided


def null_space(M: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Orthonormal basis (n, k) of the null space of M (m, n)."""
    _, s, Vt = np.linalg.svd(M)
    rank = int(np.sum(s > tol * max(s[0], 1.0)))
    return Vt[rank:].T


def null_projector(M: np.ndarray, damping: float = 1e-10) -> np.ndarray:
    """N N^T (n, n), the orthogonal projector onto the null space of M (m, n), as I - M^T (M M^T + d I)^-1 M:
    one m x m solve instead of an SVD (4x faster); near a singularity the damping d keeps it bounded."""
    MMt = M @ M.T
    MMt.flat[::len(MMt) + 1] += damping
    return np.eye(M.shape[1]) - M.T @ np.linalg.solve(MMt, M)


@lru_cache(maxsize=8)
def _regulariser(weights: QpWeights) -> np.ndarray:
    """The constant part of H: eps I + l2 C^T C + l3 on the arms (16, 16)."""
    return np.diag([weights.damping + weights.arm_effort] * 14 + [weights.damping + weights.base] * 2)


def build_qp(grippers, q: np.ndarray, q_nominal: np.ndarray, T_odom_torso: np.ndarray, cmd: TaskCommand,
             limits: QpLimits, weights: QpWeights = QpWeights(), sight: Sight | None = None) -> QpProblem:
    """The QP for this control tick. ``grippers``: [(R, p, J (6, 16))] left, right in odom (J rows [omega; v]);
    ``sight``: the camera and the person's hands to keep in view (None: those rows inactive)."""
    (_, p_l, J_l), (_, p_r, J_r) = grippers
    M = np.concatenate([J_l[3:], J_r[3:], J_l[:3], J_r[:3], _C_BASE])  # [J_T; J_E; C] (14, 16)
    J_T, J_E = M[:6], M[6:12]
    NNt = null_projector(M)
    v_T = np.concatenate([cmd.v_left, cmd.v_right])
    u_post = np.zeros(N_U)
    u_post[:14] = weights.posture_gain * (q_nominal - q)
    C_s, l_s, d_s = sight_rows(sight, limits)
    for c_row, d in zip(C_s, d_s):  # the posture never pulls an arm towards a sight line it is near
        if d >= limits.sight_clearance + SIGHT_BAND:
            continue
        c_arm = c_row[:14]
        toward, norm2 = c_arm @ u_post[:14], c_arm @ c_arm
        if toward < 0.0 and norm2 > 1e-12:
            u_post[:14] -= toward / norm2 * c_arm
    H = J_T.T @ J_T + weights.internal * NNt + _regulariser(weights)
    g = -(J_T.T @ v_T) - weights.internal * (NNt @ u_post)
    # eq. 11: joint limits as barriers within the velocity limits, base limits
    C = np.empty((N_INEQUALITY, N_U))
    lower, upper = np.empty(N_INEQUALITY), np.empty(N_INEQUALITY)
    C[:N_U] = _EYE
    gamma, m, vmax = limits.barrier_gain, limits.joint_margin, limits.joint_velocity
    lo = np.minimum(np.maximum(-vmax, -gamma * (q - limits.joint_lower - m)), vmax)  # inside the margin: push
    hi = np.maximum(np.minimum(vmax, gamma * (limits.joint_upper - m - q)), -vmax)  # out, no faster than allowed
    bad = lo > hi
    lo[bad] = hi[bad] = 0.5 * (lo[bad] + hi[bad])
    lower[:14], upper[:14] = lo, hi
    lower[14:16], upper[14:16] = (-limits.base_linear, -limits.base_angular), (limits.base_linear,
                                                                              limits.base_angular)
    upper[N_U:] = _UPPER_OPEN
    # self-collision margins, in the torso frame (base motion moves torso and grippers together): x ahead of
    # the torso, z above the chair, per gripper
    R0, p0 = T_odom_torso[:3, :3], T_odom_torso[:3, 3]
    kc = limits.collision_gain
    p_t = (np.stack([p_l, p_r]) - p0) @ R0  # (2, 3) gripper positions in the torso frame
    Jv_t = R0.T @ M[:6].reshape(2, 3, N_U)  # (2, 3, 16)
    rows = Jv_t[:, [0, 2]].reshape(4, N_U)
    rows[:, 14:] = 0.0
    C[N_U:N_U + 4] = rows
    bound = np.array([limits.torso_clearance, limits.chair_clearance])
    lower[N_U:N_U + 4] = np.minimum(-kc * (p_t[:, [0, 2]] - bound), limits.max_recovery).reshape(4)
    d = p_l - p_r
    dist = float(np.sqrt(d @ d))
    C[N_U + 4] = (d / max(dist, 1e-9)) @ (J_l[3:] - J_r[3:])
    lower[N_U + 4] = min(-kc * (dist - limits.gripper_clearance), limits.max_recovery)
    C[_ROW_SIGHT:], lower[_ROW_SIGHT:] = C_s, l_s
    return QpProblem(H, g, J_E, np.concatenate([cmd.omega_left, cmd.omega_right]), C, lower, upper,
                     list(ROW_NAMES))


@dataclass(frozen=True)
class QpResult:
    u: np.ndarray  # (16,)
    status: str  # "solved", "relaxed" (orientation as a cost) or the failure
    iterations: int
    solve_time_us: float  # proxsuite's own setup + solve time
    wall_time_us: float  # the whole solve() call, checks included
    residual: float  # largest constraint violation [same units as the rows]
    y: np.ndarray | None = None  # equality multipliers
    z: np.ndarray | None = None  # inequality multipliers


def _violation(p: QpProblem, u: np.ndarray, with_equality: bool = True) -> float:
    Cu = p.C @ u
    v = max(0.0, float((p.l - Cu).max()), float((Cu - p.u).max())) if len(Cu) else 0.0
    if with_equality and len(p.b):
        v = max(v, float(np.abs(p.A @ u - p.b).max()))
    return v


class QpSolver:
    """One persistent proxsuite dense QP, warm-started from the previous tick; a second one for the
    relaxed problem (no equality rows) so neither is re-allocated."""

    def __init__(self, n_eq: int, n_in: int, eps_abs: float = 1e-9, max_iter: int = 1000,
                 relaxed_orientation_weight: float = QpWeights.relaxed_orientation):
        self.n_eq, self.n_in = n_eq, n_in
        self.relaxed_weight = relaxed_orientation_weight
        self._qp = self._make(n_eq, n_in, eps_abs, max_iter)
        self._relaxed = self._make(0, n_in, eps_abs, max_iter)
        self._init = {id(self._qp): False, id(self._relaxed): False}
        self.failures = 0
        self.relaxations = 0

    @staticmethod
    def _make(n_eq, n_in, eps_abs, max_iter):
        qp = proxsuite.proxqp.dense.QP(N_U, n_eq, n_in)
        qp.settings.eps_abs = eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = max_iter
        qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        qp.settings.verbose = False
        qp.settings.compute_timings = True
        return qp

    def _run(self, qp, H, g, A, b, C, l, u):
        if self._init[id(qp)]:
            qp.update(H, g, A, b, C, l, u)
        else:
            qp.init(H, g, A, b, C, l, u)
            self._init[id(qp)] = True
        qp.solve()
        return qp.results

    def solve(self, p: QpProblem) -> QpResult:
        if p.C.shape != (self.n_in, N_U) or p.A.shape != (self.n_eq, N_U):
            raise ValueError(f"problem of shape {p.A.shape}/{p.C.shape}, solver built for {self.n_eq}/{self.n_in}")
        # one sum over everything: NaN or inf anywhere makes it non-finite (so would a sum beyond 1e308)
        if not math.isfinite(float(p.H.sum() + p.g.sum() + p.A.sum() + p.b.sum() + p.C.sum())):
            self.failures += 1
            raise QpError("the QP holds NaN or inf", p)
        t0 = time.perf_counter()
        ok = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        r = self._run(self._qp, p.H, p.g, p.A, p.b, p.C, p.l, p.u)
        if r.info.status == ok:
            violation = _violation(p, r.x)
            if violation < 1e-6:
                return QpResult(r.x.copy(), "solved", r.info.iter, r.info.setup_time + r.info.solve_time,
                                (time.perf_counter() - t0) * 1e6, violation, r.y.copy(), r.z.copy())
        # infeasible with the orientation equality: keep the limits, make the orientation a heavy cost
        self.relaxations += 1
        w = self.relaxed_weight
        H = p.H + w * p.A.T @ p.A
        g = p.g - w * p.A.T @ p.b
        r = self._run(self._relaxed, H, g, None, None, p.C, p.l, p.u)
        if r.info.status == ok:
            violation = _violation(p, r.x, with_equality=False)
            if violation < 1e-6:
                return QpResult(r.x.copy(), "relaxed", r.info.iter, r.info.setup_time + r.info.solve_time,
                                (time.perf_counter() - t0) * 1e6, violation, None, r.z.copy())
        self.failures += 1
        raise QpError(f"proxsuite: {r.info.status} (relaxed problem too)", p)
