"""The sheet's start transient on the sheet alone: how V rises when the robot's grippers move from the flat
sheet's edge, where a run starts, into the table's optimal pose, for a chosen timing of that move.

A run starts with the sheet flat and unstrained between the grippers and the person's hands (V = 0); gravity
then pulls it down while the controllers bring the grippers in. How high V goes on the way depends on when and
how fast the grippers arrive, which is what :func:`simulate` varies: the grippers hold their start for ``delay``
seconds, then follow ``approach(t)``, the share [0, 1] of the way from their start to the optimum. Same frame,
sheet and grasps as the planner's :class:`~bow_cloth_planner.optimal_pose.SheetEvaluator` (the person's level
frame L at the hands' height, hands still, the paper's grip).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from bow_cloth_planner.optimal_pose import PlannerSettings, RobotPose, carriers, flat_sheet, flat_start
from bow_cloth_planner.table import PoseTable
from bow_sim_bridge.cloth import ClothMesh, ClothSpec
from bow_sim_bridge.sheet_solver import SheetDiverged

# the start transient has settled when V stays within this share of its final value (a run's summary counts the same)
SETTLED = 0.05
FINAL_WINDOW = 0.5  # [s] the final value: V's mean over the last FINAL_WINDOW


def settling_time(t: np.ndarray, V: np.ndarray, final: float) -> float | None:
    """[s] from the peak of ``V`` (n,) at times ``t`` (n,) [s] until V stays within SETTLED of ``final``: 0 when
    it never leaves that band after the peak, None when it is still outside at the end."""
    k = int(np.argmax(V))
    outside = np.flatnonzero(np.abs(V[k:] - final) > SETTLED * final)
    if not len(outside):
        return 0.0
    if k + outside[-1] == len(V) - 1:
        return None
    return float(t[k + outside[-1] + 1] - t[k])


@dataclass(frozen=True)
class Transient:
    """V(t) [m^2] of one start, every sheet step from the first (``t`` [s] from the start, (n,) each)."""

    t: np.ndarray
    V: np.ndarray
    V_star: float  # the table's optimum at the grip
    diverged: str | None = None  # why the sheet diverged, if it did (V then ends there)

    @property
    def peak(self) -> tuple[float, float]:
        """(peak V [m^2], when [s]); NaN for a sheet that diverged at its first step."""
        if not len(self.V):
            return math.nan, math.nan
        k = int(np.argmax(self.V))
        return float(self.V[k]), float(self.t[k])

    @property
    def final(self) -> float:
        """V at the end: its mean over the last FINAL_WINDOW [m^2] (NaN: no step)."""
        return float(np.mean(self.V[self.t >= self.t[-1] - FINAL_WINDOW])) if len(self.V) else math.nan

    @property
    def settling_time(self) -> float | None:
        """[s] from the peak until V stays within SETTLED of its final value (None: outside at the end, or no
        step), as the runs' ``initial_transient`` counts it."""
        return settling_time(self.t, self.V, self.final) if len(self.V) else None


def first_order(gain: float) -> Callable[[float], float]:
    """A first-order approach at ``gain`` [1/s], as eq. 5's proportional law without limits: 1 - exp(-gain t)."""
    return lambda t: 1.0 - math.exp(-gain * t)


def ramp(duration: float) -> Callable[[float], float]:
    """A straight move at constant speed, over ``duration`` [s] (0: a step into the pose at the first step)."""
    return lambda t: 1.0 if duration <= 0.0 else min(t / duration, 1.0)


def hold() -> Callable[[float], float]:
    """The grippers stay at their start."""
    return lambda t: 0.0


def _between(a: RobotPose, b: RobotPose, x: float) -> RobotPose:
    """The pose a share ``x`` of the way from ``a`` to ``b``, each of d_x, d_z, w, beta linearly."""
    return RobotPose(*(u + x * (v - u) for u, v in zip((a.d_x, a.d_z, a.w, a.beta), (b.d_x, b.d_z, b.w, b.beta))))


def simulate(table: PoseTable, approach: Callable[[float], float], delay: float = 0.0, duration: float = 3.0,
             spec: ClothSpec = ClothSpec(), settings: PlannerSettings = PlannerSettings()) -> Transient:
    """The start with the person's hands still at the paper's grip (w_H the held edge, alpha 0): the sheet flat
    from the robot's edge (x = span in L, at the hands' height, grippers the held edge apart) to the hands; the
    grippers wait ``delay`` [s], then move by ``approach(t - delay)`` towards the table's optimum; ``duration``
    [s] of sheet steps."""
    if not (math.isfinite(delay) and delay >= 0.0 and math.isfinite(duration) and duration > 0.0):
        raise ValueError(f"delay must be >= 0 and duration > 0 (finite), got {delay}, {duration}")
    w_h = spec.edge_held
    goal, _ = table.lookup(w_h, 0.0)
    start = flat_start(spec)
    T_world_level = np.eye(4)
    T_world_level[2, 3] = settings.hand_height
    solver, _ = flat_sheet(ClothMesh.build(spec), T_world_level)
    dt = spec.solver.time_step
    n = int(round(duration / dt))
    t, V = np.zeros(n), np.zeros(n)
    why = None
    for k in range(n):
        t[k] = (k + 1) * dt
        share = 0.0 if t[k] < delay else min(max(approach(t[k] - delay), 0.0), 1.0)
        for corner, T in carriers(w_h, 0.0, _between(start, goal, share)).items():
            solver.move(corner, T_world_level @ T)
        try:
            solver.step()
        except SheetDiverged as err:
            why, t, V = str(err), t[:k], V[:k]
            break
        V[k] = solver.strain_all_links().V
    return Transient(t, V, table.optimum_V(w_h, 0.0), why)


def start_distance(table: PoseTable, spec: ClothSpec = ClothSpec()) -> float:
    """[m] the farther gripper's way from its start to the table's optimum at the paper's grip."""
    goal, _ = table.lookup(spec.edge_held, 0.0)
    return float(max(np.linalg.norm(a - b) for a, b in zip(flat_start(spec).grippers(), goal.grippers())))
