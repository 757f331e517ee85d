"""Benchmarks of the whole graph: the backwards turn and the memory/latency soak."""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import yaml

from bow_cloth_bringup.cotransport import RunConfig, run
from bow_cloth_bringup.metrics import trace_from_recording
from bow_sim_bridge.person import shuttle_path


def cotransport(seconds: float = 4.0) -> dict:
    """The whole graph on the backwards corner turn (26 s of path): real-time factor in one process and as
    separate processes, with each process's CPU share. ``seconds`` is unused: the run is the path.

    Target: less wall time than sim time (real-time factor > 1) with every node running.
    """

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for mode, processes in (("one_process", False), ("processes", True)):
            s = run(RunConfig(path="backwards_turn", out=f"{tmp}/{mode}", processes=processes, quiet=True,
                              real_time_factor=2.0))
            out[f"{mode}_real_time_factor"] = s["real_time_factor"]
            out[f"{mode}_wall_time_s"] = s["wall_time_s"]
            out[f"{mode}_sim_time_s"] = s["sim_time_s"]
            out[f"{mode}_completed"] = s["completed"]
            out[f"{mode}_cpu_share"] = s["cpu_share"]
            print(f"{mode}: RTF {s['real_time_factor']}, {s['sim_time_s']} s sim in {s['wall_time_s']} s wall, "
                  f"CPU share {s['cpu_share']}", flush=True)
    return out


def soak(seconds: float = 1800.0) -> dict:
    """The whole graph for ``seconds`` of sim time (default 30 min) with the person shuttling back and forth,
    every node its own process, camera images not recorded: each process's resident memory after warm-up
    (first fifth) and the image -> desired-frame latency in the first and the last fifth of the run.

    Targets: memory flat within a few percent after warm-up; no growth in latency.
    """


    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "shuttle.yaml"
        path.write_text(yaml.safe_dump(shuttle_path(seconds), sort_keys=False))
        s = run(RunConfig(path=str(path), out=f"{tmp}/soak", processes=True, quiet=True, keyframes=(),
                          record_images=False, real_time_factor=2.0, memory_period=max(2.0, seconds / 100)))
        trace, _, _ = trace_from_recording(Path(tmp) / "soak" / "recording.mcap")
    return soak_figures(s, trace.arrays()["desired"])


def soak_figures(summary: dict, desired: np.ndarray) -> dict:
    """Memory growth after warm-up per process [%] and latency medians early vs late, from a run."""
    out = {"sim_time_s": summary["sim_time_s"], "wall_time_s": summary["wall_time_s"],
           "completed": summary["completed"], "reason": summary["reason"]}
    for name, samples in summary["memory_mb"].items():
        mb = np.array([m for _, m in samples])
        if len(mb) < 5:
            continue
        warm = mb[len(mb) // 5:]
        out[f"memory_{name}_mb"] = float(warm[-1])
        out[f"memory_{name}_growth_pct"] = float(100.0 * (warm[-1] - warm[0]) / warm[0])
    if len(desired) >= 10:
        lat = desired[:, 1] - desired[:, 0]
        k = len(lat) // 5
        out["latency_first_fifth_median_s"] = float(np.median(lat[:k]))
        out["latency_last_fifth_median_s"] = float(np.median(lat[-k:]))
    return out
