"""The main job: the whole graph carries the sheet with the simulated person along one of the paper's paths.

``run(RunConfig(...))`` brings up fake BOW -> hand extraction (or the ground truth) -> pose lookup -> task
controller -> whole-body QP, either as nodes of this process on one executor or as separate processes
started the way ``ros2 run`` starts them (``processes=True``); a monitor node of this process records
every topic to MCAP and collects what the metrics need, from the topics only, so both ways are measured
alike. The run ends when the path is done (plus ``tail``), when the task controller stops the robot
because it cannot follow (then it waits ``tail`` more to see the robot at rest), or when the sim stalls.
Then the controllers are shut down and the fake BOW's own command timeouts must bring the robot to rest:
``stopped_safely`` is what its joint states and odometry then say.

Results in ``out``: ``summary.json``, ``strain.png``, ``paths.png``, ``keyframe_<t>s.png``,
``recording.mcap``.
"""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

PATH_NAMES = ("backwards_turn", "forward_park", "rotate_in_place")
# the paper's figure times (path time [s]): fig. 8 (5, 12, 18 s); fig. 10 (a: initial rotation, b: backing
# up, c: final rotation; the paper gives no times); fig. 12 (the antagonistic rotation, no times given)
KEYFRAMES = {"backwards_turn": (5.0, 12.0, 18.0), "forward_park": (6.0, 19.0, 34.0),
             "rotate_in_place": (4.0, 8.0, 12.0)}
NODES = ("fake_bow", "hand_extraction", "pose_lookup", "task_controller", "wholebody_qp")
EXECUTABLES = {"fake_bow": ("bow_sim_bridge", "fake_bow"), "hand_extraction": ("bow_cloth_perception", "hand_extraction"),
               "ground_truth_hands": ("bow_sim_bridge", "ground_truth_hands"),
               "pose_lookup": ("bow_cloth_planner", "pose_lookup"), "task_controller": ("bow_cloth_control", "task_controller"),
               "wholebody_qp": ("bow_cloth_control", "wholebody_qp")}


@dataclass
class RunConfig:
    path: str = "backwards_turn"
    out: str = "results/backwards_turn"
    real_time_factor: float = 1.0  # sim seconds per wall second (the fake BOW paces itself)
    perception: str = "camera"  # "camera": hand extraction; "ground_truth": the person's true hands
    feed_forward: bool = True
    processes: bool = False  # each node its own `ros2 run` process
    start_delay: float = 3.0  # [s] the sheet settles before the person walks
    duration: float | None = None  # [s] of path time to run; None: the whole path
    tail: float = 1.0  # [s] after the path (or after the robot stopped)
    max_hold: float = 2.0  # [s] the run ends when the robot has held still this long after following
    cloth_rate: float = 240.0  # [Hz] the rate the pose table was optimised at (120 sags 50 % more)
    executor: str = "single"  # of this process: events (rclpy's EventsExecutor), multi, single
    keyframes: tuple | None = None  # path times; None: the paper's
    domain_id: int | None = None
    quiet: bool = False
    overrides: dict = field(default_factory=dict)  # node name -> {param: value}, on top of config/*.yaml
    person_path: str = ""  # what the fake BOW is given (set by run(): the path, or its cut copy)
    record_images: bool = True  # False: the recording leaves out the camera images (long soaks)
    fault: str = ""  # a fault of bow_sim_bridge.faults.FAULTS to inject, or none
    fault_start: float = 2.0  # [s] of path time
    fault_duration: float = 1.0  # [s]
    memory_period: float = 5.0  # [s] of wall time between samples of each process's resident memory

    def __post_init__(self):
        if self.perception not in ("camera", "ground_truth"):
            raise ValueError(f"perception must be 'camera' or 'ground_truth', not {self.perception!r}")
        if not (self.real_time_factor > 0 and math.isfinite(self.real_time_factor)):
            raise ValueError(f"real_time_factor must be positive, not {self.real_time_factor}")
        if self.start_delay < 0 or self.tail < 0 or (self.duration is not None and self.duration <= 0):
            raise ValueError("start_delay and tail must be >= 0 and duration > 0")
        if self.fault:
            from bow_sim_bridge.faults import FAULTS

            if self.fault not in FAULTS:
                raise ValueError(f"unknown fault {self.fault!r} (known: {', '.join(FAULTS)})")
            if FAULTS[self.fault].needs_processes and not self.processes:
                raise ValueError(f"fault {self.fault!r} kills a node's process: it needs --processes")
            if self.fault_start < 0 or self.fault_duration <= 0:
                raise ValueError("fault_start must be >= 0 and fault_duration > 0")


