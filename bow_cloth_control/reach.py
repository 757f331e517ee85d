"""Where both grippers can hold the sheet's edge relative to the base, from the URDF (pure).

An *edge pose* is the robot task frame (eq. 1) written in ``base_link``: its centre (x, y) [m] at the carry
height, its yaw [rad] (the direction of its x axis, towards the person; 0 = straight ahead) and the
grippers' separation w [m]. The grippers hold it with the orientation offsets of eq. 7 captured in the
carry posture, so a yawed edge needs both grippers yawed by as much. It is *reachable* when both arms
have joint positions inside their limits (less the QP's margin) that put the gripper tips there, the tips
keep the QP's self-collision clearances (ahead of the torso, above the chair, apart), and the arms do not
cross (their skeletons ``arms`` apart: an edge turned past ~90 deg would otherwise be held with the left
gripper on the right).

:func:`reach_grid` maps that set on a grid, yaw by yaw; :func:`slice_boxes` keeps a box of it per yaw, what the
predictive layer plans in (``config/edge_reach.json``); :func:`orbit_shortfall`, :func:`edge_rates` and
:func:`zigzag_estimate` ask what it allows a person turning in place (``docs/control.md``, "Rotating in place").
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from bow_cloth_control.kinematics import ArmChain, BowKinematics
from bow_cloth_control.predictive import Reach
from bow_cloth_control.quaternions import R2q, q2R, quat_conj, quat_multiply
from bow_cloth_control.reference import fk_jacobian
from bow_cloth_control.task_frame import task_frame
from bow_cloth_control.wholebody_qp import closest_points

POSITION_TOL = 2e-3  # [m] a tip this close to its target counts as there
ANGLE_TOL = 0.02  # [rad] the same for its orientation
ANGLE_SCALE = 0.1  # [m/rad] orientation residuals weigh like this many metres per radian


@dataclass(frozen=True)
class Clearances:
    """The QP's self-collision rows (``QpLimits``) and its joint margin, in the torso frame [m] / [rad]."""

    joint_margin: float = 0.05
    torso: float = 0.30  # gripper x >= this
    chair: float = -0.05  # gripper z >= this
    grippers: float = 0.10  # |p_left - p_right| >= this
    arms: float = 0.15  # [m] between the two arms' skeletons (upper arm, forearm, wrist): they must not cross


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class EdgeReach:
    """Inverse kinematics of an edge pose for both arms, with the offsets of the carry posture ``q_carry`` (14,)."""

    def __init__(self, kin: BowKinematics, q_carry: np.ndarray, clearances: Clearances = Clearances()):
        self.kin, self.clear = kin, clearances
        self.q_carry = np.asarray(q_carry, dtype=float)
        (R_l, p_l, _), (R_r, p_r, _) = kin.grippers(self.q_carry, (0.0, 0.0, 0.0))
        frame = task_frame(p_l, p_r)  # in base_link: the base is at the origin
        q_inv = quat_conj(frame.quat_wxyz)
        self.offsets = (q2R(quat_multiply(q_inv, R2q(R_l))), q2R(quat_multiply(q_inv, R2q(R_r))))
        self.carry = (float(frame.p[0]), float(frame.p[1]), 0.0, float(frame.w))
        self.height = float(frame.p[2])
        self.T_torso_base = np.linalg.inv(kin.T_base_torso)
        m = clearances.joint_margin
        self._bounds = [(c.lower + m, c.upper - m) for c in (kin.left, kin.right)]

    def targets(self, x: float, y: float, yaw: float, w: float):
        """Per arm (R (3, 3), p (3,)) of the gripper tip in the torso frame for the edge pose."""
        R_edge = rot_z(yaw)
        centre = np.array([x, y, self.height])
        out = []
        for side, offset in ((0.5, self.offsets[0]), (-0.5, self.offsets[1])):
            p = centre + side * w * R_edge[:, 1]
            out.append((self.T_torso_base[:3, :3] @ (R_edge @ offset), self.T_torso_base[:3, :3] @ p
                        + self.T_torso_base[:3, 3]))
        return out

    def clear_of_body(self, targets) -> bool:
        (_, p_l), (_, p_r) = targets
        c = self.clear
        return (min(p_l[0], p_r[0]) >= c.torso and min(p_l[2], p_r[2]) >= c.chair
                and float(np.linalg.norm(p_l - p_r)) >= c.grippers)

    @staticmethod
    def _residual(chain: ArmChain, R_t: np.ndarray, p_t: np.ndarray):
        def f(q):
            R, p, _ = fk_jacobian(chain, q)
            E = R_t.T @ R  # the tip's rotation error, small-angle vector of its skew part
            e = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
            return np.concatenate([p - p_t, ANGLE_SCALE * e])

        def jac(q):
            R, p, J = fk_jacobian(chain, q)
            # e = vee(E - E^T) / 2 with E = R_t^T R; dR = [omega] R gives de = (tr(E) I - E) R_t^T omega / 2
            E = R_t.T @ R
            return np.vstack([J[3:], ANGLE_SCALE * 0.5 * (np.trace(E) * np.eye(3) - E) @ R_t.T @ J[:3]])
        return f, jac

    def solve_arm(self, arm: int, R_t: np.ndarray, p_t: np.ndarray, seeds) -> tuple[np.ndarray | None, float]:
        """Joint positions (7,) reaching the target within tolerance from the first seed that does, or None;
        with the best position error [m] seen."""
        from scipy.optimize import least_squares  # here: the task controller reads reach files, never solves one

        chain = (self.kin.left, self.kin.right)[arm]
        lo, hi = self._bounds[arm]
        f, jac = self._residual(chain, R_t, p_t)
        best = math.inf
        for seed in seeds:
            sol = least_squares(f, np.clip(seed, lo, hi), jac=jac, bounds=(lo, hi), method="dogbox", xtol=1e-10,
                                ftol=1e-10, gtol=1e-10, max_nfev=100)
            r = sol.fun
            err_p, err_a = float(np.linalg.norm(r[:3])), float(np.linalg.norm(r[3:])) / ANGLE_SCALE
            best = min(best, err_p)
            if err_p <= POSITION_TOL and err_a <= ANGLE_TOL:
                return sol.x, err_p
        return None, best

    def solve(self, x: float, y: float, yaw: float, w: float, seeds=None, steps: int = 6) -> np.ndarray | None:
        """Both arms' joints (14,) holding the edge pose, or None when it is out of reach. Tried from the seeds
        (14,) and the carry posture, then by continuation: the edge moved from its carry pose in ``steps``, each
        solve seeded by the last (the way the arms would get there)."""
        targets = self.targets(x, y, yaw, w)
        if not self.clear_of_body(targets):
            return None
        seeds = [self.q_carry] if seeds is None else list(seeds) + [self.q_carry]
        q = self._solve_targets(targets, seeds)
        if q is not None or steps < 2:
            return q
        q = self.q_carry
        start = np.array(self.carry)
        for s in np.linspace(0.0, 1.0, steps + 1)[1:]:
            ex, ey, eyaw, ew = start + s * (np.array([x, y, yaw, w]) - start)
            q = self._solve_targets(self.targets(ex, ey, eyaw, ew), [q])
            if q is None:
                return None
        return q

    def _solve_targets(self, targets, seeds) -> np.ndarray | None:
        q = []
        for arm, (R_t, p_t) in enumerate(targets):
            qa, _ = self.solve_arm(arm, R_t, p_t, [s[7 * arm:7 * arm + 7] for s in seeds])
            if qa is None:
                return None
            q.append(qa)
        q = np.concatenate(q)
        return q if self.arms_apart(q) >= self.clear.arms else None

    def arms_apart(self, q: np.ndarray) -> float:
        """The smallest distance [m] between a segment of the left arm's skeleton and one of the right's."""
        (P_l, _), (P_r, _) = self.kin.arm_skeletons(q, (0.0, 0.0, 0.0))
        best = math.inf
        for i in range(len(P_l) - 1):
            for j in range(len(P_r) - 1):
                s, t = closest_points(P_l[i], P_l[i + 1], P_r[j], P_r[j + 1])
                d = (P_l[i] + s * (P_l[i + 1] - P_l[i])) - (P_r[j] + t * (P_r[j + 1] - P_r[j]))
                best = min(best, float(np.linalg.norm(d)))
        return best


