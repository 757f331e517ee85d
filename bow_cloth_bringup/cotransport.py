"""The main job: the whole graph carries the sheet with the simulated person along one of the paper's paths.

``run(RunConfig(...))`` goes through four steps:

1. :func:`prepare`: the path (cut to ``duration``, or the fault's own path), the end time, the key frames;
2. :class:`~bow_cloth_bringup.graph.RunningGraph`: fake BOW -> hand extraction (or the ground truth) -> pose
   lookup -> task controller -> whole-body QP, as nodes of this process on one executor or as separate
   processes started the way ``ros2 run`` starts them (``processes=True``), and a monitor that records every
   topic to MCAP; :func:`watch` follows it until the path is done (plus ``tail``), the task controller stops
   the robot because it cannot follow (then ``tail`` more to see the robot at rest), the robot holds still
   on untrustworthy input, the sheet's simulation diverges, a node dies, or the sim stalls, and says why;
3. the controllers are shut down and the robot must come to rest: as processes (and on the wall clock) on the
   fake BOW's own command timeouts (lock-stepped, its wall-clock watchdog once the lock-step has waited for them
   in vain); lock-stepped in one process the fake BOW is told its controllers left, and its next hold ends at
   once as that wait would have, with the same end;
4. :func:`summarise`: the figures, from the recording only (both ways of running are measured alike), and
   ``stopped_safely``, what the joint states and odometry said after the shutdown.

Results in ``out``: ``summary.json``, ``strain.png``, ``paths.png``, ``keyframe_<t>s.png``,
``recording.mcap``.
"""
from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from bow_cloth_bringup import metrics, run_plots
from bow_cloth_bringup.faults import FAULTS, FaultSpec, evaluate, fault_scan, out_of_reach_path
from bow_cloth_bringup.graph import Interrupt, RunningGraph, Stopped, node_names, node_parameters
from bow_cloth_bringup.recording import RecordingError, check_recording
from bow_cloth_bringup.run_config import KEYFRAMES, PATH_NAMES, RunConfig
from bow_cloth_bringup.wakeup_probe import machine_line
from bow_cloth_control.kinematics import BowKinematics
from bow_cloth_control.resources import pose_table_path
from bow_cloth_control.thread_schedule import CAUSES, causes_text
from bow_cloth_planner.table import PoseTable
from bow_sim_bridge.person import PersonPath, load_path, path_to_yaml

__all__ = ["KEYFRAMES", "PATH_NAMES", "RunConfig", "run", "result_line"]


# a link this many times its rest length: the sheet counts as pulled apart. The authors' sheet (kLST 0.1) hangs
# at rest with its links up to ~1.9x long beside the grasp patches, so twice is within its normal sag
TORN_STRETCH = 3.0


@dataclass(frozen=True)
class Plan:
    """A run, prepared: the configuration as the nodes get it and what the watch and the summary need."""

    config: RunConfig  # with the person's path file this run wrote, if any
    path: PersonPath  # as the person walks it: cut at the run's duration
    fault: FaultSpec | None
    out: Path
    end_time: float  # [s] sim time at which the path (plus tail) is done
    keyframes: list  # [s] sim times of the key frames

    @property
    def record(self) -> Path:
        return self.out / "recording.mcap"


@dataclass(frozen=True)
class Ending:
    """Why the watch ended: ``completed`` only when the path ran to its end."""

    completed: bool
    reason: str
    held_from: float | None = None  # [s] sim time: the run ended because the robot held still from then on


def run(config: RunConfig) -> dict:
    """Run ``config.path`` and write the results folder; returns the summary."""
    plan = prepare(config)
    graph = RunningGraph(plan.config, node_names(plan.config), plan.record, plan.out)
    try:
        ending = watch(graph, plan)
        stopped = graph.shut_down()
    finally:
        graph.close()
    summary = summarise(plan, ending, stopped)
    if not config.quiet:
        print(result_line(plan.config.path, summary, plan.out), flush=True)
    return summary