# What the main job asks of the fake BOW by default: below the ~0.4 this 2-core machine sustains with every node
# in one process. Free-running (asking 1), the physics thread ran ahead while the executor waited for the GIL, so
# perception and control lagged further in sim time the faster the physics got: with the compiled controller
# one camera-perception backwards turn ran at 0.51 and pulled the sheet apart (max stretch 2.05); paced at 0.3
# the same run completed (V/V* 3.6). The fault suite paces itself likewise (faults.FAULT_RTF).
PACED_RTF = 0.3


def node_parameters(node: str, config: RunConfig) -> dict:
    """The node's parameters: its config/<node>.yaml, then what this run sets, then ``config.overrides``."""
    import yaml

    from bow_cloth_control.resources import config_dir

    file = config_dir() / f"{node}.yaml"
    values = yaml.safe_load(file.read_text())[node]["ros__parameters"] if file.exists() else {}
    values = dict(values or {})
    values.setdefault("use_sim_time", node != "fake_bow")
    if node == "fake_bow":
        values.update(real_time_factor=config.real_time_factor, person_path=config.person_path or config.path,
                      person_start_delay=config.start_delay, cloth_rate=config.cloth_rate)
    if node == "task_controller":
        values["feed_forward"] = config.feed_forward
    if node in ("task_controller", "wholebody_qp"):
        values["diagnostics_period"] = 0.25  # the monitor reads their counts from /diagnostics
    if node == "fake_bow" and config.fault:
        from bow_sim_bridge.faults import FAULTS

        spec = FAULTS[config.fault]
        if spec.fake_bow:
            values.update(spec.fake_bow, fault_start=config.start_delay + config.fault_start,
                          fault_duration=config.fault_duration)
    values.update(config.overrides.get(node, {}))
    return values


def _parameters(values: dict):
    from rclpy.parameter import Parameter

    return [Parameter(k, value=v) for k, v in values.items()]