@dataclass(frozen=True)
class ReachGrid:
    """Reachability of edge poses on a grid: ``ok`` (n_yaw, n_x, n_y) over ``yaws`` [rad], ``xs``, ``ys`` [m]
    in base_link, at width ``w`` [m]."""

    yaws: np.ndarray
    xs: np.ndarray
    ys: np.ndarray
    w: float
    ok: np.ndarray

    def yaw_range(self) -> tuple[float, float]:
        """The smallest and largest yaw [rad] with any reachable centre."""
        any_ok = self.ok.any(axis=(1, 2))
        if not any_ok.any():
            return math.nan, math.nan
        return float(self.yaws[any_ok].min()), float(self.yaws[any_ok].max())


def reach_grid(reach: EdgeReach, yaws, xs, ys, w: float) -> ReachGrid:
    """Map :meth:`EdgeReach.solve` over the grid; each cell is seeded with its reachable neighbours' joints
    (the set is explored outwards from the carry posture, so the solver starts near a solution)."""
    yaws, xs, ys = (np.asarray(a, dtype=float) for a in (yaws, xs, ys))
    ok = np.zeros((len(yaws), len(xs), len(ys)), dtype=bool)
    prev: dict = {}  # the previous yaw's solutions
    for k, yaw in enumerate(yaws):
        sols: dict = {}
        # visit cells nearest the carry centre first, so every cell has a solved neighbour to start from
        order = sorted(((i, j) for i in range(len(xs)) for j in range(len(ys))),
                       key=lambda ij: (xs[ij[0]] - reach.carry[0]) ** 2 + (ys[ij[1]] - reach.carry[1]) ** 2)
        for i, j in order:
            seeds = [sols[n] for n in ((i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1)) if n in sols]
            if (i, j) in prev:
                seeds.append(prev[(i, j)])
            q = reach.solve(xs[i], ys[j], yaw, w, seeds[:3], steps=0)
            if q is not None:
                sols[(i, j)], ok[k, i, j] = q, True
        prev = sols
    return ReachGrid(yaws, xs, ys, float(w), ok)