def prepare(config: RunConfig) -> Plan:
    """The results folder, the person's path (the fault's own, or cut where the run is cut), the end time."""
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    spec = FAULTS[config.fault] if config.fault else None
    if spec is not None and spec.kind == "path":
        file = out / "out_of_reach.yaml"
        file.write_text(yaml.safe_dump(out_of_reach_path(config.fault_start, config.fault_duration + 3.0),
                                       sort_keys=False))
        config = dataclasses.replace(config, path=str(file))
    path = load_path(config.path)
    path_time = path.duration if config.duration is None else min(config.duration, path.duration)
    if path_time < path.duration:  # the person stops where the run is cut
        cut = out / f"{path.name}_first_{path_time:g}s.yaml"
        cut.write_text(yaml.safe_dump(path_to_yaml(path, path_time), sort_keys=False))
        config = dataclasses.replace(config, person_path=str(cut))
        path = load_path(str(cut))  # the phases are the ones walked, then "after"
    times = config.keyframes if config.keyframes is not None else KEYFRAMES.get(config.path, ())
    keyframes = [config.start_delay + t for t in times if t <= path_time]
    return Plan(config, path, spec, out, config.start_delay + path_time + config.tail, keyframes)


def watch(graph: RunningGraph, plan: Plan) -> Ending:
    """Follow the running graph, printing a progress line each sim second, until the run ends; say why."""
    config, monitor, spec = plan.config, graph.monitor, plan.fault
    last_print, last_advance, last_t = -1.0, time.monotonic(), -1.0
    interrupted = Interrupt()
    try:
        while True:
            time.sleep(0.02)
            if spec is not None and spec.kind == "node":
                start = config.start_delay + config.fault_start
                graph.node_fault(spec.node, start, start + config.fault_duration)
            graph.sample_memory()
            t = monitor.sim_time
            graph.note_sim_time(t)
            if interrupted.signal:
                return Ending(False, f"interrupted by {interrupted.signal} at t = {t:.1f} s")
            if t > last_t:
                last_t, last_advance = t, time.monotonic()
            if t - last_print >= 1.0 and not config.quiet:
                last_print = t
                print(_progress(monitor, plan.path, config.start_delay, t), flush=True)
            if t >= plan.end_time:
                return Ending(True, f"path '{config.path}' completed")
            if monitor.task_stopped and t >= monitor.task_stopped[0] + config.tail:
                t_s, why = monitor.task_stopped
                return Ending(False, f"the task controller stopped the robot at t = {t_s:.1f} s: {why}")
            held = monitor.holding_since
            if held and monitor.hold_reached(config.max_hold):
                return Ending(False, f"the robot held still for {config.max_hold:g} s from t = {held[0]:.1f} s "
                                     f"because its inputs were not trustworthy ({held[1]})", held[0])
            if monitor.sheet_failure:
                t_s, why = monitor.sheet_failure
                return Ending(False, f"the sheet's simulation failed at t = {t_s:.1f} s: {why}")
            failure = graph.failure()
            if failure:
                return Ending(False, failure)
            if time.monotonic() - last_advance > (60.0 if t == 0 else 20.0):
                return Ending(False, f"sim time stopped advancing at {t:.2f} s")
    finally:
        interrupted.restore()  # a second Ctrl-C during the shutdown is the user's to give


