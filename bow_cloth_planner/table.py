"""The lookup table of eq. 4's optima over a grid of human configurations, and its interpolation.

Grid: hand separation w_H (``W_GRID``) x hand-line tilt alpha (``ALPHA_GRID_DEG``); cells with alpha < 0
are the mirror images of those with alpha > 0 (beta -> -beta), so only alpha >= 0 is optimised. The
table file (JSON) holds the metadata (cloth, planner settings, grid, optimiser, build time) and per cell
the optimum (d_x, d_z, w_R, beta), V and the constraint margins.
"""
from __future__ import annotations

import json
import math
import multiprocessing as mp
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict
from pathlib import Path

import numpy as np

from bow_cloth_control.quaternions import R2q
from bow_cloth_control.task_frame import TaskFrame
from bow_cloth_planner.optimal_pose import PlannerSettings, RobotPose, SheetEvaluator, optimise_cell
from bow_sim_bridge.cloth import ClothSpec

W_GRID = tuple(round(0.20 + 0.05 * k, 2) for k in range(8))  # [m] 0.20 ... 0.55
ALPHA_GRID_DEG = tuple(range(-30, 31, 5))  # [deg]
FORMAT = "bow-cloth pose lookup v1"


def _row(w_h: float, alphas_deg, settings_dict: dict, spec_dict: dict) -> list[dict]:
    """Optimise one row of cells (fixed w_H, alpha ascending), warm-starting each from the last."""

    evaluator = SheetEvaluator(ClothSpec(**spec_dict), PlannerSettings(**settings_dict))
    out, start = [], None
    for a in alphas_deg:
        r = optimise_cell(w_h, math.radians(a), evaluator, start)
        start = r.robot
        out.append(dict(r.to_dict(), alpha_deg=a))
    return out


def build(out_path: str, spec: ClothSpec = ClothSpec(), settings: PlannerSettings = PlannerSettings(),
          jobs: int = 2, w_grid=W_GRID, alpha_grid_deg=ALPHA_GRID_DEG, log=print) -> dict:
    """Build (or resume) the table; rows in parallel over ``jobs`` processes. Returns the table."""

    out = Path(out_path)
    partial = out.with_suffix(out.suffix + ".partial.jsonl")
    done = {}
    if partial.exists():
        for line in partial.read_text().splitlines():
            c = json.loads(line)
            if c.get("spec") == asdict(spec) and c.get("settings") == _settings(settings):
                done[(c["w_h"], c["alpha_deg"])] = c
    positive = [a for a in alpha_grid_deg if a >= 0]
    rows = [w for w in w_grid if any((w, a) not in done for a in positive)]
    total, t0 = len(w_grid) * len(positive), time.time()
    log(f"pose lookup: {total} cells ({len(done)} already done, resuming) over {jobs} processes -> {out}")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
        futures = {pool.submit(_row, w, positive, _settings(settings), asdict(spec)): w for w in rows}
        with partial.open("a") as f:
            for fut in as_completed(futures):
                for c in fut.result():
                    c.update(spec=asdict(spec), settings=_settings(settings))
                    done[(c["w_h"], c["alpha_deg"])] = c
                    f.write(json.dumps(c) + "\n")
                f.flush()
                n = sum(1 for k in done if k[0] in w_grid)
                bar = "#" * int(30 * n / total)
                log(f"[{bar:<30}] {n}/{total} cells, row w_H = {futures[fut]:.2f} m done, {time.time() - t0:.0f} s")
    cells = []
    for w in w_grid:
        for a in alpha_grid_deg:
            c = dict(done[(w, abs(a))])
            if a < 0:  # the mirror image
                c["robot"] = dict(c["robot"], beta=-c["robot"]["beta"])
                c["alpha"], c["alpha_deg"] = -c["alpha"], a
            c.pop("spec", None), c.pop("settings", None)
            cells.append(c)
    table = {"format": FORMAT,
             "metadata": {"cloth": asdict(spec), "planner": _settings(settings),
                          "grid": {"w_h": list(w_grid), "alpha_deg": list(alpha_grid_deg)},
                          "optimiser": "scipy COBYLA (rhobeg %.3f, at most %d evaluations), then a compass search "
                                       "(step %.3f halved to %.3f, at most %d evaluations) per cell"
                                       % (settings.rhobeg, settings.max_evaluations, settings.polish_step,
                                          settings.polish_min_step, settings.polish_evaluations),
                          "build_time_s": round(time.time() - t0, 1), "cells_optimised": total,
                          "created": time.strftime("%Y-%m-%dT%H:%M:%S"), "processes": jobs},
             "cells": cells}
    out.write_text(json.dumps(table, indent=1) + "\n")
    partial.unlink(missing_ok=True)
    log(f"pose lookup written: {len(cells)} cells, V {min(c['V'] for c in cells):.3g} .. "
        f"{max(c['V'] for c in cells):.3g} m^2, {table['metadata']['build_time_s']} s")
    return table


def _settings(s: PlannerSettings) -> dict:
    d = asdict(s)
    return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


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


def mirror_check(table: PoseTable) -> float:
    """Largest asymmetry between the cells of +alpha and -alpha (0 when mirrored exactly)."""
    v = table.values
    mirrored = v[:, ::-1].copy()
    mirrored[..., 3] *= -1
    return float(np.max(np.abs(v - mirrored)))

