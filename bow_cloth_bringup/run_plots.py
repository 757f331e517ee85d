"""The pictures of a co-transport run: strain over time (figs. 9, 11), paths from above (figs. 7-8), key frames
(figs. 8, 10, 12). Everything drawn comes from the run's topics (the monitor's series)."""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

matplotlib.use("Agg")  # figures go to files; never a window


def _phase_bands(ax, phases, label: bool = True) -> None:
    colours = {"settle": "0.85", "turn": "#fde0c5", "rotate": "#fde0c5", "rotate back": "#fde0c5", "pause": "#e0ecf8"}
    for name, t0, t1 in phases:
        ax.axvspan(t0, t1, color=colours.get(name, "#f4f4f4"), lw=0, zorder=0)
        if label:
            ax.text((t0 + t1) / 2, 1.0, name, transform=ax.get_xaxis_transform(), ha="center", va="bottom",
                    fontsize=7)


def strain_plot(file: Path, series: dict, phases, path: str) -> None:
    fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    t = series["t"]
    _phase_bands(ax0, phases)
    _phase_bands(ax1, phases, label=False)
    ax0.semilogy(t, series["V"], "C0", lw=1.2, label="V(p) of the sheet (eq. 3)")
    ax0.semilogy(t, series["V_opt"], "k--", lw=1, label="V* of the lookup for the true human configuration (eq. 4)")
    ax0.set_ylabel("V [m$^2$]")
    ax0.legend(fontsize=8, loc="upper right")
    ax0.set_title(f"strain over time: {path}", pad=14)
    ax1.plot(t, series["ratio"], "C3", lw=1)
    ax1.axhline(1.0, color="k", lw=0.7)
    ax1.set_yscale("log")
    ax1.set_ylabel("V / V*")
    ax1.set_xlabel("sim time [s]")
    fig.tight_layout()
    fig.savefig(file, dpi=100)
    plt.close(fig)


def paths_plot(file: Path, series: dict, trace: dict, path, first_person, name: str) -> None:
    fig, ax = plt.subplots(figsize=(8, 8))
    person, base, g = trace["gt_person"], series["base"], series["grippers"]
    if first_person is not None:
        _, x0, y0, th0 = first_person
        c, s = math.cos(th0), math.sin(th0)
        for o in path.obstacles:  # the workstation, in the person's start frame
            cx, cy = x0 + c * o.center[0] - s * o.center[1], y0 + s * o.center[0] + c * o.center[1]
            hx, hy = o.size[0] / 2, o.size[1] / 2
            corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy], [-hx, -hy]])
            xy = corners @ np.array([[c, s], [-s, c]]) + [cx, cy]
            ax.fill(xy[:, 0], xy[:, 1], color="#7fc97f", alpha=0.6, label="workstation")
    if len(person):
        ax.plot(person[:, 1], person[:, 2], "C2", lw=2, label="person")
        ax.plot(person[0, 1], person[0, 2], "o", color="green", ms=10, mfc="none", mew=2)
        ax.plot(person[-1, 1], person[-1, 2], "x", color="red", ms=10, mew=2)
        _arrows(ax, person[:, 0], person[:, 1:4], "C2")
    if len(base):
        ax.plot(base[:, 0], base[:, 1], "C0", lw=2, label="robot base (base_link)")
        _arrows(ax, series["t_robot"], base, "C0")
    if len(g):
        ax.plot(g[:, 0], g[:, 1], "C1", lw=0.8, label="left gripper")
        ax.plot(g[:, 3], g[:, 4], "C4", lw=0.8, label="right gripper")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (odom)")
    ax.set_ylabel("y [m] (odom)")
    ax.set_title(f"top-down paths: {name} (arrows every 4 s; o start, x end)")
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    ax.legend(unique.values(), unique.keys(), fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(file, dpi=100)
    plt.close(fig)


def _arrows(ax, t, pose, colour) -> None:
    if not len(t):
        return
    for tk in np.arange(t[0], t[-1], 4.0):
        k = int(np.searchsorted(t, tk))
        x, y, th = pose[k, :3]
        ax.arrow(x, y, 0.15 * math.cos(th), 0.15 * math.sin(th), head_width=0.05, color=colour, lw=1)


def keyframe(file: Path, t_path: float, slot: dict, series: dict, trace: dict) -> None:
    """The head camera's image at that time beside a 3-D view of the sheet, grippers and person."""
    fig = plt.figure(figsize=(12, 5))
    ax0 = fig.add_subplot(1, 2, 1)
    if "image" in slot:
        t_img, rgb = slot["image"]
        ax0.imshow(rgb)
        ax0.set_title(f"head camera, t = {t_img:.2f} s")
    ax0.axis("off")
    ax1 = fig.add_subplot(1, 2, 2, projection="3d")
    if "points" in slot:
        t_pts, pts = slot["points"]
        sc = ax1.scatter(pts["x"], pts["y"], pts["z"], c=pts.get("cost", pts["z"]), s=3, cmap="viridis")
        fig.colorbar(sc, ax=ax1, shrink=0.6, label="node cost (eq. 3)")
        k = int(np.clip(np.searchsorted(series["t_robot"], t_pts), 0, max(len(series["t_robot"]) - 1, 0)))
        if len(series["grippers"]):
            g = series["grippers"][k]
            ax1.scatter([g[0], g[3]], [g[1], g[4]], [g[2], g[5]], c="red", s=40, label="robot grippers")
        h = trace["gt_hands"]
        if len(h):
            i = int(np.clip(np.searchsorted(h[:, 0], t_pts), 0, len(h) - 1))
            ax1.scatter([h[i, 1], h[i, 4]], [h[i, 2], h[i, 5]], [h[i, 3], h[i, 6]], c="green", s=40,
                        label="person's hands")
        b = series["base"]
        if len(b):
            ax1.scatter([b[k, 0]], [b[k, 1]], [0.0], c="blue", marker="s", s=40, label="base_link")
        _equal_3d(ax1, np.column_stack([pts["x"], pts["y"], pts["z"]]))
        ax1.legend(fontsize=7, loc="upper left")
        ax1.set_title(f"sheet at t = {t_pts:.2f} s")
    ax1.set_xlabel("x [m]")
    ax1.set_ylabel("y [m]")
    ax1.set_zlabel("z [m]")
    fig.suptitle(f"path time {t_path:.1f} s")
    fig.tight_layout()
    fig.savefig(file, dpi=90)
    plt.close(fig)


def _equal_3d(ax, pts: np.ndarray) -> None:
    c = pts.mean(axis=0)
    r = max(0.6, float(np.max(np.ptp(pts, axis=0))))
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(0.0, max(1.2, c[2] + r / 2))
