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
and the result says so. ``QpWeights.gripper_orientation`` > 0 makes it a cost of that weight from the start
(no equality rows): the grippers may then turn from their grasp where holding it costs the task frame.

Inequalities (eq. 11), each row  l <= C u <= u:
- joint limits as barriers: -gamma (q - q_min - margin) <= u_i <= gamma (q_max - margin - q), within the
  joint velocity limits; base |v|, |omega| limits;
- self-collision: each gripper stays ahead of the torso (x_torso >= d_torso) and above the chair
  (z_torso >= z_chair); the grippers stay d_grippers apart: dh/du u >= -gamma_c h;
- line of sight (beyond the paper, in eq. 11's form): each arm's upper arm and forearm (segments s1-e1,
  e1-w1; the wrist and gripper hold the sheet's corner, which the person holds too) stay
  ``sight_clearance`` away from the head camera's sight line to each of the person's hands,
  h = d(arm, camera->hand) - d_sight, so that the arms never hide the gloves the robot follows.
  Four rows (arm x hand), the nearest segment each; zero rows when no hands are known.
- the person (beyond the paper; the node ships them on, these limits' own defaults leave them out): base_link kept
  from the person's hands and each arm's skeleton from their body axis (:func:`person_rows`), seven rows.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import numpy as np
import proxsuite

from bow_cloth_control import compiled
from bow_cloth_control.interface import N_U
from bow_cloth_control.task_controller import TaskCommand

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
    # > 0: eq. 7 as this weight of |J_E u - omega_E^d|^2 instead of an equality, so that the grippers may turn
    # from their grasp where holding it would cost the task frame (turning in place); 0: the equality
    gripper_orientation: float = 0.0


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
    # the person (beyond the paper): 0 leaves the rows out
    person_keep_out: float = 0.0  # [m] base_link at least this far from the person's hands' midpoint
    person_clearance: float = 0.0  # [m] the arms' skeletons at least this far from the person's body axis
    person_behind_hands: float = 0.35  # [m] the body axis this far behind the hands (as the person faces)

    @cached_property
    def packed(self) -> tuple[np.ndarray, np.ndarray]:
        """The limits as :func:`bow_cloth_control.compiled.build_qp` takes them: joints (3, 14), scalars."""
        joints = np.ascontiguousarray(np.stack([self.joint_lower, self.joint_upper, self.joint_velocity]), dtype=float)
        if joints.shape != (3, 14):
            raise ValueError(f"joint limits of shape {joints.shape[1:]}, expected (14,)")
        return joints, np.array([float(getattr(self, k)) for k in LIMIT_SCALARS] + [SIGHT_BAND])


LIMIT_SCALARS = ("base_linear", "base_angular", "joint_margin", "barrier_gain", "torso_clearance", "chair_clearance",
                 "gripper_clearance", "collision_gain", "max_recovery", "sight_clearance")  # compiled.build_qp's order


N_SIGHT_ROWS = 4  # (left, right arm) x (left, right hand)
N_PERSON_ROWS = 1 + 2 * 3  # the base, and each arm's three segments (shoulder-elbow, elbow-wrist, wrist-tip)
SIGHT_BAND = 0.05  # [m] within this of the clearance the posture target gives way to the line of sight
SIGHT_SEGMENTS = 2  # upper arm and forearm: the wrist and gripper sit at the sheet's corner, in front of the person
N_INEQUALITY = N_U + 5 + N_SIGHT_ROWS + N_PERSON_ROWS  # box, 2 x 2 torso/chair, grippers apart, sight, person


@dataclass(frozen=True)
class Sight:
    """What the camera must keep seeing, in odom: its origin with its Jacobian (3, 16), the person's hands
    (2, 3), and the arms' skeletons, points (2, k, 3) and their Jacobians (2, k, 3, 16), arm first
    (``BowKinematics.arm_skeletons_stacked``); with the base's pose, also what must keep clear of the person."""

    camera: np.ndarray
    J_camera: np.ndarray
    hands: np.ndarray
    points: np.ndarray
    jacobians: np.ndarray
    base: np.ndarray | None = None  # (3,) x, y [m], theta [rad] in odom: for the person's rows

    @property
    def skeletons(self) -> list:
        """Per arm (points (k, 3), Jacobians (k, 3, 16)), as ``BowKinematics.arm_skeletons``."""
        return [(self.points[a], self.jacobians[a]) for a in range(len(self.points))]


def closest_points(a0, a1, b0, b1) -> tuple[float, float]:
    """Parameters (s, t) in [0, 1] of the closest points a0 + s (a1 - a0), b0 + t (b1 - b0) of two segments
    (Ericson, Real-Time Collision Detection, 5.1.9); points (3,)."""
    return compiled.closest_params(*(np.ascontiguousarray(x, dtype=float) for x in (a0, a1, b0, b1)))


def sight_rows(sight: Sight | None, limits: "QpLimits"):
    """The line-of-sight rows of eq. 11: (C (4, 16), l (4,), distances (4,)); inactive rows without hands.
    Row 2 arm + hand: the nearer of the arm's segments to the camera's line to that hand."""
    if sight is None:
        return np.zeros((N_SIGHT_ROWS, N_U)), np.full(N_SIGHT_ROWS, -UNBOUNDED), np.full(N_SIGHT_ROWS, np.inf)
    f = np.ascontiguousarray
    return compiled.sight_rows(f(sight.camera, dtype=float), f(sight.J_camera, dtype=float),
                               f(sight.hands, dtype=float), f(sight.points, dtype=float),
                               f(sight.jacobians, dtype=float), SIGHT_SEGMENTS,
                               float(limits.sight_clearance), float(limits.collision_gain),
                               float(limits.max_recovery), UNBOUNDED)


PERSON_MIN_GAIN = 1e-6  # a row whose gradient is below this cannot move its distance: left inactive


def person_rows(sight: Sight | None, limits: "QpLimits"):
    """The person's rows (beyond the paper, in eq. 11's barrier form): (C (7, 16), l (7,), u (7,)); each inactive
    while its clearance is 0 or nothing is known (no hands, or no base pose). The person's body axis is taken
    ``person_behind_hands`` behind their hands' midpoint, behind as the person faces: eq. 1's outward axis x
    (p_rl x z, from the hands' left/right labels) points out of their front. Row 0: base_link's distance h from
    the hands' midpoint, less ``person_keep_out`` (only v moves base_link); rows 1-6: per arm and segment of its
    skeleton, the horizontal distance of the segment's nearest point from the body axis, less
    ``person_clearance`` (a plan view: the torso spans the arms' heights). Each row: dh/du u >= -gamma h, and a
    violated row asks for an escape of at most ``max_recovery`` times its gradient's norm, so that every row alone
    is met within |u| <= max_recovery; a row whose gradient is below ``PERSON_MIN_GAIN`` (the base side-on to the
    person, a segment through the axis) cannot move its distance and is left inactive."""
    up = np.full(N_PERSON_ROWS, UNBOUNDED)
    if sight is None or sight.base is None or not (limits.person_keep_out > 0 or limits.person_clearance > 0):
        return np.zeros((N_PERSON_ROWS, N_U)), np.full(N_PERSON_ROWS, -UNBOUNDED), up
    f = np.ascontiguousarray
    if np.shape(sight.points) != (2, 4, 3) or np.shape(sight.hands) != (2, 3):  # the kernel indexes these shapes
        raise ValueError(f"person rows need hands (2, 3) and skeletons (2, 4, 3), got {np.shape(sight.hands)}, "
                         f"{np.shape(sight.points)}")
    x, y, theta = (float(v) for v in sight.base)
    C, lo = compiled.person_rows(f(sight.hands, dtype=float), f(sight.points, dtype=float),
                                 f(sight.jacobians, dtype=float), x, y, theta, float(limits.person_keep_out),
                                 float(limits.person_clearance), float(limits.person_behind_hands),
                                 float(limits.collision_gain), float(limits.max_recovery), PERSON_MIN_GAIN, UNBOUNDED)
    return C, lo, up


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


ROW_NAMES = tuple([f"joint {i}" for i in range(14)] + ["base v", "base omega"]
                  + [f"{side} gripper {what}" for side in ("left", "right")
                     for what in ("ahead of the torso", "above the chair")]
                  + ["grippers apart"]
                  + [f"{arm} arm clear of the sight line to the {hand} hand" for arm in ("left", "right")
                     for hand in ("left", "right")]
                  + ["base clear of the person"]
                  + [f"{arm} {segment} clear of the person" for arm in ("left", "right")
                     for segment in ("upper arm", "forearm", "wrist")])  # the rows of C, in order


def null_space(M: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Orthonormal basis (n, k) of the null space of M (m, n)."""
    _, s, Vt = np.linalg.svd(M)
    rank = int(np.sum(s > tol * max(s[0], 1.0)))
    return Vt[rank:].T


def null_projector(M: np.ndarray, damping: float = 1e-10) -> np.ndarray:
    """N N^T (n, n), the orthogonal projector onto the null space of M (m, n), as I - M^T (M M^T + d I)^-1 M:
    one m x m solve instead of an SVD (4x faster); near a singularity the damping d keeps it bounded."""
    return compiled.null_projector(np.ascontiguousarray(M, dtype=float), float(damping))


@lru_cache(maxsize=8)
def _weights(weights: QpWeights) -> tuple[np.ndarray, float, float]:
    """The constant part of H, a diagonal (16,): eps I + l2 C^T C + l3 on the arms; l1; k_p."""
    reg = np.array([weights.damping + weights.arm_effort] * 14 + [weights.damping + weights.base] * 2, dtype=float)
    return reg, float(weights.internal), float(weights.posture_gain)


_NO_SIGHT = (np.zeros(3), np.zeros((3, N_U)), np.zeros((2, 3)), np.zeros((2, 4, 3)), np.zeros((2, 4, 3, N_U)))


def build_qp(grippers, q: np.ndarray, q_nominal: np.ndarray, T_odom_torso: np.ndarray, cmd: TaskCommand,
             limits: QpLimits, weights: QpWeights = QpWeights(), sight: Sight | None = None) -> QpProblem:
    """The QP for this control tick. ``grippers``: [(R, p, J (6, 16))] left, right in odom (J rows [omega; v]);
    ``sight``: the camera and the person's hands to keep in view (None: those rows inactive)."""
    (_, p_l, J_l), (_, p_r, J_r) = grippers
    f = np.ascontiguousarray
    reg, internal, posture = _weights(weights)
    if sight is None or limits.sight_clearance <= 0:  # the person's rows may still want the Sight
        view = (False, *_NO_SIGHT)
    else:
        view = (True, f(sight.camera, dtype=float), f(sight.J_camera, dtype=float), f(sight.hands, dtype=float),
                f(sight.points, dtype=float), f(sight.jacobians, dtype=float))
    H, g, A, C, lower, upper, _ = compiled.build_qp(
        f(J_l, dtype=float), f(J_r, dtype=float), f(p_l, dtype=float), f(p_r, dtype=float), f(q, dtype=float),
        f(q_nominal, dtype=float), f(T_odom_torso[:3, :3], dtype=float), f(T_odom_torso[:3, 3], dtype=float),
        np.concatenate([cmd.v_left, cmd.v_right]).astype(float), reg, internal, posture, *limits.packed, *view,
        SIGHT_SEGMENTS, UNBOUNDED)
    C_p, l_p, u_p = person_rows(sight, limits)
    C, lower, upper = np.vstack([C, C_p]), np.concatenate([lower, l_p]), np.concatenate([upper, u_p])
    b = np.concatenate([cmd.omega_left, cmd.omega_right])
    w = weights.gripper_orientation
    if w > 0.0:  # eq. 7 as a cost: no equality rows
        H, g = H + w * A.T @ A, g - w * A.T @ b
        A, b = np.zeros((0, N_U)), np.zeros(0)
    return QpProblem(H, g, A, b, C, lower, upper, list(ROW_NAMES))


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
    f = np.ascontiguousarray
    A, b = (p.A, p.b) if with_equality and len(p.b) else (np.zeros((0, N_U)), np.zeros(0))
    return compiled.violation(f(p.C, dtype=float), f(p.l, dtype=float), f(p.u, dtype=float), f(A, dtype=float),
                              f(b, dtype=float), f(u, dtype=float), bool(with_equality))


class QpSolver:
    """One persistent proxsuite dense QP and a second one for the relaxed problem (no equality rows), so neither
    is re-allocated; each solve starts cold."""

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
        # warm-started from an unrelated problem (after a relaxed tick, a jump of the target) proxsuite reported
        # "solved" 6e-3 off the optimum and relaxed feasible problems; a cold start costs ~7 us of ~40
        qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.NO_INITIAL_GUESS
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
        f = np.ascontiguousarray
        if not compiled.all_finite(f(p.H, dtype=float), f(p.A, dtype=float), f(p.C, dtype=float),
                                   f(p.g, dtype=float), f(p.b, dtype=float), f(p.l, dtype=float), f(p.u, dtype=float)):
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
        if not self.n_eq:  # nothing to relax: the orientation is a cost already
            self.failures += 1
            raise QpError(f"proxsuite: {r.info.status}", p)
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
