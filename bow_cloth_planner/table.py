"""The lookup table of eq. 4's optima over a grid of human configurations, and its interpolation.

Grid: hand separation w_H (``W_GRID``, 15 values 2.5 cm apart) x hand-line tilt alpha (``ALPHA_GRID_DEG``,
31 values 2 deg apart) = 465 cells; only the 240 with alpha >= 0 are optimised, each alpha < 0 cell takes the
mirror image of its +alpha optimum (beta -> -beta) and the V evaluated there: the simulated sheet is not quite
mirror symmetric (its links are solved in order), so V there is 0.2-2.7 % above the +alpha cell's, while a
search from the mirrored pose lowers it by at most 0.07 %. The table file (JSON) holds the metadata
(cloth with its solver settings, planner settings, what V is, grid, optimiser, build time) and per cell the
optimum (d_x, d_z, w_R, beta), V [m^2] and the constraint margins.
"""
from __future__ import annotations

import dataclasses
import json
import math
import multiprocessing as mp
import os
import queue
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict
from pathlib import Path

import numpy as np

from bow_cloth_control.quaternions import R2q
from bow_cloth_control.task_frame import TaskFrame
from bow_cloth_planner.optimal_pose import (
    CellResult,
    PlannerSettings,
    RobotPose,
    SheetEvaluator,
    constraints,
    optimise_cell,
)
from bow_sim_bridge.cloth import ClothSpec

W_GRID = tuple(round(0.20 + 0.025 * k, 3) for k in range(15))  # [m] 0.200, 0.225 ... 0.550
ALPHA_GRID_DEG = tuple(range(-30, 31, 2))  # [deg]
FORMAT = "bow-cloth pose lookup v1"
V_MEANING = ("eq. 3 over all the solver's links (structural, diagonal, bending: SheetSolver.strain_all_links), "
             "at static equilibrium in bow_sim_bridge.sheet_solver.SheetSolver with the cloth's solver settings")


def _row(w_h: float, alphas_deg, settings_dict: dict, spec_dict: dict, start: dict | None, results) -> int:
    """Optimise one row of cells (fixed w_H, alpha ascending), warm-starting each from the last (or from
    ``start``, the row's last finished cell of an interrupted build); each cell is put on ``results`` as it
    is done. Returns the number of cells."""

    spec, settings = ClothSpec.from_dict(spec_dict), _planner_settings(settings_dict)
    evaluator = SheetEvaluator(spec, settings)
    mirror_evaluator = SheetEvaluator(spec, settings)  # its own sheet: the +alpha optimisation's history stays its own
    pose = RobotPose(**start) if start else None
    for a in alphas_deg:
        r = optimise_cell(w_h, math.radians(a), evaluator, pose)
        pose = r.robot
        cell = dict(r.to_dict(), alpha_deg=a)
        if a > 0:
            cell["mirror"] = dict(mirror_cell(r, mirror_evaluator).to_dict(), alpha_deg=-a)
        results.put(cell)
    return len(alphas_deg)


def mirror_cell(r: CellResult, evaluator: SheetEvaluator) -> CellResult:
    """The cell at -alpha from the optimum ``r`` at +alpha: its mirror image (beta -> -beta), with V and the
    constraint margins evaluated at -alpha."""
    t0, n0 = time.perf_counter(), evaluator.evaluations
    robot = dataclasses.replace(r.robot, beta=-r.robot.beta)
    v = evaluator.evaluate(r.w_h, -r.alpha, robot)
    return CellResult(r.w_h, -r.alpha, robot, v, constraints(r.w_h, -r.alpha, robot, evaluator.settings),
                      evaluator.evaluations - n0, time.perf_counter() - t0, r.converged,
                      "the mirror image of the +alpha optimum, V evaluated here")


class Progress:
    """One line of progress: a bar, cells done of the total, elapsed and estimated remaining time.

    On a terminal the line is rewritten in place; otherwise (a log file) a line is written at most every
    ``every`` seconds and at the end."""

    def __init__(self, total: int, done: int, stream, every: float = 10.0):
        self.total, self.start_done, self.stream, self.every = total, done, stream, every
        self.t0 = self.last = time.time()
        self.tty = hasattr(stream, "isatty") and stream.isatty()

    def line(self, done: int) -> str:
        elapsed = time.time() - self.t0
        new = done - self.start_done
        eta = f"ETA {elapsed / new * (self.total - done):.0f} s" if new > 0 else "ETA -"
        bar = "#" * int(30 * done / self.total)
        return f"[{bar:<30}] {done}/{self.total} cells, {elapsed:.0f} s elapsed, {eta}"

    def update(self, done: int) -> None:
        now = time.time()
        final = done >= self.total
        if self.tty:
            self.stream.write("\r" + self.line(done) + ("\n" if final else ""))
        elif final or now - self.last >= self.every:
            self.stream.write(self.line(done) + "\n")
            self.last = now
        self.stream.flush()