def summarise(plan: Plan, ending: Ending, stopped: Stopped) -> dict:
    """The run's figures from its recording, ``summary.json`` and the plots; returns the summary."""
    config, out, record = plan.config, plan.out, plan.record
    table = PoseTable.load(node_parameters("pose_lookup", config).get("table_path")
                           or pose_table_path())
    kin = BowKinematics()
    try:
        info = check_recording(record)
        recording = {"file": record.name, "complete": True, "messages": info.messages,
                     "size_mb": round(info.size_bytes / 1e6, 1), "topics": info.topics}
    except RecordingError as err:
        recording = {"file": record.name, "complete": False, "error": str(err)}
    # a fault's verdict reads the same topics as the figures (~0.5 s a read for a short run): one pass for both
    fault_start = config.start_delay + config.fault_start
    scan = (fault_scan(plan.fault, fault_start, config.fault_duration, kin, stopped.first_bad)
            if plan.fault is not None else None)
    run_trace, keyframe_slots, first_person = metrics.trace_from_recording(record, plan.keyframes, stopped.origin,
                                                                           also=scan)
    trace = run_trace.arrays()
    t_end = trace["strain"][-1, 0] if len(trace["strain"]) else 0.0
    phases = _phases(plan.path, config.start_delay, t_end)
    figures, series = metrics.compute(run_trace, table, kin, kin, phases, config.start_delay)
    j, o = trace["joints"], trace["odom"]
    at_rest = bool(len(j) and len(o) and j[-1, 0] > stopped.t_stop + 0.5 and np.all(j[-1, 15:29] == 0.0)
                   and o[-1, 4] == 0.0 and o[-1, 5] == 0.0)
    max_stretch = figures["strain"]["max_stretch"]
    # the grippers and hands pin their patches of the sheet, so it cannot slip out; "held" means no link ever
    # stretched past TORN_STRETCH (a sheet pulled apart, or a robot that ran off)
    sheet_held = bool(max_stretch is not None and max_stretch < TORN_STRETCH and stopped.sheet_failure is None)
    reason = ending.reason
    if ending.completed and not sheet_held:
        reason = f"path '{config.path}' ran to its end but the sheet was pulled apart (max stretch {max_stretch:.2f})"
    # nothing in the simulation stops the robot at the person: a run through them is judged here
    gap, arm_gap = figures["person_clearance_min_m"], figures["person_arm_clearance_min_m"]
    ran_into = (gap is not None and gap < 0.0) or (arm_gap is not None and arm_gap < 0.0)
    if ending.completed and sheet_held and ran_into:
        part, g, at = (("base", gap, figures["person_clearance_min_at_s"]) if gap is not None and gap < 0.0 else
                       ("arms", arm_gap, figures["person_arm_clearance_min_at_s"]))
        reason = (f"path '{config.path}' ran to its end but the robot's {part} and the person overlapped "
                  f"(clearance {g:.2f} m at t = {at:.1f} s)")
    ended_by = ("when the fake BOW was told its controllers had left" if stopped.released
                else "on the fake BOW's command timeouts")
    qp = stopped.statuses.get("wholebody_qp: whole-body QP", (None, "", {}))[2]
    sim_time = float(j[-1, 0]) if len(j) else 0.0
    task_stopped = stopped.task_stopped
    summary = {
        "path": config.path,
        "completed": ending.completed and bool(len(j)) and sheet_held and not ran_into,
        "stopped_safely": at_rest,
        "reason": reason + (f"; then the robot came to rest {ended_by}" if at_rest
                            else "; the robot did NOT come to rest after the controllers stopped"),
        "sim_time_s": round(sim_time, 3),
        "wall_time_s": round(stopped.wall, 3),
        "real_time_factor": round(sim_time / stopped.wall, 3) if stopped.wall > 0 else None,
        "real_time_factor_requested": config.real_time_factor,
        "running": _running(stopped.running),
        "clock": "wall" if config.real_time else "sim",
        "lock_step": not config.real_time,
        "realtime_priority": stopped.realtime_priority,
        "machine_wakeup": stopped.wakeup,
        **control_deadlines(stopped.statuses),
        "sim_overruns": _int(stopped.statuses.get("fake_bow: fake BOW", (None, "", {}))[2].get("overruns")),
        "mode": "processes" if config.processes else "one process" + (
            " + own processes: " + ", ".join(config.own_process) if config.own_process else ""),
        "perception": config.perception,
        "controller": config.controller,
        "feed_forward": bool(node_parameters("task_controller", config)["feed_forward"]),
        "predict": bool(node_parameters("task_controller", config)["predict"]),
        "prediction": figures_of_prediction(stopped.statuses),
        "sheet_held": sheet_held,
        "qp_failures": int(qp.get("qp_failures", -1)) if qp else None,
        "qp_relaxed": int(qp.get("qp_relaxed", 0)) if qp else None,
        "task_controller_stopped": None if not task_stopped else {"t_s": task_stopped[0], "why": task_stopped[1]},
        "held_from_s": ending.held_from,
        **figures,
        "cpu_share": stopped.cpu,
        "memory_mb": stopped.memory,
        "process_exits": stopped.exits,
        "node_status": {k: {"level": v[0], "message": v[1], "values": v[2]} for k, v in stopped.statuses.items()},
        "recording": recording,
        "table_sheet_mismatch": _table_sheet_mismatch(table, node_parameters("fake_bow", config)),
    }
    if stopped.restart_wait_s is not None:
        summary["restart_wait_s"] = stopped.restart_wait_s
    if plan.fault is not None:
        summary["fault"] = evaluate(record, plan.fault, fault_start, config.fault_duration, summary, kin,
                                    stopped.first_bad, stopped.sent, scanned=scan)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default) + "\n")
    if not config.plots:
        return summary
    run_plots.strain_plot(out / "strain.png", series, phases, config.path)
    run_plots.paths_plot(out / "paths.png", series, trace, plan.path, first_person, config.path)
    for tk, slot in keyframe_slots.items():
        if slot:
            run_plots.keyframe(out / f"keyframe_{tk - config.start_delay:04.1f}s.png", tk - config.start_delay,
                               slot, series, trace)
    return summary