def orbit_x(yaw: float, radius: float) -> float:
    """The edge's x [m] in base_link on a steady orbit around a person turning in place: a unicycle's heading is
    tangent to its circle, so the turning axis is abeam of base_link (x = 0), and the edge faces it ``radius``
    [m] away: x = -radius cos(yaw), whatever the orbit's size (which sets y)."""
    return -radius * math.cos(yaw)


def orbit_shortfall(grid: ReachGrid, radius: float) -> np.ndarray:
    """Per yaw of ``grid``: how far [m] the reachable centres fall short of the steady orbit's x (0 when a
    reachable cell lies within half a grid step of it; NaN where nothing is reachable at that yaw)."""
    step = float(grid.xs[1] - grid.xs[0]) if len(grid.xs) > 1 else 0.0
    out = np.full(len(grid.yaws), np.nan)
    for k, yaw in enumerate(grid.yaws):
        xs = grid.xs[np.argwhere(grid.ok[k])[:, 0]]
        if len(xs):
            gap = float(np.min(np.abs(xs - orbit_x(yaw, radius))))
            out[k] = 0.0 if gap <= 0.5 * step else gap
    return out


def largest_box(ok: np.ndarray, anchor: tuple[int, int], prefer=None) -> tuple[int, int, int, int] | None:
    """The best axis-aligned rectangle of True cells of ``ok`` (n_x, n_y) containing ``anchor`` (i, j): (i0, i1,
    j0, j1), inclusive; None if the anchor cell is False. Best = the most cells, or the highest ``prefer(i0, i1,
    j0, j1)`` if given. Exhaustive over the rectangles, by a summed-area table."""
    if not ok[anchor]:
        return None
    S = np.zeros((ok.shape[0] + 1, ok.shape[1] + 1), dtype=int)
    S[1:, 1:] = ok.astype(int).cumsum(0).cumsum(1)
    ai, aj = anchor
    best, out = -math.inf, None
    for i0 in range(ai + 1):
        for i1 in range(ai, ok.shape[0]):
            for j0 in range(aj + 1):
                for j1 in range(aj, ok.shape[1]):
                    area = (i1 - i0 + 1) * (j1 - j0 + 1)
                    if S[i1 + 1, j1 + 1] - S[i0, j1 + 1] - S[i1 + 1, j0] + S[i0, j0] != area:
                        break  # a wider j1 holds the same False cell
                    score = area if prefer is None else prefer(i0, i1, j0, j1)
                    if score > best:
                        best, out = score, (i0, i1, j0, j1)
    return out