def build(out_path: str, spec: ClothSpec = ClothSpec(), settings: PlannerSettings = PlannerSettings(),
          jobs: int = 2, w_grid=W_GRID, alpha_grid_deg=ALPHA_GRID_DEG, log=print, progress=None) -> dict:
    """Build (or resume) the table; rows in parallel over ``jobs`` processes. Returns the table.

    Every finished cell is appended to ``<out>.partial.jsonl`` at once, so an interrupted build resumes
    from the cell it was at (warm-started from the row's last finished cell). ``progress``: the stream of
    the progress line (None: sys.stderr; False: no progress line)."""

    out = Path(out_path)
    partial = out.with_suffix(out.suffix + ".partial.jsonl")
    spec_dict, settings_dict = _jsonable(asdict(spec)), _jsonable(asdict(settings))
    done = {}
    if partial.exists():
        for line in partial.read_text().splitlines():
            try:
                c = json.loads(line)
            except json.JSONDecodeError:  # a line cut short by the interruption
                continue
            if (c.get("spec") == spec_dict and c.get("settings") == settings_dict
                    and (c.get("alpha_deg", 0) <= 0 or "mirror" in c)):  # a cell of an older build: again
                done[(c["w_h"], c["alpha_deg"])] = c
    positive = [a for a in alpha_grid_deg if a >= 0]
    total = len(w_grid) * len(positive)
    resumed = sum(1 for w in w_grid for a in positive if (w, a) in done)
    t0 = time.time()
    log(f"pose lookup: {total} cells to optimise ({resumed} already done, resuming), mirrored to "
        f"{len(w_grid) * len(alpha_grid_deg)}, over {jobs} processes -> {out}")
    bar = Progress(total, resumed, sys.stderr if progress is None else progress) if progress is not False else None
    ctx = mp.get_context("spawn")  # fresh interpreters: no forked solver or thread state
    with ctx.Manager() as manager, ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
        results = manager.Queue()
        futures = []
        for w in w_grid:
            todo = [a for a in positive if (w, a) not in done]
            if todo:
                before = [a for a in positive if a < todo[0]]
                start = done[(w, before[-1])]["robot"] if before else None
                futures.append(pool.submit(_row, w, todo, settings_dict, spec_dict, start, results))
        n = resumed
        with partial.open("a") as f:
            while n < total:
                try:
                    c = results.get(timeout=1.0)
                except queue.Empty:
                    for fut in futures:  # a worker that failed would leave its cells missing for ever
                        if fut.done() and fut.exception() is not None:
                            raise fut.exception()
                    continue
                c.update(spec=spec_dict, settings=settings_dict)
                f.write(json.dumps(c) + "\n")
                f.flush()
                done[(c["w_h"], c["alpha_deg"])] = c
                n += 1
                if bar:
                    bar.update(n)
        for fut in futures:
            fut.result()
    cells = []
    for w in w_grid:
        for a in alpha_grid_deg:
            c = dict(done[(w, a)]) if a >= 0 else dict(done[(w, -a)]["mirror"])
            for key in ("spec", "settings", "mirror"):
                c.pop(key, None)
            cells.append(c)
    table = {"format": FORMAT,
             "metadata": {"cloth": spec_dict, "planner": settings_dict, "V": V_MEANING,
                          "grid": {"w_h": list(w_grid), "alpha_deg": list(alpha_grid_deg)},
                          "optimiser": "scipy COBYLA (rhobeg %.3f, at most %d evaluations), then a compass search "
                                       "(step %.3f halved to %.3f, at most %d evaluations) per cell; a cell started "
                                       "from its neighbour's optimum: rhobeg %.3f, at most %d, step %.3f"
                                       % (settings.rhobeg, settings.max_evaluations, settings.polish_step,
                                          settings.polish_min_step, settings.polish_evaluations,
                                          settings.warm_rhobeg, settings.warm_max_evaluations,
                                          settings.warm_polish_step),
                          "build_time_s": round(time.time() - t0, 1), "cells_optimised": total,
                          "cells_resumed": resumed, "created": time.strftime("%Y-%m-%dT%H:%M:%S"), "processes": jobs},
             "cells": cells}
    out.write_text(json.dumps(table, indent=1) + "\n")
    partial.unlink(missing_ok=True)
    log(f"pose lookup written: {len(cells)} cells, V {min(c['V'] for c in cells):.3g} .. "
        f"{max(c['V'] for c in cells):.3g} m^2, {table['metadata']['build_time_s']} s")
    return table