def _running(running: dict | None) -> dict | None:
    """The figures of the graph while its clock ran: its speed, without the start-up before and the rest after."""
    if running is None or running["wall_s"] <= 0:
        return None
    cpu = sum(running["cpu"].values())
    rtf = running["sim_s"] / running["wall_s"]
    return {"wall_time_s": round(running["wall_s"], 3), "sim_time_s": round(running["sim_s"], 3),
            "startup_wall_s": round(running["startup_wall_s"], 3), "real_time_factor": round(rtf, 3),
            "cpu_share": running["cpu"], "cpu_core_s_per_sim_s": round(cpu / rtf, 3) if rtf > 0 else None}


def control_deadlines(statuses: dict) -> dict:
    """The 100 Hz loops' deadline misses (a tick more than 10 ms late; also per loop) and worst lateness, summed
    and maxed over the task controller and the whole-body QP, on their clock (sim or wall), from their last
    status; with their processes' full garbage collections (the more of the two) and longest collector pause
    (wall clock) since start-up. On the wall clock also what the loops' threads did in the intervals that ended
    in a miss (summed by cause: ``thread_schedule``), and each loop's longest such interval."""
    misses, worst, full, pause, seen, by_loop = 0, 0.0, 0, 0.0, False, {}
    causes, intervals = {}, {}
    for name, (_, _, values) in statuses.items():
        if name.startswith(("task_controller", "wholebody_qp")) and "deadline_misses" in values:
            seen = True
            loop = name.split(":")[0]
            misses += int(values["deadline_misses"])
            by_loop[loop] = int(values["deadline_misses"])
            worst = max(worst, float(values["worst_lateness_ms"]))
            full = max(full, int(values.get("gc_full_collections", 0)))  # in one process: the same collector
            pause = max(pause, float(values.get("gc_worst_pause_ms", 0.0)))
            for cause in CAUSES:
                if f"misses_{cause}" in values:
                    causes[cause] = causes.get(cause, 0) + int(values[f"misses_{cause}"])
            if values.get("worst_miss_interval"):
                intervals[loop] = values["worst_miss_interval"]
    return {"control_deadline_misses": misses if seen else None,
            "control_deadline_misses_by_loop": by_loop if seen else None,
            "control_deadline_misses_by_cause": causes or None,
            "control_worst_miss_interval": intervals or None,
            "control_worst_lateness_ms": round(worst, 2) if seen else None,
            "control_gc_full_collections": full if seen else None,
            "control_gc_worst_pause_ms": round(pause, 2) if seen else None}


