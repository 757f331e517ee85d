"""`bow-cloth transient`: the start spike of figs. 9 and 11 on the sheet alone. How high V rises when the grippers
move from the flat sheet's edge into the optimal pose, for the start a run makes (the arms first move
``delay`` after the start, then eq. 5 at K_t) and for faster and slower ones, against the paper's spike."""
from __future__ import annotations

import time
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt

from bow_cloth_bringup.paper_claims import PAPER_V_OPTIMUM, PAPER_V_SPIKE
from bow_cloth_bringup.shipped import shipped_parameters
from bow_cloth_control.resources import pose_table_path
from bow_cloth_planner.start_transient import Transient, first_order, hold, ramp, simulate, start_distance
from bow_cloth_planner.table import PoseTable

RAMPS = (0.05, 0.1, 0.2, 0.3)  # [s] straight moves into the pose from the start, for the table
BISECT_STEPS = 12  # ramp durations tried for the one whose peak is the paper's ratio

matplotlib.use("Agg")  # figures go to files; never a window


def task_gain() -> float:
    """K_t [1/s] of the shipped task controller (position)."""
    return float(shipped_parameters("task_controller")["gain_position"])


def scenarios(table: PoseTable, delay: float, gain: float) -> dict[str, Transient]:
    """Name -> the sheet's start for each timing of the grippers' move."""
    out = {f"arms from {delay:g} s, eq. 5 at K_t = {gain:g} /s (a run's start)": simulate(table, first_order(gain),
                                                                                          delay),
           f"arms from 0 s, K_t = {gain:g} /s": simulate(table, first_order(gain)),
           "held at the start (the sheet falls alone)": simulate(table, hold())}
    for d in RAMPS:
        out[f"a straight move in {d:g} s"] = simulate(table, ramp(d))
    out["a step into the pose"] = simulate(table, ramp(0.0))
    return out


def paper_ratio_ramp(table: PoseTable, ratio: float, lo: float = 0.02, hi: float = 0.5) -> float:
    """[s] the straight move's duration whose peak V is ``ratio`` times V* (bisection; faster moves peak higher)."""
    for _ in range(BISECT_STEPS):
        mid = 0.5 * (lo + hi)
        tr = simulate(table, ramp(mid), duration=1.0)
        if tr.peak[0] > ratio * tr.V_star:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def picture(file: Path, runs: dict[str, Transient], paper_ratio: float) -> None:
    """V/V* over time for each start (the two fastest left out: off the scale), the paper's ratio as a line."""
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for name, tr in runs.items():
        if name.startswith(("a straight move in 0.05", "a step")):
            continue  # off the scale (x6, x18)
        ax.plot(tr.t, tr.V / tr.V_star, lw=2.2 if "a run's start" in name else 1.2, label=name)
    ax.axhline(paper_ratio, color="k", ls="--", lw=1, label=f"the paper's spike (V = {PAPER_V_SPIKE} against "
               f"{PAPER_V_OPTIMUM}: x{paper_ratio:.1f})")
    ax.axhline(1.0, color="0.6", lw=0.8)
    ax.set_xlim(0.0, 1.5)
    ax.set_xlabel("time from the start [s]")
    ax.set_ylabel("V / V*")
    ax.set_title("the authors' sheet, the person still: the grippers from the flat sheet's edge into the optimum",
                 fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(file, dpi=90)
    plt.close(fig)


def report(out: str, delay: float, gain: float | None = None) -> dict:
    """Simulate the starts (a run's: the arms from ``delay`` [s] at ``gain`` [1/s], the shipped K_t if None), draw
    ``out``/start_transient.png, return the figures."""
    t0 = time.perf_counter()
    table = PoseTable.load(pose_table_path())
    gain = task_gain() if gain is None else gain
    runs = scenarios(table, delay, gain)
    paper_ratio = PAPER_V_SPIKE / PAPER_V_OPTIMUM
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    picture(out_dir / "start_transient.png", runs, paper_ratio)
    starts = {}
    for name, tr in runs.items():
        peak, at = tr.peak
        settling = tr.settling_time
        starts[name] = {"peak_V": round(peak, 4), "peak_at_s": round(at, 3),
                        "peak_over_V_star": round(peak / tr.V_star, 2), "final_V": round(tr.final, 4),
                        "settling_time_s": None if settling is None else round(settling, 2), "diverged": tr.diverged}
    return {"V_star": round(next(iter(runs.values())).V_star, 4), "start_distance_m": round(start_distance(table), 3),
            "delay_s": delay, "gain_per_s": gain, "paper_ratio": round(paper_ratio, 2),
            "ramp_s_for_paper_ratio": round(paper_ratio_ramp(table, paper_ratio), 3), "starts": starts,
            "seconds": round(time.perf_counter() - t0, 1)}