def _jsonable(d: dict) -> dict:
    """``asdict`` output as it reads back from JSON (tuples as lists, nested dicts alike)."""
    return json.loads(json.dumps(d))


def _planner_settings(d: dict) -> PlannerSettings:
    return PlannerSettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


class PoseTable:
    """Bilinear interpolation of the table over (w_H, alpha), clamped to its edges."""

    FIELDS = ("d_x", "d_z", "w", "beta")

    def __init__(self, table: dict):
        if table.get("format") != FORMAT:
            raise ValueError(f"not a pose lookup table (format {table.get('format')!r})")
        grid = table["metadata"]["grid"]
        self.w = np.array(grid["w_h"], dtype=float)
        self.alpha = np.radians(np.array(grid["alpha_deg"], dtype=float))
        self.metadata = table["metadata"]
        cells = {(round(c["w_h"], 6), int(c["alpha_deg"])): c for c in table["cells"]}
        self.values = np.zeros((len(self.w), len(self.alpha), len(self.FIELDS)))
        self.V = np.zeros((len(self.w), len(self.alpha)))
        for i, w in enumerate(grid["w_h"]):
            for j, a in enumerate(grid["alpha_deg"]):
                c = cells[(round(w, 6), int(a))]
                self.values[i, j] = [c["robot"][k] for k in self.FIELDS]
                self.V[i, j] = c["V"]

    @classmethod
    def load(cls, path: str | os.PathLike) -> "PoseTable":
        return cls(json.loads(Path(path).read_text()))

    def _cell(self, w_h: float, alpha: float):
        wc = min(max(w_h, self.w[0]), self.w[-1])
        ac = min(max(alpha, self.alpha[0]), self.alpha[-1])
        i = min(int(np.searchsorted(self.w, wc, side="right")) - 1, len(self.w) - 2)
        j = min(int(np.searchsorted(self.alpha, ac, side="right")) - 1, len(self.alpha) - 2)
        tw = (wc - self.w[i]) / (self.w[i + 1] - self.w[i])
        ta = (ac - self.alpha[j]) / (self.alpha[j + 1] - self.alpha[j])
        weights = ((i, j, (1 - tw) * (1 - ta)), (i + 1, j, tw * (1 - ta)), (i, j + 1, (1 - tw) * ta),
                   (i + 1, j + 1, tw * ta))
        return weights, wc != w_h or ac != alpha

    def optimum_V(self, w_h: float, alpha: float) -> float:
        """V* of eq. 4 for this configuration, interpolated like the pose (clamped to the table's edge)."""
        if not (math.isfinite(w_h) and math.isfinite(alpha)):
            raise ValueError("w_H and alpha must be finite")
        weights, _ = self._cell(w_h, alpha)
        return float(sum(c * self.V[i, j] for i, j, c in weights))

    def lookup(self, w_h: float, alpha: float) -> tuple[RobotPose, bool]:
        """(the interpolated optimum, whether the input was clamped to the table's edge)."""
        if not (math.isfinite(w_h) and math.isfinite(alpha)):
            raise ValueError("w_H and alpha must be finite")
        weights, clamped = self._cell(w_h, alpha)
        return RobotPose(*sum(c * self.values[i, j] for i, j, c in weights)), clamped


def level_frame(human: TaskFrame) -> tuple[np.ndarray, float]:
    """(R_OL (3, 3), alpha): the person's level frame and the tilt of their hand line about its x axis."""
    R_h = human.R
    x = R_h[:, 0]  # horizontal by eq. 1
    z = np.array([0.0, 0.0, 1.0])
    y = np.array([-x[1], x[0], 0.0])  # z x x
    y_h = R_h[:, 1]
    return np.column_stack([x, y, z]), math.atan2(float(y_h @ z), float(y_h @ y))


def desired_robot_frame(human: TaskFrame, table: PoseTable) -> tuple[TaskFrame, bool]:
    """psi_R^d: the table's relative pose for this person, composed with their measured frame."""
    R_ol, alpha = level_frame(human)
    pose, clamped = table.lookup(human.w, alpha)
    p_l, R_l = pose.frame()
    return TaskFrame(human.p + R_ol @ p_l, R2q(R_ol @ R_l), pose.w), clamped