def figures_of_prediction(statuses: dict) -> dict | None:
    """The predictive layer's counts and median solve time from the task controller's last status (None: off)."""
    for name, (_, _, values) in statuses.items():
        if name.startswith("task_controller") and "plans" in values:
            counts = ("plans", "plan_failures", "plan_refused", "plan_overruns")
            out = {k: int(values[k]) for k in counts if k in values}
            out["solve_ms_median"] = float(values.get("predict_solve_ms_median", "nan"))
            return out
    return None


def misses_line(summary: dict) -> str:
    """``"3 control deadline misses (2 waiting for a CPU, 1 asleep)"``: the causes where the loops measured them."""
    causes = causes_text(summary.get("control_deadline_misses_by_cause"))
    return f"{summary.get('control_deadline_misses')} control deadline misses" + (f" ({causes})" if causes else "")


def result_line(path, summary: dict, out) -> str:
    """The run's last line: outcome, reason, V against the optimum, times (strain "n/a" if the sim never ran)."""
    s = summary["strain"]

    def g(v, spec):
        return "n/a" if v is None else format(v, spec)

    return (f"{path}: {'completed' if summary['completed'] else 'NOT completed'} "
            f"({summary['reason']}); V mean {g(s['mean'], '.3g')} max {g(s['max'], '.3g')} "
            f"(x{g(s['ratio_to_optimum_mean'], '.2f')} / x{g(s['ratio_to_optimum_max'], '.2f')} of the optimum); "
            f"sim {summary['sim_time_s']} s in {summary['wall_time_s']} s wall (RTF {summary['real_time_factor']}); "
            f"{misses_line(summary)}{machine_line(summary.get('machine_wakeup'), ' (', ')')}; results in {out}")


def _int(text) -> int | None:
    return None if text is None else int(text)


def _table_sheet_mismatch(table: PoseTable, fake_bow: dict) -> list[str]:
    """The sheet settings in which the fake BOW's sheet differs from the one the table was optimised on: V* (and
    so every V/V*) is the optimum of another sheet where this is not empty."""
    built = table.metadata.get("cloth", {}).get("solver", {})
    ran = {"structural_stiffness": fake_bow.get("cloth_structural_stiffness"),
           "bending_stiffness": fake_bow.get("cloth_bending_stiffness"), "damping": fake_bow.get("cloth_damping"),
           "iterations": fake_bow.get("cloth_iterations"), "mesh": fake_bow.get("cloth_mesh"),
           "time_step": 1.0 / fake_bow["cloth_rate"] if fake_bow.get("cloth_rate") else None}
    return sorted(k for k, v in ran.items() if v is not None and k in built
                  and (v != built[k] if isinstance(v, str) else abs(float(v) - float(built[k])) > 1e-9))


def _phases(path: PersonPath, start_delay: float, t_end: float) -> list[tuple[str, float, float]]:
    out = [("settle", 0.0, start_delay)]
    for s in path.segments:
        out.append((s.phase, start_delay + s.start, start_delay + s.end))
    last = start_delay + path.duration
    if t_end > last:
        out.append(("after", last, t_end))
    return out


def _progress(monitor, path: PersonPath, delay: float, t: float) -> str:
    tp = t - delay
    phase = "settle" if tp < 0 else path.twist_at(tp)[3]
    task = monitor.status.get("task_controller: task controller")
    mode = task[2].get("mode", "?") if task else "?"
    return f"t = {t:5.1f} s  phase {phase:12s} V = {monitor.last_V:.3e}  task controller: {mode}"


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(type(x))