def slice_boxes(grid: ReachGrid, carry: tuple[float, float], keep: float = 0.15) -> np.ndarray:
    """Per yaw of ``grid`` (from 0, in order): [yaw, x_lo, x_hi, y_lo, y_hi], a box of reachable cells around the
    reachable cell nearest the previous yaw's box centre (the carry centre for yaw 0), the largest once weighed
    by exp(-d / keep) for the distance d [m] of its centre from the previous one: the boxes follow one connected
    part of the set as the yaw grows (the part that keeps the person beside the robot, not in front of it). The
    box spans the reachable cells' centres. Stops at the first yaw with nothing reachable."""
    rows, centre = [], np.asarray(carry, dtype=float)
    for k, yaw in enumerate(grid.yaws):
        cells = np.argwhere(grid.ok[k])
        if not len(cells):
            break
        pts = np.column_stack([grid.xs[cells[:, 0]], grid.ys[cells[:, 1]]])
        i, j = cells[int(np.argmin(np.sum((pts - centre) ** 2, axis=1)))]

        def prefer(i0, i1, j0, j1, c=centre):
            mid = np.array([0.5 * (grid.xs[i0] + grid.xs[i1]), 0.5 * (grid.ys[j0] + grid.ys[j1])])
            return (i1 - i0 + 1) * (j1 - j0 + 1) * math.exp(-float(np.linalg.norm(mid - c)) / keep)
        i0, i1, j0, j1 = largest_box(grid.ok[k], (int(i), int(j)), prefer)
        rows.append([float(yaw), grid.xs[i0], grid.xs[i1], grid.ys[j0], grid.ys[j1]])
        centre = np.array([0.5 * (grid.xs[i0] + grid.xs[i1]), 0.5 * (grid.ys[j0] + grid.ys[j1])])
    return np.array(rows, dtype=float)


def walkable_slices(reach: EdgeReach, slices: np.ndarray, w: float) -> np.ndarray:
    """The slices up to the first whose box centre the arms cannot reach from the previous slice's centre (inverse
    kinematics seeded by the last solution, from the carry posture on): the yaws the arms can turn the edge through
    without a jump between solution branches. The grid finds cells beyond (its seeds come from every neighbour),
    but a motion from the carry posture does not get there."""
    q_prev = reach.q_carry
    for k, (yaw, x_lo, x_hi, y_lo, y_hi) in enumerate(slices):
        q = reach.solve(0.5 * (x_lo + x_hi), 0.5 * (y_lo + y_hi), yaw, w, seeds=[q_prev])
        if q is None:
            return slices[:k]
        q_prev = q
    return slices


def write_reach(path, slices: np.ndarray, carry, about: dict) -> None:
    """The yaw slices' boxes and the carry pose as JSON (``config/edge_reach.json``), with what they came from."""
    data = {"what": "the arms' reach for the predictive layer: per edge yaw [rad] in base_link, a box x_lo, x_hi, "
                    "y_lo, y_hi [m] both grippers reach (negative yaws: mirrored in y); written by "
                    "`bow-cloth reach --write` (bow_cloth_control/reach.py)",
            "about": about, "carry": [round(float(v), 6) for v in carry],
            "slices": np.round(np.asarray(slices, dtype=float), 6).tolist()}
    with open(path, "w") as f:
        json.dump(data, f, indent=1)
        f.write("\n")


