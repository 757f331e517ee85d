"""Benchmark of the planner: V evaluations, a cell optimisation, table lookups."""
from __future__ import annotations

import math
import statistics
import time

import numpy as np

from bow_cloth_control.resources import config_dir
from bow_cloth_planner.optimal_pose import RobotPose, SheetEvaluator, optimise_cell
from bow_cloth_planner.table import PoseTable


def planner(seconds: float = 4.0) -> dict:
    """Eq. 4: one V evaluation (move + settle from a warm start), one full cell optimisation, one table lookup,
    and V at the optimum for the paper's grip (hands 0.4 m apart, level) from the shipped table."""


    ev = SheetEvaluator()
    t = []
    for k in range(5):
        t0 = time.perf_counter()
        ev.evaluate(0.4, 0.0, RobotPose(0.58 + 0.002 * k, 0.0, 0.39))
        t.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    cell = optimise_cell(0.35, math.radians(10), ev)
    cell_s = time.perf_counter() - t0
    table = PoseTable.load(config_dir() / "pose_lookup.json")
    rng = np.random.default_rng(0)
    queries = [(rng.uniform(0.2, 0.55), rng.uniform(-0.5, 0.5)) for _ in range(2000)]
    t0 = time.perf_counter()
    for w, a in queries:
        table.lookup(w, a)
    lookup_us = (time.perf_counter() - t0) / len(queries) * 1e6
    i = int(np.argmin(np.abs(table.w - 0.4)))
    j = int(np.argmin(np.abs(table.alpha)))
    return {"v_eval_s": round(statistics.median(t), 3), "cell_opt_s": round(cell_s, 2),
            "cell_opt_evaluations": cell.evaluations, "lookup_us": round(lookup_us, 2),
            "v_opt_paper_grip": float(f"{table.V[i, j]:.4g}"), "v_paper": 0.108,
            "table_build_s": table.metadata.get("build_time_s"), "table_cells": int(table.V.size),
            "targets": {"table_build_s": "<= 900", "lookup_us": "<= 50"}}
