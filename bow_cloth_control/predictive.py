"""The predictive layer: the person's motion over a horizon, and a base plan under the unicycle constraint (pure).

Beyond the paper (its "path space based predictive control" future work). Everything is planar, in odom:
a pose is (x [m], y [m], yaw [rad]).

- :class:`TwistModel`: the desired task frame's constant planar twist (body-frame velocity and turn rate),
  fitted by least squares to its recent stamped samples; it predicts arcs, and refuses to when the samples
  do not fit one (a jump, a lost hand).
- :class:`BasePlanner`: a linear time-varying MPC. Over N steps of dt it chooses the base's (v, omega) and, per
  step, the edge pose (the robot task frame in base_link) within the arms' reach (:class:`Reach`, boxes per yaw
  from :mod:`bow_cloth_control.reach`), so that base (+) edge follows the predicted desired frame. The unicycle
  is linearised about the previous plan (shifted one solve on), and each solve is a dense QP in proxsuite,
  warm-started from that plan: one linearise-and-solve pass per call, so successive solves iterate towards the
  nonlinear optimum.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import proxsuite

UNBOUNDED = 1e20
MAX_ITER = 300  # a plan that needs more is not worth waiting for: the reactive law runs instead
SLACK_WEIGHT = 1e4  # per m^2 of keep-out violation


def wrap(a):
    """Angles to (-pi, pi]."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def arc_integral(theta0: float, omega: float, tau: np.ndarray) -> np.ndarray:
    """int_0^tau R(theta0 + omega s) ds for each tau (k,): (k, 2, 2). Times a body velocity it is the
    displacement of a constant twist."""
    tau = np.asarray(tau, dtype=float)
    out = np.empty(tau.shape + (2, 2))
    if abs(omega) < 1e-9:
        c, s = math.cos(theta0), math.sin(theta0)
        out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1] = tau * c, -tau * s, tau * s, tau * c
        return out
    a1 = theta0 + omega * tau
    ds, dc = np.sin(a1) - math.sin(theta0), np.cos(a1) - math.cos(theta0)
    out[..., 0, 0], out[..., 0, 1] = ds / omega, dc / omega
    out[..., 1, 0], out[..., 1, 1] = -dc / omega, ds / omega
    return out


@dataclass(frozen=True)
class Twist:
    """A constant planar twist from ``pose`` (3,) at time ``t`` [s]: body velocity (2,) [m/s], turn rate [rad/s]."""

    t: float
    pose: np.ndarray
    velocity: np.ndarray
    omega: float

    def at(self, times) -> np.ndarray:
        """Poses (k, 3) at the given times [s]."""
        tau = np.asarray(times, dtype=float) - self.t
        d = arc_integral(float(self.pose[2]), self.omega, tau) @ self.velocity
        return np.column_stack([self.pose[0] + d[:, 0], self.pose[1] + d[:, 1], self.pose[2] + self.omega * tau])


