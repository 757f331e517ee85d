"""Pictures of the lookup table: the optimal sheet coloured by node cost (as figs. 4 and 6), V over the grid."""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

from bow_cloth_planner.optimal_pose import SheetEvaluator, human_hands
from bow_cloth_planner.table import PoseTable

matplotlib.use("Agg")  # figures go to files; never a window


def plot_grid(table: PoseTable, out: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7, 4.5))
    im = ax.pcolormesh(np.degrees(table.alpha), table.w, table.V, shading="nearest", cmap="viridis")
    fig.colorbar(im, ax=ax, label="V at the optimum [m^2]")
    ax.set_xlabel("tilt of the person's hand line alpha [deg]")
    ax.set_ylabel("person's hand separation w_H [m]")
    ax.set_title("eq. 4: least strain over the table")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_cell(table: PoseTable, w_h: float, alpha_deg: float, out: Path,
              evaluator: SheetEvaluator | None = None) -> Path:
    """The optimal sheet for one configuration, nodes coloured by cost; grippers red, hands blue."""
    alpha = math.radians(alpha_deg)
    pose, clamped = table.lookup(w_h, alpha)
    ev = evaluator or SheetEvaluator()
    V = ev.evaluate(w_h, alpha, pose)
    p = ev.positions()  # in the person's level frame L, as the hands and grippers
    s = ev.strain()
    fig = plt.figure(figsize=(7, 5.5))
    ax = fig.add_subplot(projection="3d")
    sc = ax.scatter(p[:, 0], p[:, 1], p[:, 2], c=s.node_cost * 1e4, cmap="coolwarm", s=6)
    fig.colorbar(sc, ax=ax, shrink=0.6, label="node cost [cm^2]")
    g = np.array(pose.grippers())
    h = np.array(human_hands(w_h, alpha))
    ax.scatter(g[:, 0], g[:, 1], g[:, 2], c="red", s=120, marker="s", label="robot grippers")
    ax.scatter(h[:, 0], h[:, 1], h[:, 2], c="blue", s=120, label="human hands")
    ax.set_xlabel("x towards the robot [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_box_aspect((np.ptp(p[:, 0]) + 0.1, np.ptp(p[:, 1]) + 0.1, np.ptp(p[:, 2]) + 0.1))
    ax.set_title(f"w_H = {w_h:.2f} m, tilt {alpha_deg:g} deg: V = {V:.3g} m^2"
                 f"{' (clamped)' if clamped else ''}\nrobot d_x = {pose.d_x:.3f} m, d_z = {pose.d_z:+.3f} m, "
                 f"w_R = {pose.w:.3f} m, beta = {math.degrees(pose.beta):+.1f} deg", fontsize=9)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
