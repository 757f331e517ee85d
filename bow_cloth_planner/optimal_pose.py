"""Eq. 4: the robot task frame that minimises the sheet's strain for a given human task frame (pure).

    min_{psi_R} V(p(psi_R, psi_H))   s.t.   h_I(psi_R, psi_H) >= 0

V is evaluated as the fake BOW publishes it: in :class:`~bow_sim_bridge.sheet_solver.SheetSolver` with the
cloth's own solver settings (``ClothSpec.solver``: by default the authors' sheet, kLST 0.1, kDP 0.1, 5
iterations at 1/120 s), V = ``strain_all_links().V`` (eq. 3 over the structural, diagonal and bending links,
each counted from both ends), at static equilibrium: the carriers move to the candidate pose in
``move_steps`` and the sheet settles for ``settle_steps`` (1.3 s of sheet time together; V is the mean of the
last ``average_steps`` samples). Each evaluation starts from the previous one's sheet (warm start), and
results are cached. Measured: within 0.13 % of a 25 s settle after a jump across the search space, within
0.03 % after an optimiser's step, ~0.04 s per evaluation.

Reduction by symmetry. Gravity is the only external field, so V is unchanged by horizontal translations
and by rotations about the vertical: everything is expressed in the person's *level frame* L (origin at the
hands' mid-point, x horizontal towards the robot, z up). The person is then described by two numbers, the
hand separation w_H and the tilt alpha of the hand line about x (the hands' height changes V not at all
while the sheet clears the floor, and enters only the reach constraint, fixed at the fake BOW's 0.845 m; the
evaluator holds L that high, so the solver's floor is where the fake BOW's is). The robot frame faces the
person (yaw pi in L) on the line through the person's frame (d_y = 0): a square stance, an assumption of
ours. Measured around the table's optima: at alpha = 0 a sideways offset (2-4 cm) or a yaw (5-10 deg) raises
V; with the hands tilted it need not: at w_H 0.4 m, alpha 30 deg, d_y = 7 cm towards the higher hand's side
lowers V by 2.5 %. What is optimised: the distance d_x, the height offset d_z, the
gripper separation w_R and the tilt beta of the robot's hand line; with alpha = 0 the problem is mirror
symmetric about the vertical plane through both frames and beta = 0, so three variables. Mirror symmetry
also gives the cells of -alpha from those of +alpha (beta -> -beta).

Constraints h_I (each >= 0): no two grasped corners closer than ``min_corner_distance``; gripper separation
and tilt and height within the BOW's reach; the robot frame at least ``min_distance`` in front of the
person's. scipy's COBYLA (derivative-free: V from a simulation is slightly noisy) handles them; a
compass search (poll +-step along each variable, halve the step when nothing improves) then polishes the
result, since COBYLA's linear models stall on the flat, noisy parts of V.
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from bow_sim_bridge.cloth import ClothMesh, ClothSpec, Strain, transform
from bow_sim_bridge.sheet_solver import SheetDiverged, SheetSolver


@dataclass(frozen=True)
class PlannerSettings:
    move_steps: int = 20  # solver steps (spec.solver.time_step each) to bring the carriers to a candidate pose
    settle_steps: int = 140  # then to settle; the last samples are taken within these
    average_steps: int = 3  # V is averaged over this many samples ...
    sample_every: int = 10  # ... this many steps apart, the last one at the end of the settle
    min_corner_distance: float = 0.15  # [m]
    min_distance: float = 0.30  # [m] robot frame in front of the person's (d_x)
    w_robot: tuple = (0.20, 0.70)  # [m] gripper separation the BOW can hold
    tilt_robot_deg: float = 30.0  # [deg] largest tilt of the robot's hand line
    hand_height: float = 0.845  # [m] the person's hands above the floor
    gripper_height: tuple = (0.55, 1.15)  # [m] the grippers' reach above the floor
    max_evaluations: int = 30  # COBYLA's budget
    rhobeg: float = 0.03  # [m] COBYLA's first trust region ...
    rhoend: float = 0.002  # [m] ... and its last: it stops there
    polish_step: float = 0.04  # [m] then a compass search from this step ...
    polish_min_step: float = 0.01  # [m] ... halved down to this one
    polish_evaluations: int = 30
    # a cell started from its neighbour's optimum (the table's rows) is near its own: smaller steps, fewer evaluations
    warm_max_evaluations: int = 16
    warm_rhobeg: float = 0.01  # [m]
    warm_polish_step: float = 0.01  # [m]


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


ROT_Z_PI = np.diag([-1.0, -1.0, 1.0])


@dataclass(frozen=True)
class RobotPose:
    """The robot task frame in the person's level frame L: d_x, d_z [m], w_R [m], beta [rad] (yaw pi, d_y 0)."""

    d_x: float
    d_z: float
    w: float
    beta: float = 0.0

    def frame(self) -> tuple[np.ndarray, np.ndarray]:
        """(p (3,), R (3, 3)) of psi_R in L: x towards the person, y from the right to the left gripper."""
        return np.array([self.d_x, 0.0, self.d_z]), ROT_Z_PI @ rot_x(self.beta)

    def grippers(self) -> tuple[np.ndarray, np.ndarray]:
        p, R = self.frame()
        return p + 0.5 * self.w * R[:, 1], p - 0.5 * self.w * R[:, 1]