class TwistModel:
    """The desired frame's recent planar poses and the constant twist that explains them.

    ``window`` [s] of samples are kept. :meth:`fit` needs ``min_samples`` spanning at least half the window,
    and refuses (None, with the reason in :attr:`why`) when the fit's RMS residual exceeds ``max_residual``
    (position [m]; the yaw's counts at ``yaw_scale`` m/rad) or a sample jumps farther from its neighbour than
    ``max_jump`` [m].
    """

    def __init__(self, window: float = 1.0, min_samples: int = 5, max_residual: float = 0.03,
                 max_jump: float = 0.15, yaw_scale: float = 0.3):
        if window <= 0 or min_samples < 3 or max_residual <= 0 or max_jump <= 0:
            raise ValueError("window, max_residual and max_jump must be positive and min_samples >= 3")
        self.window, self.min_samples = window, min_samples
        self.max_residual, self.max_jump, self.yaw_scale = max_residual, max_jump, yaw_scale
        self.t: list[float] = []
        self.poses: list[np.ndarray] = []
        self.why = "no samples"

    def reset(self) -> None:
        self.t.clear()
        self.poses.clear()

    def add(self, t: float, pose) -> None:
        """One sample (x, y, yaw) at time t [s]; older than the newest restarts the history."""
        pose = np.asarray(pose, dtype=float)
        if self.t and t <= self.t[-1]:
            if t < self.t[-1]:
                self.reset()
            else:
                self.poses[-1] = pose
                return
        if self.poses:  # keep yaw continuous
            pose = pose.copy()
            pose[2] = self.poses[-1][2] + float(wrap(pose[2] - self.poses[-1][2]))
        self.t.append(float(t))
        self.poses.append(pose)
        while self.t[0] < t - self.window:
            self.t.pop(0)
            self.poses.pop(0)

    def fit(self) -> Twist | None:
        if len(self.t) < self.min_samples or self.t[-1] - self.t[0] < 0.5 * self.window:
            self.why = f"{len(self.t)} samples over {self.t[-1] - self.t[0] if self.t else 0:.2f} s"
            return None
        t = np.array(self.t)
        P = np.array(self.poses)
        jumps = np.linalg.norm(np.diff(P[:, :2], axis=0), axis=1)
        if jumps.max() > self.max_jump:
            self.why = f"the desired frame jumped {jumps.max():.2f} m between samples"
            return None
        tau = t - t[-1]
        tc = tau - tau.mean()
        omega = float(tc @ (P[:, 2] - P[:, 2].mean()) / (tc @ tc))
        # yaw(tau) = yaw_new + omega tau; positions: p_new + A(tau) v_body, least squares in v_body
        yaw0 = float(P[-1, 2])
        A = arc_integral(yaw0, omega, tau).reshape(-1, 2)
        v, *_ = np.linalg.lstsq(A, (P[:, :2] - P[-1, :2]).reshape(-1), rcond=None)
        twist = Twist(float(t[-1]), P[-1].copy(), v, omega)
        fitted = twist.at(t)
        res = np.concatenate([(fitted[:, :2] - P[:, :2]).ravel(), self.yaw_scale * (fitted[:, 2] - P[:, 2])])
        rms = float(np.sqrt(np.mean(res ** 2) * 1.5))  # per sample: 2 position + 1 yaw residuals of 3
        if rms > self.max_residual:
            self.why = f"a constant twist does not explain the motion (residual {rms:.3f} m)"
            return None
        self.why = ""
        return twist


@dataclass(frozen=True)
class PlannerSettings:
    """Horizon, limits and weights of the base plan. Weights are per step, on squared errors in m and rad."""

    steps: int = 10
    dt: float = 0.2  # [s]
    max_linear: float = 0.8  # [m/s]
    max_angular: float = 0.8  # [rad/s]
    edge_rate: float = 0.4  # [m/s] and [rad/s]: how fast the arms may move the edge relative to the base
    weight_position: float = 400.0  # 1/(0.05 m)^2
    weight_yaw: float = 10.0  # 1/(0.32 rad)^2
    weight_carry: float = 1.0  # pulls the edge towards its carry pose in base_link (x, y in m; yaw in rad)
    weight_input: float = 0.01  # on v^2 and omega^2
    weight_smooth: float = 0.5  # on changes of v and omega between steps
    trust: float = 0.5  # [m/s], [rad/s]: how far one pass may move the inputs from the linearisation point
    keep_out: float = 0.8  # [m] base_link stays this far from the person's hands (the chair must not hit them)

    def __post_init__(self):
        if self.steps < 2 or self.dt <= 0 or min(self.max_linear, self.max_angular, self.edge_rate, self.trust) <= 0:
            raise ValueError(f"bad planner settings: {self}")

    @property
    def horizon(self) -> float:
        return self.steps * self.dt