def read_reach(path) -> Reach:
    """:class:`~bow_cloth_control.predictive.Reach` from a file of :func:`write_reach`; ValueError if malformed."""
    try:
        with open(path) as f:
            data = json.load(f)
        slices, carry = (np.asarray(data[k], dtype=float) for k in ("slices", "carry"))
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError) as err:
        raise ValueError(f"{path}: not an edge reach file ({err})") from None
    if slices.ndim != 2 or slices.shape[1] != 5 or len(slices) < 1 or carry.shape != (3,) \
            or not (np.all(np.isfinite(slices)) and np.all(np.isfinite(carry))):
        raise ValueError(f"{path}: slices must be (k, 5) rows [yaw, x_lo, x_hi, y_lo, y_hi], carry (3,), all finite")
    yaws = slices[:, 0]
    if yaws[0] != 0.0 or (len(yaws) > 1 and not np.allclose(np.diff(yaws), yaws[1] - yaws[0])) \
            or np.any(slices[:, 1] > slices[:, 2]) or np.any(slices[:, 3] > slices[:, 4]):
        raise ValueError(f"{path}: the slices must start at yaw 0, be evenly spaced and hold boxes with lo <= hi")
    reach = Reach(slices, carry)
    if not reach.contains(carry):
        raise ValueError(f"{path}: the carry pose {carry.tolist()} lies outside its slice's box")
    return reach


def edge_rates(e: np.ndarray, v: float, omega: float, turn: float, radius: float) -> np.ndarray:
    """d/dt of e = (x, y, yaw), the desired edge written in base_link, while the person turns in place at ``turn``
    [rad/s] with the edge ``radius`` [m] from their turning axis and the base drives (v [m/s], omega [rad/s]):

        x' = radius turn sin(yaw) - v + omega y,   y' = -radius turn cos(yaw) - omega x,   yaw' = turn - omega.

    The base cannot move sideways, so y changes only by turning: with P_x = x + radius cos(yaw) (how far ahead
    the person's axis is), y' = -turn P_x + yaw' x."""
    x, y, yaw = (float(a) for a in e)
    return np.array([radius * turn * math.sin(yaw) - v + omega * y, -radius * turn * math.cos(yaw) - omega * x,
                     turn - omega])


@dataclass(frozen=True)
class ZigzagEstimate:
    """The fastest turn [rad/s] a zig-zag of this family can follow with the edge exactly on the desired one:
    yaw swept over [-yaw_max, yaw_max], back and forth, at ``x_far`` while it grows and ``x_near`` while it falls."""

    turn: float
    yaw_max: float
    x_near: float
    x_far: float
    cycle_s: float


def zigzag_estimate(grid: ReachGrid, radius: float, v_max: float, omega_max: float) -> ZigzagEstimate:
    """The best cycle of :class:`ZigzagEstimate`'s family on ``grid``. Over a cycle y must come back, so
    turn * int P_x dt = closed integral of x d(yaw) (the area the cycle encloses in the (yaw, x) plane). The yaw
    grows at turn + omega_max (the base turning back the other way) at x_far, falls at omega_max - turn at x_near
    (the base turning with the person, faster), and x moves between them at v_max; x_near and x_far are the
    x-range every yaw of the sweep can reach. Not an upper bound over every motion: an estimate from the reach
    set of what a planned reorientation sequence can do."""
    best = ZigzagEstimate(0.0, math.nan, math.nan, math.nan, math.nan)
    for k, yaw_max in enumerate(grid.yaws):
        if yaw_max <= 0:
            continue
        rows = [grid.ok[j] for j in range(len(grid.yaws)) if grid.yaws[j] <= yaw_max + 1e-9]
        xs_ok = [grid.xs[r.any(axis=1)] for r in rows]
        if any(len(x) == 0 for x in xs_ok):
            break
        x_near, x_far = max(x.min() for x in xs_ok), min(x.max() for x in xs_ok)
        if x_far <= x_near:
            continue
        sweep = 2.0 * yaw_max
        area = sweep * (x_far - x_near)
        mean_cos = math.sin(yaw_max) / yaw_max
        lo, hi = 0.0, omega_max
        for _ in range(50):  # bisection on the turn rate
            turn = 0.5 * (lo + hi)
            t_up, t_down, t_x = sweep / (omega_max + turn), sweep / (omega_max - turn), 2.0 * (x_far - x_near) / v_max
            p_x = (t_up * (x_far + radius * mean_cos) + t_down * (x_near + radius * mean_cos)
                   + t_x * (0.5 * (x_near + x_far) + radius * math.cos(yaw_max)))
            lo, hi = (turn, hi) if turn * p_x <= area else (lo, turn)
        if lo > best.turn:
            cycle = sweep / (omega_max + lo) + sweep / (omega_max - lo) + 2.0 * (x_far - x_near) / v_max
            best = ZigzagEstimate(lo, float(yaw_max), float(x_near), float(x_far), cycle)
    return best