def human_hands(w_h: float, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """The person's (left, right) hands in L."""
    y = rot_x(alpha)[:, 1]
    return 0.5 * w_h * y, -0.5 * w_h * y


def carriers(w_h: float, alpha: float, robot: RobotPose) -> dict:
    """corner -> T_L_carrier (4, 4): each corner's patch carried by a frame at its hand or gripper."""
    out = {}
    R_h = rot_x(alpha)
    left, right = human_hands(w_h, alpha)
    _, R_r = robot.frame()
    g_left, g_right = robot.grippers()
    for corner, R, p in (("human_left", R_h, left), ("human_right", R_h, right),
                         ("robot_left", R_r, g_left), ("robot_right", R_r, g_right)):
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, p
        out[corner] = T
    return out


def constraints(w_h: float, alpha: float, robot: RobotPose, s: PlannerSettings) -> dict:
    """h_I: name -> margin (>= 0 satisfied) [m or rad]."""
    corners = [*human_hands(w_h, alpha), *robot.grippers()]
    names = ["human_left", "human_right", "robot_left", "robot_right"]
    h = {}
    for i in range(4):
        for j in range(i + 1, 4):
            h[f"{names[i]}-{names[j]} apart"] = float(np.linalg.norm(corners[i] - corners[j]) - s.min_corner_distance)
    h["in front of the person"] = robot.d_x - s.min_distance
    h["gripper separation min"] = robot.w - s.w_robot[0]
    h["gripper separation max"] = s.w_robot[1] - robot.w
    h["gripper tilt"] = math.radians(s.tilt_robot_deg) - abs(robot.beta)
    for name, g in zip(("left", "right"), robot.grippers()):
        z = s.hand_height + g[2]
        h[f"{name} gripper height min"] = z - s.gripper_height[0]
        h[f"{name} gripper height max"] = s.gripper_height[1] - z
    return h


DIVERGED_V = 1e3  # [m^2] V of a pose the sheet diverged in: far above any held sheet's (~0.1-5)


def flat_start(spec: ClothSpec) -> RobotPose:
    """The robot's pose in L where a run starts: the flat sheet's edge, the span from the hands, level."""
    return RobotPose(spec.span, 0.0, spec.edge_held)


def flat_sheet(mesh: ClothMesh, T_world_level: np.ndarray) -> tuple[SheetSolver, dict]:
    """(a solver of the sheet lying flat from the robot's edge at :func:`flat_start` to the person's hands at the
    paper's grip, its corners attached; corner -> T_L_carrier of those grasps). ``T_world_level`` (4, 4): L in the
    solver's world."""
    spec = mesh.spec
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = ROT_Z_PI, [spec.span, 0.0, 0.0]
    solver = SheetSolver(mesh, T_world_sheet=T_world_level @ T)
    grasps = carriers(spec.edge_held, 0.0, flat_start(spec))
    for corner, Tc in grasps.items():
        solver.attach(corner, T_world_level @ Tc)
    return solver, grasps


class SheetEvaluator:
    """V(p) at equilibrium for carrier poses, in a :class:`~bow_sim_bridge.sheet_solver.SheetSolver` of its own
    (warm-started, cached).

    The level frame L is placed ``settings.hand_height`` above the world's floor, as the fake BOW holds the
    sheet, so that the solver's floor (``spec.solver.floor_height``) is where it is there. ``positions()`` and
    ``strain()`` give the sheet of the last evaluation, in L.
    """

    def __init__(self, spec: ClothSpec = ClothSpec(), settings: PlannerSettings = PlannerSettings()):
        self.mesh = ClothMesh.build(spec)
        self.settings = settings
        self.T_world_level = np.eye(4)
        self.T_world_level[2, 3] = settings.hand_height
        self.cache = {}
        self.evaluations = 0
        self.restarts = 0  # times the sheet diverged and was rebuilt
        self._reset()

    def _reset(self) -> None:
        """A flat sheet from the robot's edge (x = span in L) to the person's (x = 0), settled."""
        self.solver, self.current = flat_sheet(self.mesh, self.T_world_level)
        self._step(self.settings.settle_steps)

    def _step(self, n: int) -> None:
        for _ in range(n):
            self.solver.step()

    def _move(self, target: dict, steps: int) -> None:
        """Carry the corners from ``self.current`` to ``target`` (corner -> T_L_carrier) in ``steps`` steps."""
        start = self.current
        for k in range(1, steps + 1):
            a = k / steps
            for corner in target:  # interpolate position and (small) rotation elementwise, then re-orthonormalise
                T = (1 - a) * start[corner] + a * target[corner]
                u, _, vt = np.linalg.svd(T[:3, :3])
                T[:3, :3] = u @ vt
                self.solver.move(corner, self.T_world_level @ T)
            self.solver.step()
        self.current = target

    def evaluate(self, w_h: float, alpha: float, robot: RobotPose) -> float:
        """V [m^2] of eq. 3 over all the solver's links, at equilibrium with the carriers at this pose."""
        key = (round(w_h, 6), round(alpha, 6), round(robot.d_x, 5), round(robot.d_z, 5), round(robot.w, 5),
               round(robot.beta, 5))
        if key in self.cache:
            return self.cache[key]
        s = self.settings
        target = carriers(w_h, alpha, robot)
        settle = s.settle_steps - s.sample_every * (s.average_steps - 1)
        try:
            self._move(target, s.move_steps)
            self._step(settle)
        except SheetDiverged:  # a jump too far for one move: from the flat sheet again, four times slower
            self.restarts += 1
            self._reset()
            try:
                self._move(target, 4 * s.move_steps)
                self._step(settle)
            except SheetDiverged:  # a pose the sheet cannot be held in: the worst V, and a usable sheet again
                self._reset()
                self.cache[key] = DIVERGED_V
                return DIVERGED_V
        values = [self.solver.strain_all_links().V]
        for _ in range(s.average_steps - 1):
            self._step(s.sample_every)
            values.append(self.solver.strain_all_links().V)
        self.evaluations += 1
        v = float(np.mean(values))
        self.cache[key] = v
        return v

    def positions(self) -> np.ndarray:
        """The sheet's nodes (N, 3) [m] in L, as the last evaluation left them (a cached V moves nothing)."""
        return transform(np.linalg.inv(self.T_world_level), self.solver.positions())

    def strain(self) -> Strain:
        """Eq. 3 over all the solver's links for the sheet as the last evaluation left it."""
        return self.solver.strain_all_links()


@dataclass
class CellResult:
    w_h: float
    alpha: float
    robot: RobotPose
    V: float
    margins: dict
    evaluations: int
    seconds: float
    converged: bool
    message: str = ""
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["robot"] = asdict(self.robot)
        return d


def optimise_cell(w_h: float, alpha: float, evaluator: SheetEvaluator, start: RobotPose | None = None) -> CellResult:
    """The optimum of eq. 4 for one human configuration (w_H [m], alpha [rad]); ``start``: a neighbouring
    cell's optimum to start from (then with the ``warm_*`` settings), else the flat sheet's pose."""
    from scipy.optimize import minimize  # here: the lookup node imports this module only to read its table

    s = evaluator.settings
    span = evaluator.mesh.spec.span
    warm = start is not None
    start = start or RobotPose(span - 0.02, 0.0, w_h, -alpha)
    symmetric = abs(alpha) < 1e-12
    x0 = np.array([start.d_x, start.d_z, start.w] + ([] if symmetric else [start.beta]))
    def pose(x):
        return RobotPose(x[0], x[1], x[2], 0.0 if symmetric else x[3])
    t0, n0 = time.perf_counter(), evaluator.evaluations
    cons = [{"type": "ineq", "fun": (lambda x, k=k: constraints(w_h, alpha, pose(x), s)[k])}
            for k in constraints(w_h, alpha, start, s)]
    res = minimize(lambda x: 1e3 * evaluator.evaluate(w_h, alpha, pose(x)), x0, method="COBYLA", constraints=cons,
                   options={"maxiter": s.warm_max_evaluations if warm else s.max_evaluations,
                            "rhobeg": s.warm_rhobeg if warm else s.rhobeg, "tol": s.rhoend})
    x = np.array(res.x)
    def feasible(z):
        return min(constraints(w_h, alpha, pose(z), s).values()) >= 0.0
    if not feasible(x):
        x = x0
    v, step, used = evaluator.evaluate(w_h, alpha, pose(x)), s.warm_polish_step if warm else s.polish_step, 0
    while step >= s.polish_min_step and used < s.polish_evaluations:
        improved = False
        for i in range(len(x)):
            for sign in (1.0, -1.0):
                z = x.copy()
                z[i] += sign * step * (2.0 if i == 3 else 1.0)  # the tilt in rad: twice the step
                if not feasible(z) or used >= s.polish_evaluations:
                    continue
                vz = evaluator.evaluate(w_h, alpha, pose(z))
                used += 1
                if vz < v:
                    x, v, improved = z, vz, True
        if not improved:
            step /= 2.0
    best = pose(x)
    margins = constraints(w_h, alpha, best, s)
    return CellResult(w_h, alpha, best, evaluator.evaluate(w_h, alpha, best), margins,
                      evaluator.evaluations - n0, time.perf_counter() - t0,
                      bool(min(margins.values()) >= -1e-6), str(res.message))