@dataclass(frozen=True)
class Reach:
    """The arms' reach of the edge pose e = (x, y, yaw) in base_link, slice by slice of yaw: ``slices`` (k, 5) rows
    [yaw, x_lo, x_hi, y_lo, y_hi] [rad, m] for yaw = 0, step, 2 step, ... (a box of x and y both grippers reach
    at that yaw; the robot is symmetric, so yaw -a has the box of a mirrored in y), and the carry pose (3,) the plan
    prefers. A yaw between slices gets the boxes of both neighbours, intersected."""

    slices: np.ndarray
    carry: np.ndarray

    @property
    def step(self) -> float:
        return float(self.slices[1, 0] - self.slices[0, 0]) if len(self.slices) > 1 else math.pi

    @property
    def yaw_max(self) -> float:
        return float(self.slices[-1, 0])

    def _slice(self, k: int, sign: float) -> np.ndarray:
        _, x_lo, x_hi, y_lo, y_hi = self.slices[k]
        return np.array([x_lo, x_hi, y_lo, y_hi]) if sign >= 0 else np.array([x_lo, x_hi, -y_hi, -y_lo])

    def box(self, yaw: float, spread: float = 0.0) -> np.ndarray:
        """(x_lo, x_hi, y_lo, y_hi) [m] that holds for every yaw within ``spread`` of ``yaw`` (the intersection of
        the slices' boxes there); an empty intersection gives the nearest slice's box."""
        lo, hi = abs(yaw) - spread, abs(yaw) + spread
        ks = [k for k in range(len(self.slices)) if lo - 0.5 * self.step <= self.slices[k, 0] <= hi + 0.5 * self.step]
        nearest = int(np.argmin(np.abs(self.slices[:, 0] - min(abs(yaw), self.yaw_max))))
        ks = ks or [nearest]
        sign = 1.0 if yaw >= 0 else -1.0
        boxes = np.array([self._slice(k, sign) for k in ks])
        out = np.array([boxes[:, 0].max(), boxes[:, 1].min(), boxes[:, 2].max(), boxes[:, 3].min()])
        return out if out[0] <= out[1] and out[2] <= out[3] else self._slice(nearest, sign)

    def contains(self, e, tol: float = 1e-9) -> bool:
        x, y, yaw = (float(v) for v in e)
        if abs(yaw) > self.yaw_max + tol:
            return False
        b = self.box(yaw)
        return b[0] - tol <= x <= b[1] + tol and b[2] - tol <= y <= b[3] + tol


@dataclass(frozen=True)
class Plan:
    """A solved plan from time ``t`` [s]: inputs (N, 2) (v [m/s], omega [rad/s]) per step of ``dt``, base poses
    (N + 1, 3) and edge poses (N + 1, 3) (index 0: now), the predicted desired frames (N + 1, 3), the solve's
    time [ms] and proxsuite's iterations."""

    t: float
    dt: float
    inputs: np.ndarray
    base: np.ndarray
    edge: np.ndarray
    desired: np.ndarray
    solve_ms: float
    iterations: int

    @property
    def horizon(self) -> float:
        return self.dt * len(self.inputs)

    def input_at(self, t: float) -> np.ndarray | None:
        """(v, omega) planned for time t, or None once t is past the horizon (a stale plan is never used)."""
        k = int(math.floor((t - self.t) / self.dt + 1e-9))
        if k < 0 or k >= len(self.inputs):
            return None
        return self.inputs[k]


class PlanError(RuntimeError):
    """The plan's QP did not solve."""


def compose(base: np.ndarray, edge: np.ndarray) -> np.ndarray:
    """base (+) edge for poses (..., 3): the edge, given in base_link, in odom."""
    c, s = np.cos(base[..., 2]), np.sin(base[..., 2])
    return np.stack([base[..., 0] + c * edge[..., 0] - s * edge[..., 1],
                     base[..., 1] + s * edge[..., 0] + c * edge[..., 1], base[..., 2] + edge[..., 2]], axis=-1)