class Monitor:
    """The run's observer node: records every topic to MCAP (raw: no conversion) and follows, live, only what
    ends the run (the task controller's status) and the progress line (strain). Sim time is its clock."""

    def __init__(self, context, record_path: Path, images: bool = True):
        from rclpy.node import Node
        from rclpy.parameter import Parameter

        from bow_cloth_control import interface as bow
        from bow_cloth_control import ros_io
        from bow_sim_bridge.recording import McapRecorder

        self.node = Node("run_monitor", context=context, parameter_overrides=[Parameter("use_sim_time", value=True)])
        self.status: dict[str, tuple] = {}  # diagnostics name -> (level, message, values)
        self.task_stopped: tuple[float, str] | None = None
        self.tracked, self.holding_since = False, None  # (sim time, why) the task controller began to hold
        self.last_V = math.nan
        image_topics = {bow.COLOR_IMAGE.name, bow.DEPTH_IMAGE.name}
        self.recorder = McapRecorder(self.node, record_path,
                                     [t for t in bow.TOPICS if images or t.name not in image_topics])
        sub = lambda topic, cb: self.node.create_subscription(ros_io.msg_class(topic), topic.name, cb,
                                                              ros_io.qos(topic))

        def on_strain(m):
            self.last_V = m.vector.x

        def on_diag(m):
            for s in m.status:
                values = {kv.key: kv.value for kv in s.values}
                self.status[s.name] = (s.level[0] if isinstance(s.level, bytes) else int(s.level), s.message, values)
                if s.name.startswith("task_controller"):
                    mode = values.get("mode")
                    if mode == "stopped" and not self.task_stopped:
                        self.task_stopped = (self.sim_time, s.message)
                    if mode == "tracking":
                        self.tracked, self.holding_since = True, None
                    elif mode == "holding" and self.tracked and self.holding_since is None:
                        self.holding_since = (self.sim_time, s.message)

        sub(bow.CLOTH_STRAIN, on_strain)
        sub(bow.DIAGNOSTICS, on_diag)

    @property
    def sim_time(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9

    def close(self) -> None:
        self.recorder.close()
        self.node.destroy_node()


class _Interrupt:
    """SIGINT/SIGTERM end the run like its other endings (controllers stopped, recording closed, summary
    written) instead of killing it half-way; restore() puts the previous handlers back."""

    def __init__(self):
        self.signal = None
        self._old = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.signal(sig, self._on_signal)

    def _on_signal(self, signum, _frame) -> None:
        self.signal = signal.Signals(signum).name

    def restore(self) -> None:
        for sig, handler in self._old.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
        self._old = {}


class Spinner:
    """An executor spinning ``nodes`` on a thread of its own until :meth:`stop` (``spin()``, not ``spin_once``
    in a loop: rclpy rebuilds its wait set per ``spin_once``, which cost a third of the CPU here)."""

    def __init__(self, context, kind: str, nodes):
        from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor

        if kind == "events":
            from rclpy.experimental import EventsExecutor

            self.executor = EventsExecutor(context=context)
        elif kind == "multi":
            self.executor = MultiThreadedExecutor(num_threads=3, context=context)
        else:
            self.executor = SingleThreadedExecutor(context=context)
        for n in nodes:
            self.executor.add_node(n)
        self.error = None
        self.thread = threading.Thread(target=self._spin, name="run_executor", daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception as err:  # noqa: BLE001 - reported by the run, which then stops
            from rclpy.executors import ExternalShutdownException

            if not isinstance(err, ExternalShutdownException):
                self.error = err

    def remove(self, nodes) -> None:
        """Stop running ``nodes`` (the executor wakes and rebuilds its wait set without them)."""
        for n in nodes:
            self.executor.remove_node(n)

    def stop(self) -> None:
        self.executor.shutdown(timeout_sec=5.0)
        self.thread.join(timeout=5.0)


class ProcessGraph:
    """The nodes as separate processes, each started as ``ros2 run <pkg> <exe>`` does (ament index lookup)."""

    def __init__(self, names: list[str], config: RunConfig, env: dict, log_dir: Path):
        from ament_index_python.packages import get_package_prefix

        from bow_cloth_control import compiled

        compiled.warm_up()  # compile the controllers' kernels here once, not in each node process at the same time
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs = {}
        self._env = env
        for name in names:
            pkg, exe = EXECUTABLES[name]
            cmd = [os.path.join(get_package_prefix(pkg), "lib", pkg, exe), "--ros-args"]
            for k, v in node_parameters(name, config).items():
                cmd += ["-p", f"{k}:={_param_text(v)}"]
            log = open(log_dir / f"{name}.log", "w")
            self.logs[name] = log
            self.procs[name] = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)

    def kill(self, name: str) -> None:
        """SIGKILL: the node gets no chance to say goodbye (a crash)."""
        self.procs[name].kill()
        self.procs[name].wait()

    def restart(self, name: str) -> None:
        old = self.procs[name]
        self.procs[name] = subprocess.Popen(old.args, env=self._env, stdout=self.logs[name], stderr=subprocess.STDOUT)

    def dead(self, names=None) -> list[str]:
        return [f"{n} (exit {p.returncode})" for n, p in self.procs.items()
                if (names is None or n in names) and p.poll() is not None]

    def stop(self, names=None, timeout: float = 10.0) -> dict:
        names = list(self.procs) if names is None else names
        for n in names:
            if self.procs[n].poll() is None:
                self.procs[n].send_signal(signal.SIGTERM)
        codes = {}
        for n in names:
            try:
                codes[n] = self.procs[n].wait(timeout)
            except subprocess.TimeoutExpired:
                self.procs[n].kill()
                codes[n] = self.procs[n].wait()
            self.logs[n].close()
        return codes


def _param_text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f"'{v}'" if v else "''"
    if isinstance(v, list):
        return "[" + ",".join(repr(float(x)) for x in v) + "]"
    return repr(v)


def _phases(path, start_delay: float, t_end: float) -> list[tuple[str, float, float]]:
    out = [("settle", 0.0, start_delay)]
    for s in path.segments:
        out.append((s.phase, start_delay + s.start, start_delay + s.end))
    last = start_delay + path.duration
    if t_end > last:
        out.append(("after", last, t_end))
    return out


def run(config: RunConfig) -> dict:
    """Run ``config.path`` and write the results folder; returns the summary."""
    import rclpy
    from rclpy.context import Context

    from bow_cloth_control.kinematics import BowKinematics
    from bow_cloth_control.resources import config_dir
    from bow_cloth_planner.table import PoseTable
    from bow_sim_bridge.person import load_path

    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    spec = None
    if config.fault:
        import yaml

        from bow_sim_bridge.faults import FAULTS, out_of_reach_path

        spec = FAULTS[config.fault]
        if spec.kind == "path":
            file = out / "out_of_reach.yaml"
            file.write_text(yaml.safe_dump(out_of_reach_path(config.fault_start, config.fault_duration + 3.0),
                                           sort_keys=False))
            config = RunConfig(**{**asdict(config), "path": str(file)})
    path = load_path(config.path)
    path_time = path.duration if config.duration is None else min(config.duration, path.duration)
    if path_time < path.duration:  # the person stops where the run is cut
        import yaml

        from bow_sim_bridge.person import path_to_yaml

        cut = out / f"{path.name}_first_{path_time:g}s.yaml"
        cut.write_text(yaml.safe_dump(path_to_yaml(path, path_time), sort_keys=False))
        config = RunConfig(**{**asdict(config), "person_path": str(cut)})
    end_time = config.start_delay + path_time + config.tail
    keyframes = [config.start_delay + t for t in (config.keyframes if config.keyframes is not None
                                                  else KEYFRAMES.get(config.path, ())) if t <= path_time]
    names = ["fake_bow", "hand_extraction" if config.perception == "camera" else "ground_truth_hands",
             "pose_lookup", "task_controller", "wholebody_qp"]
    ctx = Context()
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(context=ctx, domain_id=config.domain_id, signal_handler_options=SignalHandlerOptions.NO)
    wall0 = time.monotonic()
    cpu0 = _cpu_times()
    graph, nodes, monitor, first_bad, sent, monitor_closed = None, {}, None, None, None, False
    record = out / "recording.mcap"
    reason, completed = "", False
    try:
        monitor = Monitor(ctx, record, images=config.record_images)
        if config.processes:
            env = dict(os.environ, ROS_DOMAIN_ID=str(ctx.get_domain_id()))
            overrides = dict(config.overrides)
            overrides["fake_bow"] = dict(overrides.get("fake_bow", {}),
                                         wait_for_nodes=",".join(names[1:] + ["run_monitor"]))
            cfg = RunConfig(**{**asdict(config), "overrides": overrides})
            graph = ProcessGraph(names, cfg, env, out)
        else:
            nodes = _build_nodes(ctx, names, config)
        injector = None
        if spec is not None and spec.kind == "message":
            from bow_sim_bridge.faults import FaultInjector

            injector = FaultInjector(ctx, spec.name, config.start_delay + config.fault_start, config.fault_duration)
        extra = [injector.node] if injector else []
        spinner = Spinner(ctx, config.executor, [monitor.node, *extra, *nodes.values()])
        if nodes:
            nodes["fake_bow"].start()
        last_print, last_advance, last_t = -1.0, time.monotonic(), -1.0
        interrupted = _Interrupt()
        killed = None  # node faults: (name, state) with state "killed" / "restarted"
        memory: dict[str, list] = {}  # process -> [(sim time, RSS MB)], every memory_period s of wall time
        next_sample = time.monotonic()
        while True:
            time.sleep(0.02)
            if spec is not None and spec.kind == "node":
                t_fault = config.start_delay + config.fault_start
                if killed is None and monitor.sim_time >= t_fault:
                    graph.kill(spec.node)
                    killed = (spec.node, "killed")
                elif killed and killed[1] == "killed" and monitor.sim_time >= t_fault + config.fault_duration:
                    graph.restart(spec.node)
                    killed = (spec.node, "restarted")
            if time.monotonic() >= next_sample:
                next_sample += config.memory_period
                for name, pid in [("this_process", os.getpid())] + (
                        [(n, p.pid) for n, p in graph.procs.items()] if graph else []):
                    rss = _rss_mb(pid)
                    if rss is not None:
                        memory.setdefault(name, []).append((round(monitor.sim_time, 2), rss))
            if interrupted.signal:
                reason = f"interrupted by {interrupted.signal} at t = {monitor.sim_time:.1f} s"
                break
            t = monitor.sim_time
            if t > last_t:
                last_t, last_advance = t, time.monotonic()
            if t - last_print >= 1.0 and not config.quiet:
                last_print = t
                print(_progress(monitor, path, config.start_delay, t), flush=True)
            if t >= end_time:
                completed, reason = True, f"path '{config.path}' completed"
                break
            if monitor.task_stopped and t >= monitor.task_stopped[0] + config.tail:
                reason = f"the task controller stopped the robot at t = {monitor.task_stopped[0]:.1f} s: " \
                         f"{monitor.task_stopped[1]}"
                break
            held = monitor.holding_since
            if held and t >= held[0] + config.max_hold:
                reason = f"the robot held still for {config.max_hold:g} s from t = {held[0]:.1f} s because its " \
                         f"inputs were not trustworthy ({held[1]})"
                break
            dead = graph.dead([n for n in names if not (killed and killed == (n, "killed"))]) if graph else []
            if dead:
                reason = "a node died: " + ", ".join(dead)
                break
            if spinner.error is not None:
                reason = f"a callback raised: {spinner.error!r}"
                break
            if time.monotonic() - last_advance > (60.0 if t == 0 else 20.0):
                reason = f"sim time stopped advancing at {t:.2f} s"
                break
        interrupted.restore()  # a second Ctrl-C during the shutdown below is the user's to give
        # shut the controllers down: the fake BOW's own command timeouts must bring the robot to rest
        t_stop = monitor.sim_time
        statuses = dict(monitor.status)
        cpu = _cpu_share(cpu0, time.monotonic() - wall0, graph)
        if graph is not None:
            graph.stop([n for n in names if n != "fake_bow"])
        else:  # the executor stops running them, as if their processes had died (the same executor goes on
            # with the monitor and the fake BOW: shutting it down and starting another one sometimes left the
            # monitor unspun, and the run waited out its deadline with no sim time recorded)
            spinner.remove([nodes[n] for n in names if n != "fake_bow"])
        deadline = time.monotonic() + 30.0
        while monitor.sim_time < t_stop + 0.8 and time.monotonic() < deadline and not (graph and graph.dead(["fake_bow"])):
            time.sleep(0.02)
        wall = time.monotonic() - wall0
        if graph is not None:
            graph.stop(["fake_bow"])
        if nodes:
            nodes["fake_bow"].stop()
        spinner.stop()
        if injector is not None:
            first_bad, sent = injector.t_first, injector.sent
            injector.destroy()
        monitor.close()
        monitor_closed = True
        for node in nodes.values():
            node.destroy_node()
    finally:
        if graph is not None:
            graph.stop()
        if monitor is not None and not monitor_closed:
            monitor.close()
        rclpy.try_shutdown(context=ctx)

    from bow_sim_bridge import metrics

    table = PoseTable.load(node_parameters("pose_lookup", config).get("table_path") or config_dir() / "pose_lookup.json")
    kin = BowKinematics()
    from bow_sim_bridge.recording import RecordingError, check_recording

    try:
        info = check_recording(record)
        recording = {"file": record.name, "complete": True, "messages": info.messages,
                     "size_mb": round(info.size_bytes / 1e6, 1), "topics": info.topics}
    except RecordingError as err:
        recording = {"file": record.name, "complete": False, "error": str(err)}
    run_trace, keyframe_slots, first_person = metrics.trace_from_recording(record, keyframes)
    trace = run_trace.arrays()
    t_end = trace["strain"][-1, 0] if len(trace["strain"]) else 0.0
    phases = _phases(path, config.start_delay, t_end)
    figures, series = metrics.compute(run_trace, table, kin, kin, phases, config.start_delay)
    j, o = trace["joints"], trace["odom"]
    at_rest = bool(len(j) and len(o) and j[-1, 0] > t_stop + 0.5 and np.all(j[-1, 15:29] == 0.0)
                   and o[-1, 4] == 0.0 and o[-1, 5] == 0.0)
    max_stretch = figures["strain"]["max_stretch"]
    # the grippers and hands pin their patches of the sheet, so it cannot slip out; "held" means no link of
    # the mesh ever stretched to twice its rest length (a sheet torn apart, or a robot that ran off)
    sheet_held = bool(max_stretch is not None and max_stretch < 2.0)
    if completed and not sheet_held:
        reason = f"path '{config.path}' ran to its end but the sheet was pulled apart (max stretch {max_stretch:.2f})"
    qp = statuses.get("wholebody_qp: whole-body QP", (None, "", {}))[2]
    qp_failures = int(qp.get("qp_failures", -1)) if qp else None
    sim_time = float(j[-1, 0]) if len(j) else 0.0
    summary = {
        "path": config.path,
        "completed": completed and bool(len(j)) and sheet_held,
        "stopped_safely": at_rest,
        "reason": reason + ("; then the robot came to rest on the fake BOW's command timeouts" if at_rest
                            else "; the robot did NOT come to rest after the controllers stopped"),
        "sim_time_s": round(sim_time, 3),
        "wall_time_s": round(wall, 3),
        "real_time_factor": round(sim_time / wall, 3) if wall > 0 else None,
        "real_time_factor_requested": config.real_time_factor,
        "mode": "processes" if config.processes else "one process",
        "perception": config.perception,
        "feed_forward": config.feed_forward,
        "sheet_held": sheet_held,
        "qp_failures": qp_failures,
        "qp_relaxed": int(qp.get("qp_relaxed", 0)) if qp else None,
        "task_controller_stopped": (None if not monitor.task_stopped else
                                    {"t_s": monitor.task_stopped[0], "why": monitor.task_stopped[1]}),
        **figures,
        "cpu_share": cpu,
        "memory_mb": memory,
        "node_status": {k: {"level": v[0], "message": v[1], "values": v[2]} for k, v in statuses.items()},
        "recording": recording,
    }
    if spec is not None:
        from bow_sim_bridge.faults import evaluate

        summary["fault"] = evaluate(record, spec, config.start_delay + config.fault_start, config.fault_duration,
                                    summary, kin, first_bad, sent)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default) + "\n")
    from bow_sim_bridge import run_plots

    run_plots.strain_plot(out / "strain.png", series, phases, config.path)
    run_plots.paths_plot(out / "paths.png", series, trace, path, first_person, config.path)
    for tk, slot in keyframe_slots.items():
        if slot:
            run_plots.keyframe(out / f"keyframe_{tk - config.start_delay:04.1f}s.png", tk - config.start_delay,
                               slot, series, trace)
    if not config.quiet:
        print(result_line(config.path, summary, out), flush=True)
    return summary


