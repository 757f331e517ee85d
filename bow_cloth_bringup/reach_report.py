"""`bow-cloth reach`: where both arms can hold the sheet's edge, what that allows a person turning in place, and
the boxes the predictive layer plans in (``config/edge_reach.json``)."""
from __future__ import annotations

import math
import time
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

from bow_cloth_bringup.shipped import shipped_parameters
from bow_cloth_control.kinematics import BowKinematics
from bow_cloth_control.reach import (
    EdgeReach,
    ReachGrid,
    orbit_shortfall,
    orbit_x,
    reach_grid,
    slice_boxes,
    walkable_slices,
    write_reach,
    zigzag_estimate,
)

EDGE_WIDTH = 0.2  # [m] the grippers' separation the pose table asks for with the paper's grip (hands 0.4 m apart)
ORBIT_RADIUS = 0.65  # [m] the edge from the turning person's axis: hands 0.35 m ahead, the table's 0.30 m beyond
TURN_DEG_S = 11.25  # the rotate-in-place path's rate

matplotlib.use("Agg")  # figures go to files; never a window


def carry_posture() -> np.ndarray:
    return np.array(shipped_parameters("fake_bow")["initial_arm_positions"], dtype=float)


def compute(step: float = 0.05, yaw_step_deg: float = 15.0) -> tuple[EdgeReach, ReachGrid]:
    reach = EdgeReach(BowKinematics(), carry_posture())
    yaws = np.radians(np.arange(0.0, 180.0 + 1e-9, yaw_step_deg))
    xs = np.arange(0.30, 1.20 + 1e-9, step)
    ys = np.arange(-0.90, 0.90 + 1e-9, step)
    return reach, reach_grid(reach, yaws, xs, ys, EDGE_WIDTH)


def picture(file: Path, grid: ReachGrid) -> None:
    shown = [k for k in range(len(grid.yaws)) if grid.ok[k].any()]
    cols = min(4, len(shown))
    rows = math.ceil(len(shown) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.4 * rows), squeeze=False)
    for ax, k in zip(axes.ravel(), shown):
        yaw = grid.yaws[k]
        ax.imshow(grid.ok[k].T, origin="lower", cmap="Greens", vmin=0, vmax=1.4, aspect="equal",
                  extent=(grid.xs[0], grid.xs[-1], grid.ys[0], grid.ys[-1]))
        ax.axvline(orbit_x(yaw, ORBIT_RADIUS), color="tab:red", lw=1.5, label="steady orbit needs")
        ax.plot(0, 0, "ks", ms=5)
        ax.set_title(f"edge yaw {math.degrees(yaw):.0f} deg", fontsize=9)
        ax.set_xlim(-0.7, grid.xs[-1])
        ax.set_xlabel("x [m] (base_link)", fontsize=8)
        ax.set_ylabel("y [m]", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in axes.ravel()[len(shown):]:
        ax.axis("off")
    axes[0, 0].legend(fontsize=7, loc="lower left")
    fig.suptitle("where both grippers hold the edge (green), 0.2 m wide at 0.845 m, by edge yaw", fontsize=10)
    fig.tight_layout()
    fig.savefig(file, dpi=90)
    plt.close(fig)


def report(out: str = "results/reach", write: str = "", step: float = 0.05, grid_file: str = "") -> dict:
    """Compute the grid, draw ``out``/reach.png, write the boxes to ``write`` and the grid to ``grid_file``
    (paths; '' = not) and return the figures."""
    t0 = time.perf_counter()
    reach, grid = compute(step)
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    picture(out_dir / "reach.png", grid)
    if grid_file:
        np.savez_compressed(grid_file, yaws=grid.yaws, xs=grid.xs, ys=grid.ys, ok=grid.ok, w=grid.w)
    slices = walkable_slices(reach, slice_boxes(grid, reach.carry[:2]), EDGE_WIDTH)
    if write:
        about = {"width_m": EDGE_WIDTH, "height_m": round(reach.height, 4), "grid_step_m": step,
                 "yaws_deg": [round(math.degrees(y), 1) for y in grid.yaws], "reachable_cells": int(grid.ok.sum())}
        write_reach(write, slices, (reach.carry[0], reach.carry[1], 0.0), about)
    short = orbit_shortfall(grid, ORBIT_RADIUS)
    per_yaw = {f"{math.degrees(y):.0f}": {"cells": int(grid.ok[k].sum()), "orbit_shortfall_m":
                                          None if math.isnan(short[k]) else round(float(short[k]), 3)}
               for k, y in enumerate(grid.yaws)}
    walk = len(slices)  # the yaws a motion from the carry posture gets to
    walked = ReachGrid(grid.yaws[:walk], grid.xs, grid.ys, grid.w, grid.ok[:walk])
    fig = {"yaw_max_deg": round(math.degrees(grid.yaw_range()[1]), 1),
           "walkable_yaw_max_deg": round(math.degrees(slices[-1, 0]), 1),
           "steady_orbit_possible": bool(np.nanmin(short[:walk]) == 0.0),
           "orbit_shortfall_min_m": round(float(np.nanmin(short[:walk])), 3),
           "steady_orbit_beyond_walkable": bool(np.nanmin(short) == 0.0), "per_yaw": per_yaw}
    for v_max, w_max in ((1.0, 1.0), (0.8, 0.8)):
        z = zigzag_estimate(walked, ORBIT_RADIUS, v_max, w_max)
        fig[f"zigzag_turn_deg_s_at_{v_max:g}_{w_max:g}"] = round(math.degrees(z.turn), 2)
        fig[f"zigzag_at_{v_max:g}_{w_max:g}"] = {"yaw_max_deg": round(math.degrees(z.yaw_max), 1),
                                                 "x_near_m": round(z.x_near, 3), "x_far_m": round(z.x_far, 3),
                                                 "cycle_s": round(float(z.cycle_s), 2)}
    fig["path_turn_deg_s"] = TURN_DEG_S
    fig["seconds"] = round(time.perf_counter() - t0, 1)
    return fig