def rollout(base0: np.ndarray, inputs: np.ndarray, dt: float) -> np.ndarray:
    """Base poses (N + 1, 3) of the unicycle from base0 under the inputs (N, 2), each held for dt, arcs
    integrated exactly."""
    out = np.empty((len(inputs) + 1, 3))
    out[0] = base0
    for k, (v, w) in enumerate(inputs):
        x, y, th = out[k]
        if abs(w) < 1e-9:
            out[k + 1] = (x + v * dt * math.cos(th), y + v * dt * math.sin(th), th)
        else:
            th1 = th + w * dt
            out[k + 1] = (x + v / w * (math.sin(th1) - math.sin(th)), y - v / w * (math.cos(th1) - math.cos(th)),
                          th1)
    return out


class BasePlanner:
    """The MPC of the module docstring. Variables z = [v (N), omega (N), e_1..e_N (3 N), s (N)]; the inputs'
    limits are proxsuite box constraints, the reach, edge-rate and keep-out rows general ones; the keep-out is
    soft (slacks s >= 0 at a heavy cost): the person can walk into the base faster than a unicycle can back away,
    and the plan must still solve."""

    def __init__(self, reach: Reach, settings: PlannerSettings = PlannerSettings()):
        self.reach, self.s = reach, settings
        N = settings.steps
        self.n = 6 * N
        self.n_in = 3 * N + N  # edge rate, keep-out (the reach is a box on the edges)
        self._qp = proxsuite.proxqp.dense.QP(self.n, 0, self.n_in, True)
        st = self._qp.settings
        st.eps_abs, st.eps_rel, st.max_iter, st.verbose = 1e-4, 0.0, MAX_ITER, False
        st.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START
        self._initialised = False
        self.previous: Plan | None = None
        self.solves = 0
        self.failures = 0
        # constant structure: cumulative sums, differences, the reach and edge-rate rows
        self._L = np.tril(np.ones((N, N)))
        Dm = np.eye(N, k=1)[:-1] - np.eye(N)[:-1]  # (N - 1, N): x_{k+1} - x_k
        smooth = settings.weight_smooth * Dm.T @ Dm + settings.weight_input * np.eye(N)
        self._H_inputs = np.kron(np.eye(2), smooth)
        self._C_const = np.zeros((3 * N, self.n))
        self._C_const[:, 2 * N:5 * N] = np.kron(np.eye(N) - np.eye(N, k=-1), np.eye(3))

    def reset(self) -> None:
        self.previous = None

    def _nominal(self, t: float, edge0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Linearisation point: the previous plan's inputs and edges shifted to start at t, else rest."""
        N, dt = self.s.steps, self.s.dt
        p = self.previous
        if p is None or t - p.t >= p.horizon or t < p.t:
            return np.zeros((N, 2)), np.tile(edge0, (N, 1))
        idx = np.clip(np.floor((t - p.t) / dt + 1e-9).astype(int) + np.arange(N), 0, N - 1)
        return p.inputs[idx].copy(), p.edge[1:][idx].copy()

    def plan(self, t: float, base0, edge0, desired: Twist, hands_ahead: float = 0.3, passes: int = 1) -> Plan:
        """The plan from time t [s], base pose base0 (3,) and current edge pose edge0 (3,) (both measured),
        following the desired frame's predicted twist; the person's hands are ``hands_ahead`` [m] ahead of the
        desired frame (along its x axis), and the base keeps ``keep_out`` from them. Raises PlanError when the
        QP does not solve (and forgets the previous plan)."""
        t0 = time.perf_counter()
        N, dt = self.s.steps, self.s.dt
        base0, edge0 = np.asarray(base0, dtype=float), np.asarray(edge0, dtype=float)
        if not (np.all(np.isfinite(base0)) and np.all(np.isfinite(edge0))):
            raise PlanError("the base or edge pose is not finite")
        D = desired.at(t + dt * np.arange(N + 1))
        u_bar, e_bar = self._nominal(t, edge0)
        iterations = 0
        try:
            for _ in range(passes):
                z, it = self._solve_once(base0, edge0, D, u_bar, e_bar, hands_ahead)
                iterations += it
                u_bar, e_bar = z[:2 * N].reshape(2, N).T.copy(), z[2 * N:5 * N].reshape(N, 3).copy()
        except PlanError:
            self.previous = None
            raise
        plan = Plan(t, dt, u_bar, rollout(base0, u_bar, dt), np.vstack([edge0, e_bar]), D,
                    (time.perf_counter() - t0) * 1e3, iterations)
        self.previous = plan
        self.solves += 1
        return plan

    def _solve_once(self, base0, edge0, D, u_bar, e_bar, hands_ahead):
        H, g, C, lo, hi, lb, ub = self.problem(base0, edge0, D, u_bar, e_bar, hands_ahead)
        qp = self._qp
        if self._initialised:
            qp.update(H, g, None, None, C, lo, hi, lb, ub)
        else:
            qp.init(H, g, None, None, C, lo, hi, lb, ub)
            self._initialised = True
        qp.solve(np.concatenate([u_bar[:, 0], u_bar[:, 1], e_bar.ravel(), np.zeros(len(u_bar))]), None, None)
        res = qp.results
        if res.info.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED or not np.all(np.isfinite(res.x)):
            self.failures += 1
            raise PlanError(f"plan QP: {res.info.status}")
        return res.x.copy(), res.info.iter

    def problem(self, base0, edge0, D, u_bar, e_bar, hands_ahead):
        """The QP of one pass, linearised about (u_bar (N, 2), e_bar (N, 3)): min 1/2 z'Hz + g'z subject to
        lo <= C z <= hi and lb <= z <= ub, for desired frames D (N + 1, 3)."""
        s, N, dt, n, L = self.s, self.s.steps, self.s.dt, self.n, self._L
        iv, iw, ie = 0, N, 2 * N
        nominal = rollout(base0, u_bar, dt)  # (N + 1, 3): the base along the linearisation point
        th_bar = nominal[:, 2]
        # theta_k (k = 1..N) = theta_0 + dt sum_{j<k} omega_j: Th z + theta_0
        Th = np.zeros((N, n))
        Th[:, iw:iw + N] = dt * L
        Th_prev = np.vstack([np.zeros((1, n)), Th[:-1]])  # theta_j, j = 0..N-1
        c, sn, vb = np.cos(th_bar[:N]), np.sin(th_bar[:N]), u_bar[:, 0]
        # x_k = x0 + dt sum_{j<k} [c_j v_j - vb_j s_j (theta_j - th_bar_j)]; y with s_j, +vb_j c_j
        dth_c = base0[2] - th_bar[:N]
        Xv, Yv = np.zeros((N, n)), np.zeros((N, n))
        Xv[:, iv:iv + N], Yv[:, iv:iv + N] = dt * L * c, dt * L * sn
        X = Xv - dt * L @ ((vb * sn)[:, None] * Th_prev)
        Y = Yv + dt * L @ ((vb * c)[:, None] * Th_prev)
        X0 = base0[0] - dt * L @ (vb * sn * dth_c)
        Y0 = base0[1] + dt * L @ (vb * c * dth_c)
        # task frame k: (x_k, y_k) + R(th_bar_k) e_k + R'(th_bar_k) e_bar_k (theta_k - th_bar_k); yaw theta_k + e_k
        ck, sk = np.cos(th_bar[1:]), np.sin(th_bar[1:])
        ex, ey = e_bar[:, 0], e_bar[:, 1]
        dR0, dR1 = -sk * ex - ck * ey, ck * ex - sk * ey
        th_c = base0[2] - th_bar[1:]
        k3 = ie + 3 * np.arange(N)
        rows = np.arange(N)
        Px = X + dR0[:, None] * Th
        Px[rows, k3], Px[rows, k3 + 1] = ck, -sk
        Py = Y + dR1[:, None] * Th
        Py[rows, k3], Py[rows, k3 + 1] = sk, ck
        Pyaw = Th.copy()
        Pyaw[rows, k3 + 2] = 1.0
        cx, cy = X0 + dR0 * th_c - D[1:, 0], Y0 + dR1 * th_c - D[1:, 1]
        cyaw = base0[2] - D[1:, 2]
        x = th_bar[1:] + e_bar[:, 2] - D[1:, 2]  # the desired yaw, unwrapped near the linearised one
        cyaw = cyaw + wrap(x) - x
        wp, wy, wc = s.weight_position, s.weight_yaw, s.weight_carry
        H = wp * (Px.T @ Px + Py.T @ Py) + wy * Pyaw.T @ Pyaw
        g = wp * (Px.T @ cx + Py.T @ cy) + wy * Pyaw.T @ cyaw
        H[ie:ie + 3 * N, ie:ie + 3 * N] += wc * np.eye(3 * N)
        g[ie:ie + 3 * N] -= wc * np.tile(self.reach.carry, N)
        H[ie + 3 * N:, ie + 3 * N:] += SLACK_WEIGHT * np.eye(N)
        H[:ie, :ie] += self._H_inputs
        H += 1e-9 * np.eye(n)
        # boxes: the inputs within their limits and the trust region; the edges free
        lb, ub = np.full(n, -UNBOUNDED), np.full(n, UNBOUNDED)
        lb[ie + 3 * N:] = 0.0
        lb[iv:iw], ub[iv:iw] = np.maximum(-s.max_linear, vb - s.trust), np.minimum(s.max_linear, vb + s.trust)
        lb[iw:ie] = np.maximum(-s.max_angular, u_bar[:, 1] - s.trust)
        ub[iw:ie] = np.minimum(s.max_angular, u_bar[:, 1] + s.trust)
        # reach: each edge in the box of the yaw slices around its nominal yaw, its yaw held within half a slice of
        # it (the next pass re-linearises); an edge outside (a measured one, or the plan's last) comes back at the
        # edge rate
        steps = np.arange(1, N + 1)
        rate = s.edge_rate * dt
        half = 0.5 * self.reach.step
        yaw_c = np.clip(e_bar[:, 2], -self.reach.yaw_max, self.reach.yaw_max)
        boxes = np.array([self.reach.box(y, half) for y in yaw_c])
        reach_lo = np.column_stack([boxes[:, 0], boxes[:, 2], np.maximum(yaw_c - half, -self.reach.yaw_max)])
        reach_hi = np.column_stack([boxes[:, 1], boxes[:, 3], np.minimum(yaw_c + half, self.reach.yaw_max)])
        slack = steps[:, None] * rate
        reach_lo = np.minimum(reach_lo, edge0 + slack)  # reachable from edge0 at the edge rate
        reach_hi = np.maximum(reach_hi, edge0 - slack)
        lb[ie:ie + 3 * N], ub[ie:ie + 3 * N] = reach_lo.ravel(), reach_hi.ravel()
        lo, hi = np.full(self.n_in, -UNBOUNDED), np.full(self.n_in, UNBOUNDED)
        lo[:3 * N], hi[:3 * N] = -rate, rate
        lo[:3] += edge0
        hi[:3] += edge0
        # keep-out, linearised: n_k . (b_k - hands_k) >= keep_out, n_k from the hands to the nominal base
        b_bar = nominal[1:, :2]
        heading = np.column_stack([np.cos(D[:, 2]), np.sin(D[:, 2])])
        hands = D[:, :2] + hands_ahead * heading
        away = b_bar - hands[1:]
        nrm = away / np.maximum(np.linalg.norm(away, axis=1), 1e-6)[:, None]
        now_dist = float(np.linalg.norm(base0[:2] - hands[0]))
        need = np.minimum(s.keep_out, now_dist + steps * dt * s.max_linear)  # already too close: get out
        keep = nrm[:, :1] * X + nrm[:, 1:] * Y
        keep[np.arange(N), ie + 3 * N + np.arange(N)] = 1.0
        C = np.vstack([self._C_const, keep])
        lo[3 * N:] = need - (nrm[:, 0] * (X0 - hands[1:, 0]) + nrm[:, 1] * (Y0 - hands[1:, 1]))
        return H, g, C, lo, hi, lb, ub


def planar(p: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(x, y, yaw) of a frame: its position's x, y and the heading of its x axis."""
    return np.array([float(p[0]), float(p[1]), math.atan2(float(R[1, 0]), float(R[0, 0]))])


def in_base(base, pose) -> np.ndarray:
    """A planar pose (3,) in odom, written in base_link of the base pose (3,)."""
    c, s = math.cos(base[2]), math.sin(base[2])
    dx, dy = pose[0] - base[0], pose[1] - base[1]
    return np.array([c * dx + s * dy, -s * dx + c * dy, float(wrap(pose[2] - base[2]))])


class PredictiveLayer:
    """The twist model and the base planner run at ``rate`` [Hz]: what the task controller node calls.

    :meth:`add` takes each new desired frame; :meth:`update` re-plans when a period has passed (and says why
    not in :attr:`reason`); :meth:`base_command` is the plan's (v, omega) for now, None without a usable plan
    (no fit, a failed solve, or a plan past its horizon): the reactive law alone then.
    """

    def __init__(self, reach: Reach, settings: PlannerSettings = PlannerSettings(), rate: float = 10.0,
                 model: TwistModel | None = None, hands_ahead: float = 0.3):
        if not rate > 0:
            raise ValueError("rate must be positive")
        self.model = model or TwistModel()
        self.planner = BasePlanner(reach, settings)
        self.period, self.hands_ahead = 1.0 / rate, hands_ahead
        self.plan: Plan | None = None
        self.t_next = -math.inf
        self.reason = "no plan yet"
        self.counts = {"plans": 0, "plan_failures": 0, "plan_refused": 0, "plan_overruns": 0}
        self.solve_ms: list[float] = []  # the recent solve times (bounded)

    def reset(self, reason: str) -> None:
        self.model.reset()
        self.planner.reset()
        self.plan, self.reason = None, reason

    def drop(self, reason: str) -> None:
        """Forget the plan (not the person's history): the next update plans afresh."""
        if self.plan is not None:
            self.plan, self.reason = None, reason
            self.planner.reset()

    def add(self, t: float, frame) -> None:
        self.model.add(t, planar(frame.p, frame.R))

    def due(self, now: float) -> bool:
        """Whether :meth:`update` would re-plan at ``now`` (a period has passed since the last)."""
        return now >= self.t_next

    def update(self, now: float, base, edge) -> None:
        """Re-plan if due: base pose (3,) in odom, edge (3,) the grippers' task frame in base_link."""
        if not self.due(now):
            return
        self.t_next = now + self.period
        twist = self.model.fit()
        if twist is None:
            self.counts["plan_refused"] += 1
            self.plan, self.reason = None, f"no prediction: {self.model.why}"
            self.planner.reset()
            return
        try:
            plan = self.planner.plan(now, base, edge, twist, self.hands_ahead)
        except PlanError as err:
            self.counts["plan_failures"] += 1
            self.plan, self.reason = None, f"plan failed: {err}"
            return
        self.counts["plans"] += 1
        self.counts["plan_overruns"] += plan.solve_ms > 1e3 * self.period
        self.solve_ms = (self.solve_ms + [plan.solve_ms])[-200:]
        self.plan, self.reason = plan, ""

    def base_command(self, now: float) -> np.ndarray | None:
        if self.plan is None:
            return None
        u = self.plan.input_at(now)
        if u is None:
            self.reason = "the plan is older than its horizon"
        return u
