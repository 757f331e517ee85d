"""Benchmark of the planner: V evaluations and how well they settle, a cell optimisation, the shipped table."""
from __future__ import annotations

import copy
import math
import statistics
import time

import numpy as np

from bow_cloth_control.resources import pose_table_path
from bow_cloth_planner.optimal_pose import RobotPose, SheetEvaluator, optimise_cell
from bow_cloth_planner.table import PoseTable

V_PAPER = 0.108  # [m^2] the paper's V at its optimum (hands 0.4 m apart, level)
LONG_SETTLE_STEPS = 3000  # 25 s at 1/120 s: "equilibrium" for the settle check


def planner(seconds: float = 4.0) -> dict:
    """Eq. 4: V evaluations (move + settle from a warm start) and their error against a much longer settle, one
    full cell optimisation from the flat sheet, table lookups, and from the shipped table its build time, size
    and V at the optimum for the paper's grip (hands 0.4 m apart, level).

    Figures: ``v_eval_s`` [s] median of one evaluation; ``settle_rel_error`` the largest |V / V_long - 1| over
    those evaluations; ``cell_opt_s`` [s]; ``lookup_us`` [us]; ``table_build_s`` [s]; ``table_cells`` (with the
    mirrored ones); ``v_opt_paper_grip``, ``v_paper`` [m^2] and ``v_opt_over_paper``."""

    ev = SheetEvaluator()
    ev.evaluate(0.4, 0.0, RobotPose(0.35, 0.0, 0.3))  # from the flat sheet to the region the optimiser searches
    t, errors = [], []
    for k in range(8):  # steps of 1-2 cm, as the optimiser's
        pose = RobotPose(0.30 + 0.01 * (k % 3), 0.03 - 0.01 * (k % 2), 0.20 + 0.015 * (k % 4))
        t0 = time.perf_counter()
        v = ev.evaluate(0.4, 0.0, pose)
        t.append(time.perf_counter() - t0)
        longer = copy.deepcopy(ev.solver)  # the same sheet, settled much longer
        for _ in range(LONG_SETTLE_STEPS):
            longer.step()
        errors.append(abs(v / longer.strain_all_links().V - 1.0))
    ev = SheetEvaluator()
    t0 = time.perf_counter()
    cell = optimise_cell(0.35, math.radians(10), ev)
    cell_s = time.perf_counter() - t0
    table = PoseTable.load(pose_table_path())
    rng = np.random.default_rng(0)
    queries = [(rng.uniform(0.2, 0.55), rng.uniform(-0.5, 0.5)) for _ in range(2000)]
    t0 = time.perf_counter()
    for w, a in queries:
        table.lookup(w, a)
    lookup_us = (time.perf_counter() - t0) / len(queries) * 1e6
    i = int(np.argmin(np.abs(table.w - 0.4)))
    j = int(np.argmin(np.abs(table.alpha)))
    v_opt = float(table.V[i, j])
    return {"v_eval_s": round(statistics.median(t), 4), "settle_rel_error": float(f"{max(errors):.2g}"),
            "cell_opt_s": round(cell_s, 2), "cell_opt_evaluations": cell.evaluations,
            "lookup_us": round(lookup_us, 2),
            "v_opt_paper_grip": float(f"{v_opt:.4g}"), "v_paper": V_PAPER,
            "v_opt_over_paper": round(v_opt / V_PAPER, 3),
            "table_build_s": table.metadata.get("build_time_s"), "table_cells": int(table.V.size),
            "targets": {"v_eval_s": "<= 0.05", "settle_rel_error": "<= 0.01", "table_build_s": "<= 300",
                        "table_cells": ">= 400", "v_opt_over_paper": "0.5 .. 2", "lookup_us": "<= 50"}}