def result_line(path, summary: dict, out) -> str:
    """The run's last line: outcome, reason, V against the optimum, times (strain "n/a" if the sim never ran)."""
    s = summary["strain"]
    g = lambda v, spec: "n/a" if v is None else format(v, spec)
    return (f"{path}: {'completed' if summary['completed'] else 'NOT completed'} "
            f"({summary['reason']}); V mean {g(s['mean'], '.3g')} max {g(s['max'], '.3g')} "
            f"(x{g(s['ratio_to_optimum_mean'], '.2f')} / x{g(s['ratio_to_optimum_max'], '.2f')} of the optimum); "
            f"sim {summary['sim_time_s']} s in {summary['wall_time_s']} s wall (RTF {summary['real_time_factor']}); "
            f"results in {out}")


def _build_nodes(ctx, names, config: RunConfig) -> dict:
    from bow_cloth_control.task_controller_node import TaskControllerNode
    from bow_cloth_control.wholebody_qp_node import WholeBodyQpNode
    from bow_cloth_perception.hand_extraction_node import HandExtraction
    from bow_cloth_planner.lookup_node import PoseLookup
    from bow_sim_bridge.fake_bow_node import FakeBow
    from bow_sim_bridge.ground_truth_hands import GroundTruthHands

    classes = {"hand_extraction": HandExtraction, "ground_truth_hands": GroundTruthHands, "pose_lookup": PoseLookup,
               "task_controller": TaskControllerNode, "wholebody_qp": WholeBodyQpNode}
    nodes = {"fake_bow": FakeBow(context=ctx, autostart=False,
                                 parameter_overrides=_parameters(node_parameters("fake_bow", config)))}
    for n in names[1:]:
        nodes[n] = classes[n](context=ctx, parameter_overrides=_parameters(node_parameters(n, config)))
    return nodes


def _progress(monitor: Monitor, path, delay: float, t: float) -> str:
    tp = t - delay
    phase = "settle" if tp < 0 else path.twist_at(tp)[3]
    task = monitor.status.get("task_controller: task controller")
    mode = task[2].get("mode", "?") if task else "?"
    return f"t = {t:5.1f} s  phase {phase:12s} V = {monitor.last_V:.3e}  task controller: {mode}"


def _rss_mb(pid: int) -> float | None:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return round(int(line.split()[1]) / 1024.0, 1)
    except OSError:
        return None
    return None


def _cpu_times() -> dict:
    t = os.times()
    return {"self": t.user + t.system}


def _cpu_share(cpu0: dict, wall: float, graph) -> dict:
    """CPU seconds per wall second: this process (all in-process nodes, or the monitor) and each child."""
    t = os.times()
    share = {"this_process": round((t.user + t.system - cpu0["self"]) / wall, 3)}
    if graph is not None:
        for name, p in graph.procs.items():
            try:
                with open(f"/proc/{p.pid}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
                ticks = os.sysconf("SC_CLK_TCK")
                share[name] = round((int(fields[11]) + int(fields[12])) / ticks / wall, 3)
            except (OSError, IndexError):
                share[name] = None
    return share


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(type(x))
