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
    """The whole graph on the backwards corner turn (26 s of path, camera perception): lock-stepped as fast as
    it goes in one process and as separate processes, then on the wall clock (``--real-time``, processes).
    ``seconds`` is unused: the run is the path.

    Targets: ``rtf_processes`` >= 1 (goal 1.5), ``rtf_one_process`` >= 1, ``cpu_core_s_per_sim_s`` <= 1.5
    (every process and the render child, summed), all from the clock's start to the shutdown (the start-up,
    ``startup_s_*``, left out; ``rtf_*_whole_run`` has it in), ``image_to_command_ms_median`` <= 30,
    ``control_deadline_misses_real_time`` 0 (the fake BOW and the control loops at SCHED_FIFO 10, its camera
    renderer at 5, where allowed, as on a robot computer: ``realtime_priority_real_time``). Lock-stepped,
    image -> command is the fake BOW's ``camera_latency`` plus the next control tick; ``perception_hold_ms_*``
    is the wall time the chain took to answer a frame.
    """

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for mode, kw in (("one_process", {}), ("processes", dict(processes=True)),
                         ("real_time", dict(processes=True, real_time=True))):
            s = run(RunConfig(path="backwards_turn", out=f"{tmp}/{mode}", quiet=True, **kw))
            # the graph's speed while its clock runs; the whole run's (its start-up included) beside it
            r = s["running"] or {}
            cpu = sum(v for v in r.get("cpu_share", {}).values() if v is not None)
            out[f"{mode}_completed"] = s["completed"]
            out[f"{mode}_cpu_share"] = r.get("cpu_share")
            out[f"rtf_{mode}"] = r.get("real_time_factor")
            out[f"cpu_core_s_per_sim_s_{mode}"] = r.get("cpu_core_s_per_sim_s")
            out[f"startup_s_{mode}"] = r.get("startup_wall_s")
            out[f"rtf_{mode}_whole_run"] = s["real_time_factor"]
            out[f"image_to_command_ms_median_{mode}"] = _ms(s["latency_s"]["image_to_base_command_median"])
            out[f"control_deadline_misses_{mode}"] = s["control_deadline_misses"]
            out[f"control_worst_lateness_ms_{mode}"] = s["control_worst_lateness_ms"]
            out[f"sim_overruns_{mode}"] = s["sim_overruns"]
            if s["clock"] == "wall":  # the simulated robot, its camera and the control loops at SCHED_FIFO
                out[f"realtime_priority_{mode}"] = s["realtime_priority"]
            # in the lock-step the image -> command latency is the camera's set latency; the chain's own share is
            # the wall time the simulation held for its answer to each frame
            fake = s["node_status"].get("fake_bow: fake BOW", {}).get("values", {})
            out[f"perception_hold_ms_{mode}"] = _float(fake.get("perception_hold_ms"))
            print(f"{mode}: completed {s['completed']}, RTF {r.get('real_time_factor')} while the clock ran "
                  f"({s['real_time_factor']} with the start-up of {r.get('startup_wall_s')} s), {s['sim_time_s']} s "
                  f"sim in {s['wall_time_s']} s wall, CPU {cpu:.2f} cores {r.get('cpu_share')}, deadline misses "
                  f"{s['control_deadline_misses']}", flush=True)
    out["cpu_core_s_per_sim_s"] = out["cpu_core_s_per_sim_s_processes"]
    out["image_to_command_ms_median"] = out["image_to_command_ms_median_processes"]
    out["control_deadline_misses_real_time"] = out.pop("control_deadline_misses_real_time")
    return out


def _float(text):
    return None if text is None else float(text)


def _ms(seconds):
    return None if seconds is None else round(1e3 * seconds, 1)


def soak(seconds: float = 1800.0) -> dict:
    """The whole graph for ``seconds`` of sim time (default 30 min) with the person shuttling back and forth,
    every node its own process, camera images not recorded: each process's resident memory after warm-up
    (the first fifth of the run's sim time) and the image -> desired-frame latency in the first and the last
    fifth of the run.

    Targets: memory flat within a few percent after warm-up; no growth in latency.
    """


    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "shuttle.yaml"
        path.write_text(yaml.safe_dump(shuttle_path(seconds), sort_keys=False))
        s = run(RunConfig(path=str(path), out=f"{tmp}/soak", processes=True, quiet=True, keyframes=(),
                          record_images=False, memory_period=max(2.0, seconds / 100)))
        trace, _, _ = trace_from_recording(Path(tmp) / "soak" / "recording.mcap")
    return soak_figures(s, trace.arrays()["desired"])


def soak_figures(summary: dict, desired: np.ndarray) -> dict:
    """Memory growth after warm-up (the first fifth of the sim time) per process [%] and latency medians early
    vs late, from a run's summary (``memory_mb``: name -> [(sim time [s], resident [MB])])."""
    out = {"sim_time_s": summary["sim_time_s"], "wall_time_s": summary["wall_time_s"],
           "completed": summary["completed"], "reason": summary["reason"]}
    for name, samples in summary["memory_mb"].items():
        t = np.array([s for s, _ in samples])
        # Warm-up by sim time, not by sample count: the samples start at spawn, a wall time before the run
        # that varies with how fast the graph comes up.
        warm = np.array([m for s, m in samples if s >= t[-1] / 5]) if len(t) else np.zeros(0)
        if len(warm) < 5:
            continue
        out[f"memory_{name}_mb"] = float(warm[-1])
        out[f"memory_{name}_growth_pct"] = float(100.0 * (warm[-1] - warm[0]) / warm[0])
    if len(desired) >= 10:
        lat = desired[:, 1] - desired[:, 0]
        k = len(lat) // 5
        out["latency_first_fifth_median_s"] = float(np.median(lat[:k]))
        out["latency_last_fifth_median_s"] = float(np.median(lat[-k:]))
    return out
