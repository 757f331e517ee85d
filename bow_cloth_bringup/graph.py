"""The graph of a co-transport run: its nodes in this process, or as ``ros2 run`` processes (all of them, or
some beside the rest in this process), the monitor that records every topic, and the executor that spins them.

:class:`RunningGraph` brings a run's graph up and shuts it down: the controllers first, so that the robot must
come to rest without them (a fake BOW process on its own command timeouts; one in this process is told they
left), then the fake BOW and the monitor.
"""
from __future__ import annotations

import dataclasses
import math
import os
import signal
import subprocess
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import rclpy
from ament_index_python.packages import get_package_prefix
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.signals import SignalHandlerOptions

from bow_cloth_bringup import kernels
from bow_cloth_bringup.faults import FAULTS, FaultInjector
from bow_cloth_bringup.recording import McapRecorder
from bow_cloth_bringup.run_config import RunConfig
from bow_cloth_bringup.shipped import shipped_parameters
from bow_cloth_bringup.wakeup_probe import WakeupProbe
from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.executor import LeanExecutor
from bow_cloth_control.task_controller_node import TaskControllerNode
from bow_cloth_control.wholebody_qp_node import WholeBodyQpNode
from bow_cloth_perception.hand_extraction_node import HandExtraction
from bow_cloth_planner.lookup_node import PoseLookup
from bow_sim_bridge.fake_bow_node import FakeBow
from bow_sim_bridge.ground_truth_hands import GroundTruthHands

EXECUTABLES = {"fake_bow": ("bow_sim_bridge", "fake_bow"),
               "hand_extraction": ("bow_cloth_perception", "hand_extraction"),
               "ground_truth_hands": ("bow_sim_bridge", "ground_truth_hands"),
               "pose_lookup": ("bow_cloth_planner", "pose_lookup"),
               "task_controller": ("bow_cloth_control", "task_controller"),
               "wholebody_qp": ("bow_cloth_control", "wholebody_qp"),
               # the physical BOW's side (bow-cloth rehearse runs it against stand-ins of the lab's hosts)
               "baxter_arms": ("bow_robot_bridge", "arms"), "kinect": ("bow_robot_bridge", "kinect"),
               "commanded_odom": ("bow_robot_bridge", "commanded_odom")}
# on the wall clock, at a real-time priority as on a robot computer, above perception and the rest: the 100 Hz
# control loops, and the simulated robot's own loop (the physical BOW's state comes from hardware of its own)
CONTROL_LOOPS, RT_PRIORITY = ("task_controller", "wholebody_qp"), 10
REALTIME_NODES = ("fake_bow", *CONTROL_LOOPS)
# the chain's own order above the robot's side (the fake BOW, or the bridge's I/O, at RT_PRIORITY): the QP, whose
# command reaches the robot, over the task controller that feeds it, so that neither waits for a CPU behind what
# they do not depend on in their tick (a QP miss seen waiting 7.4 ms for one behind its equals)
CHAIN_PRIORITY = {"task_controller": RT_PRIORITY + 1, "wholebody_qp": RT_PRIORITY + 2}
# the simulated camera (the fake BOW's render child) below them: a real camera's frames come on time whatever the
# robot computer's load
CAMERA_PRIORITY = 5
NODE_CLASSES = {"fake_bow": FakeBow, "hand_extraction": HandExtraction, "ground_truth_hands": GroundTruthHands,
                "pose_lookup": PoseLookup, "task_controller": TaskControllerNode, "wholebody_qp": WholeBodyQpNode}


def node_names(config: RunConfig) -> list[str]:
    """The run's nodes, the fake BOW first."""
    return ["fake_bow", "hand_extraction" if config.perception == "camera" else "ground_truth_hands",
            "pose_lookup", "task_controller", "wholebody_qp"]


def node_parameters(node: str, config: RunConfig) -> dict:
    """The node's parameters: its file of the run's controller profile (config/<node>.yaml, or the profile's
    own), then what this run sets, then ``config.overrides``."""
    try:
        values = shipped_parameters(node, config.controller)
    except FileNotFoundError:  # a node without a shipped file (ground_truth_hands): its declared defaults
        values = {}
    if node != "fake_bow":  # in real time every node runs on the wall clock, as against the robot
        values["use_sim_time"] = values.get("use_sim_time", True) and not config.real_time
    if node == "fake_bow":
        values.update(real_time_factor=config.real_time_factor or 0.0, person_path=config.person_path or config.path,
                      person_start_delay=config.start_delay, clock="wall" if config.real_time else "sim",
                      lock_step=not config.real_time)
        if config.perception == "ground_truth":
            values["camera_rate"] = 0.0  # nothing looks at the images: the render is ~0.4 core at 15 Hz
        if config.cloth_rate is not None:
            values["cloth_rate"] = config.cloth_rate
    if node == "task_controller":  # the fake BOW's camera has no driver whose status could say it is lost
        values["camera_status"] = ""
    if node == "task_controller" and config.feed_forward is not None:
        values["feed_forward"] = config.feed_forward
    if node == "task_controller" and config.predict is not None:
        values["predict"] = config.predict
    if node == "wholebody_qp" and config.predict is False:
        values["weight_base_plan"] = 0.0
    if node in ("task_controller", "wholebody_qp"):
        values["diagnostics_period"] = 0.25  # the monitor reads their counts from /diagnostics
    if node == "fake_bow" and config.fault:
        spec = FAULTS[config.fault]
        if spec.fake_bow:
            values.update(spec.fake_bow, fault_start=config.start_delay + config.fault_start,
                          fault_duration=config.fault_duration)
    values.update(config.overrides.get(node, {}))
    return values


def _parameters(values: dict):
    return [Parameter(k, value=v) for k, v in values.items()]


# [s] of run time past max_hold after which a hold counts as reached without a status that says so: four of the
# task controller's statuses (every 0.25 s in a run) missed
HOLD_STATUS_SLACK = 1.0
RESTART_WAIT = 30.0  # [s] of wall time a restarted node may take to come up while the simulation is held
RESTART_SETTLE = 1.0  # [s] of wall time for the other nodes to match its endpoints, once this process sees them

# [s] of wall time the lock-step keeps holding once the controllers leave the executor, so that what they sent
# before still lands at its tick's sim time; then the fake BOW is told they left (FakeBow.release_lock_step)
RELEASE_GRACE = 0.1
TF_RATE = 30.0  # [Hz] of sim time: the recording's /tf (a 3-D view's robot), a quarter of the joint states' rate


def endpoint_gids(node: Node, name: str) -> dict[tuple[str, str], set[bytes]]:
    """{("pub" or "sub", topic): endpoint GIDs} of node ``name`` (namespace ``/``) as ``node``'s graph lists
    them: a restarted node's endpoints have new GIDs under its old name."""
    out = {}
    for kind, by_node, by_topic in (
            ("pub", node.get_publisher_names_and_types_by_node, node.get_publishers_info_by_topic),
            ("sub", node.get_subscriber_names_and_types_by_node, node.get_subscriptions_info_by_topic)):
        try:
            topics = [t for t, _ in by_node(name, "/")]
        except RuntimeError:  # rclpy's NodeNameNonExistentError: not (or no longer) in the graph
            continue
        for topic in topics:
            out[(kind, topic)] = {bytes(e.endpoint_gid) for e in by_topic(topic) if e.node_name == name}
    return out


def _replaced(old: dict, new: dict) -> bool:
    """Whether every endpoint topic of ``old`` has an endpoint in ``new`` that is not one of the old ones, and
    none of the old ones is left (a killed process's endpoints stay matched until its DDS lease runs out). With
    nothing listed before (``old`` empty), whether ``new`` lists anything."""
    if not old:
        return any(new.values())
    return all(new.get(key, set()) - gids for key, gids in old.items()) \
        and not any(new.get(key, set()) & gids for key, gids in old.items())


class Monitor:
    """The run's observer node: records every topic to MCAP (raw: no conversion) and follows, live, only what
    ends the run (the task controller's status) and the progress line (strain). Its clock is the fake BOW's:
    sim time, or the wall clock, whose time since the fake BOW's ``clock_origin`` is then the run's time."""

    def __init__(self, context, record_path: Path, images: bool = True, wall_clock: bool = False):
        self.node = Node("run_monitor", context=context,
                         parameter_overrides=[Parameter("use_sim_time", value=not wall_clock)])
        self.wall_clock = wall_clock
        self.origin: float | None = None if wall_clock else 0.0  # [s] the stamp of sim time 0
        self.status: dict[str, tuple] = {}  # diagnostics name -> (level, message, values)
        self.task_stopped: tuple[float, str] | None = None
        self.sheet_failure: tuple[float, str] | None = None  # (sim time, why) the fake BOW's sheet diverged
        self.tracked, self.holding_since = False, None  # (sim time, why) the task controller began to hold
        self.held_for = 0.0  # [s] how long that hold had lasted at the task controller's latest status
        self.last_V = math.nan
        image_topics = {bow.COLOR_IMAGE.name, bow.DEPTH_IMAGE.name}
        self.recorder = McapRecorder(self.node, record_path,
                                     [t for t in bow.TOPICS if images or t.name not in image_topics],
                                     tf_rate=TF_RATE)

        def sub(topic, cb):
            return self.node.create_subscription(ros_io.msg_class(topic), topic.relative, cb, ros_io.qos(topic))

        def on_strain(m):
            self.last_V = m.vector.x

        def on_diag(m):
            for s in m.status:
                values = {kv.key: kv.value for kv in s.values}
                self.status[s.name] = (s.level[0] if isinstance(s.level, bytes) else int(s.level), s.message, values)
                if self.wall_clock and "clock_origin" in values:
                    self.origin = float(values["clock_origin"])
                if values.get("sheet") == "diverged" and not self.sheet_failure:
                    self.sheet_failure = (self.sim_time, s.message)
                if s.name.startswith("task_controller"):
                    mode = values.get("mode")
                    if mode == "stopped" and not self.task_stopped:
                        self.task_stopped = (self.sim_time, s.message)
                    if mode == "tracking":
                        self.tracked, self.holding_since, self.held_for = True, None, 0.0
                    elif mode == "holding" and self.tracked:
                        self._on_hold(m.header.stamp, values.get("mode_since_s"), s.message)

        sub(bow.CLOTH_STRAIN, on_strain)
        sub(bow.DIAGNOSTICS, on_diag)

    def _on_hold(self, stamp, since: str | None, why: str) -> None:
        """A task controller status that says it holds: the hold's start and length from the controller's own
        ticks (``mode_since_s`` against the status's stamp), so that whether a hold reached ``max_hold`` does not
        depend on when its statuses happened to come; without it (or on the wall clock before the run's origin
        is known), from this status's arrival."""
        if since is None or self.origin is None:
            if self.holding_since is None:
                self.holding_since = (self.sim_time, why)
            self.held_for = self.sim_time - self.holding_since[0]
            return
        start = float(since) - self.origin
        if self.holding_since is None or self.holding_since[0] != start:  # a new hold
            self.holding_since = (start, why)
        self.held_for = ros_io.time_from_msg(stamp) - float(since)

    def hold_reached(self, max_hold: float) -> bool:
        """Whether the task controller's hold has lasted ``max_hold`` [s]: by its statuses, or, should they stop
        coming (a dead or hung controller), by the run's time since the hold began, HOLD_STATUS_SLACK later."""
        if self.holding_since is None:
            return False
        return self.held_for >= max_hold or self.sim_time >= self.holding_since[0] + max_hold + HOLD_STATUS_SLACK

    @property
    def sim_time(self) -> float:
        """[s] the run's time: sim time, or wall time since the origin (0 until the fake BOW has said it)."""
        now = self.node.get_clock().now().nanoseconds * 1e-9
        if not self.wall_clock:
            return now
        return 0.0 if self.origin is None else max(0.0, now - self.origin)

    def close(self) -> None:
        self.recorder.close()
        self.node.destroy_node()


class Interrupt:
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
    """An executor spinning ``nodes`` on a thread of its own until :meth:`stop`: by default the
    :class:`~bow_cloth_control.executor.LeanExecutor`, which keeps its wait set (rclpy's executors rebuild it
    before every wait, ~1 ms of Python per message with our nodes)."""

    def __init__(self, context, kind: str, nodes):
        if kind == "events":
            self.executor = EventsExecutor(context=context)
        elif kind == "multi":
            self.executor = MultiThreadedExecutor(num_threads=3, context=context)
        elif kind == "single":
            self.executor = SingleThreadedExecutor(context=context)
        else:
            self.executor = LeanExecutor(context=context)
        for n in nodes:
            self.executor.add_node(n)
        self.error = None
        self.thread = threading.Thread(target=self._spin, name="run_executor", daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception as err:  # noqa: BLE001 - reported by the run, which then stops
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
        kernels.compile_all(env=env)  # compiled here once, not in each node process at the same time
        self.procs: dict[str, subprocess.Popen] = {}
        self.exits: dict[str, dict] = {}  # name -> {"s": [s] from SIGTERM to exit, "killed": SIGKILL needed}
        self._restart_offset = 0
        self.logs = {}
        self._env = env
        try:
            for name in names:
                pkg, exe = EXECUTABLES[name]
                cmd = [os.path.join(get_package_prefix(pkg), "lib", pkg, exe), "--ros-args"]
                for k, v in node_parameters(name, config).items():
                    cmd += ["-p", f"{k}:={_param_text(v)}"]
                log = open(log_dir / f"{name}.log", "w")
                self.logs[name] = log
                self.procs[name] = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)
        except BaseException:  # the caller never gets this object to stop: stop what was started here
            self.stop(timeout=5.0)
            raise

    def kill(self, name: str) -> None:
        """SIGKILL: the node gets no chance to say goodbye (a crash)."""
        self.procs[name].kill()
        self.procs[name].wait()

    def restart(self, name: str) -> None:
        old = self.procs[name]
        self.logs[name].flush()
        self._restart_offset = self.logs[name].tell()
        self.procs[name] = subprocess.Popen(old.args, env=self._env, stdout=self.logs[name], stderr=subprocess.STDOUT)

    def has_started(self, name: str) -> bool:
        """Whether ``name``'s restarted process has logged its first line (its nodes log once built; the graph
        still lists a killed node's publishers until its lease runs out, so it cannot tell)."""
        with open(self.logs[name].name, "rb") as f:
            f.seek(self._restart_offset)
            return f"[{name}]".encode() in f.read()

    def realtime_priority(self, names, priority: int = RT_PRIORITY) -> bool:
        """:func:`realtime_priority` for the processes of ``names`` that run here, once they run: the control
        loops at their :data:`CHAIN_PRIORITY`, the others at ``priority``."""
        here = [n for n in names if n in self.procs]
        return all([realtime_priority([self.procs[n].pid], CHAIN_PRIORITY.get(n, priority)) for n in here])

    def children(self, name: str) -> list[int]:
        """The pids of the child processes of ``name``'s process (the fake BOW's render child)."""
        pid = self.procs[name].pid
        try:
            return [int(c) for t in os.listdir(f"/proc/{pid}/task")
                    for c in Path(f"/proc/{pid}/task/{t}/children").read_text().split()]
        except OSError:  # gone
            return []

    def dead(self, names=None) -> list[str]:
        return [f"{n} (exit {p.returncode})" for n, p in self.procs.items()
                if (names is None or n in names) and p.poll() is not None]

    def stop(self, names=None, timeout: float = 10.0) -> dict:
        """SIGTERM to each of ``names`` (default all), SIGKILL to any still up ``timeout`` [s] later; returns
        their exit codes. Each signalled process's time to exit [s] and whether it was killed go to ``exits``."""
        names = list(self.procs) if names is None else names
        t0 = time.monotonic()
        running = [n for n in names if self.procs[n].poll() is None]
        for n in running:
            self.procs[n].send_signal(signal.SIGTERM)
        left = set(running)
        while left and time.monotonic() < t0 + timeout:  # each exit stamped when it happens, not when reaped
            for n in [n for n in left if self.procs[n].poll() is not None]:
                self.exits[n] = {"s": round(time.monotonic() - t0, 3), "killed": False}
                left.discard(n)
            time.sleep(0.01)
        for n in left:  # their threads' stacks into their logs (node_main.run), then the kill
            self.procs[n].send_signal(signal.SIGUSR1)
        if left:
            time.sleep(0.5)
        for n in left:
            self.procs[n].kill()
            self.exits[n] = {"s": round(time.monotonic() - t0, 3), "killed": True}
        codes = {n: self.procs[n].wait() for n in names}
        for n in names:
            self.logs[n].close()
        return codes


def realtime_priority(pids, priority: int = RT_PRIORITY) -> bool:
    """Every thread of each process in ``pids`` at SCHED_FIFO ``priority``, as on a robot computer
    (``chrt -f``); False if not allowed (no CAP_SYS_NICE). Threads made later keep the normal priority, so call it
    once the nodes run (their executor and DDS threads are there by then)."""
    try:
        for pid in pids:
            for tid in os.listdir(f"/proc/{pid}/task"):
                os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, OSError):
        return False
    return True


def _param_text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f"'{v}'" if v else "''"
    if isinstance(v, list):
        return "[" + ",".join(repr(float(x)) for x in v) + "]"
    return repr(v)


def _rss_mb(pid: int) -> float | None:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return round(int(line.split()[1]) / 1024.0, 1)
    except OSError:
        return None
    return None


def cpu_seconds(graph: ProcessGraph | None, exclude: tuple = ()) -> dict:
    """CPU seconds used so far: this process (all in-process nodes, or the monitor), each node process, and the
    processes those started (the fake BOW's render child) as ``<parent>_children`` but the pids in ``exclude``
    (the wake-up probe: not the graph's); None where unreadable."""
    out = {"this_process": _cpu_seconds()}
    procs = {name: p.pid for name, p in graph.procs.items()} if graph is not None else {}
    if "fake_bow" not in procs:  # the in-process fake BOW's render child
        out["this_process_children"] = cpu_of([c for c in _children(os.getpid())
                                                if c not in exclude and c not in procs.values()])
    for name, pid in procs.items():
        out[name] = cpu_of([pid])
        out[f"{name}_children"] = cpu_of(_children(pid))
    return out


def cpu_share(before: dict, after: dict, wall: float) -> dict:
    """CPU seconds per wall second between two :func:`cpu_seconds` readings ``wall`` [s] apart (a process not
    read before counts from its start)."""
    share = {}
    for name, cpu in after.items():
        if cpu is not None and wall > 0:
            share[name] = round((cpu - (before.get(name) or 0.0)) / wall, 3)
    return {k: v for k, v in share.items() if not (k.endswith("_children") and v == 0.0)}


def _children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(c) for c in f.read().split()]
    except OSError:
        return []


def cpu_of(pids: list[int]) -> float | None:
    """CPU seconds (user + system) the processes ``pids`` have used, None if none could be read."""
    total, seen = 0.0, False
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
            seen = True
        except (OSError, IndexError):
            pass
    return total if seen else None


def _round(cpu: float | None, wall: float) -> float | None:
    return None if cpu is None else round(cpu / wall, 3)


def build_nodes(context, names: list[str], config: RunConfig) -> dict:
    """The nodes of the run in this process (the fake BOW built unstarted: :meth:`FakeBow.start` starts it)."""
    nodes = {}
    for name in names:
        kwargs = {"autostart": False} if name == "fake_bow" else {}
        overrides = _parameters(node_parameters(name, config))
        nodes[name] = NODE_CLASSES[name](context=context, parameter_overrides=overrides, **kwargs)
    return nodes


@dataclass
class Stopped:
    """What the graph had said when its controllers were shut down."""

    t_stop: float  # [s] sim time of the shutdown
    statuses: dict  # diagnostics name -> (level, message, values), the last of each
    task_stopped: tuple | None  # (sim time, why) the task controller stopped the robot, if it did
    sheet_failure: tuple | None  # (sim time, why) the fake BOW's sheet diverged, if it did
    cpu: dict  # CPU seconds per wall second, per process, from the graph's construction (start-up included)
    wall: float  # [s] wall time of the run, up to the robot's rest
    memory: dict  # process -> [(sim time, RSS MB)]
    first_bad: float | None  # message faults: sim time of the first bad message
    sent: int | None  # message faults: how many were sent
    origin: float = 0.0  # [s] the recording's stamp of sim time 0 (the wall clock's, in real time)
    restart_wait_s: float | None = None  # node faults: [s] of wall time the simulation was held for the restart
    # from the clock's start to the shutdown (start-up and the rest after it left out): {"wall_s", "sim_s",
    # "startup_wall_s", "cpu": CPU seconds per wall second per process}; None if the clock never started
    running: dict | None = None
    realtime_priority: bool = False  # the fake BOW, its camera and the control loops ran at SCHED_FIFO
    # node processes: name -> {"s": [s] from SIGTERM to exit, "killed": it needed SIGKILL}; empty if there were none
    exits: dict = dataclasses.field(default_factory=dict)
    released: bool = False  # the fake BOW was told its controllers left (FakeBow.release_lock_step)
    wakeup: dict | None = None  # on the wall clock: the machine's own wake-up lateness (wakeup_probe), else None


class RunningGraph:
    """A run's graph, up from construction until :meth:`close`: the monitor, the nodes (in this process on one
    executor, as processes, or ``config.own_process`` as processes beside the rest here), a fault injector for
    message faults, and the executor's thread."""

    def __init__(self, config: RunConfig, names: list[str], record: Path, out: Path):
        unknown = set(config.own_process) - set(names)
        if unknown:
            raise ValueError(f"own_process: {', '.join(sorted(unknown))} not in this run's graph")
        self.config, self.names, self.out = config, names, out
        self.context = Context()
        rclpy.init(context=self.context, domain_id=config.domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.wall0, self._cpu0 = time.monotonic(), {"this_process": _cpu_seconds()}
        self._clock_started: tuple | None = None  # (wall time, sim time, cpu_seconds) when sim time first moved
        self.processes: ProcessGraph | None = None
        self.nodes: dict = {}
        self.injector: FaultInjector | None = None
        self.spinner: Spinner | None = None
        self.killed: tuple[str, str] | None = None  # node faults: (node, "killed" or "restarted")
        self._old_endpoints: dict = {}  # the killed node's endpoints (endpoint_gids) before the kill
        self.restart_wait_s: float | None = None  # wall time the simulation was held for the restart
        self._fake_bow_params: AsyncParameterClient | None = None
        self.realtime_priority = False  # REALTIME_NODES and the camera's renderer run at SCHED_FIFO
        self.probe: WakeupProbe | None = None  # on the wall clock, from the clock's start to the shutdown
        self.memory: dict[str, list] = {}
        self._next_sample = time.monotonic()
        self._monitor_open = False
        spec = FAULTS[config.fault] if config.fault else None
        try:
            self.monitor = Monitor(self.context, record, images=config.record_images, wall_clock=config.real_time)
            self._monitor_open = True
            separate = list(names) if config.processes else [n for n in names if n in config.own_process]
            if separate:  # the fake BOW starts once every node listens
                waits = names[1:] + ["run_monitor"] if config.processes else separate
                overrides = dict(config.overrides)
                overrides["fake_bow"] = dict(overrides.get("fake_bow", {}), wait_for_nodes=",".join(waits))
                config = dataclasses.replace(config, overrides=overrides)
                env = dict(os.environ, ROS_DOMAIN_ID=str(self.context.get_domain_id()))
                self.processes = ProcessGraph(separate, config, env, out)
            self.nodes = build_nodes(self.context, [n for n in names if n not in separate], config)
            if spec is not None and spec.kind == "message":
                start = config.start_delay + config.fault_start
                self.injector = FaultInjector(self.context, spec.name, start, config.fault_duration)
            extra = [self.injector.node] if self.injector else []
            self.spinner = Spinner(self.context, config.executor, [self.monitor.node, *extra, *self.nodes.values()])
            if self.nodes:  # once the nodes of their own processes are up, if any
                self.nodes["fake_bow"].start_when_up()
        except BaseException:
            self.close()
            raise

    @property
    def sim_time(self) -> float:
        return self.monitor.sim_time

    def node_fault(self, node: str, start: float, end: float) -> None:
        """Kill ``node``'s process at sim time ``start``, start it again at ``end``; the simulation is held while
        the new process starts (seconds of wall time: imports, the compiled kernels), so that the node is away
        for ``end - start`` of sim time, whatever the machine."""
        t = self.sim_time
        if self.killed is None and t >= start:
            self._old_endpoints = endpoint_gids(self.monitor.node, node)
            self.processes.kill(node)
            self.killed = (node, "killed")
        elif self.killed == (node, "killed") and t >= end:
            self._set_fake_bow(paused=True)
            t0 = time.monotonic()
            self.processes.restart(node)
            self.killed = (node, "restarted")
            deadline = t0 + RESTART_WAIT
            while not self.processes.has_started(node) and time.monotonic() < deadline:
                time.sleep(0.05)
            # built is not yet discovered: hold until this process's graph lists the new node's endpoints, and
            # no longer the dead one's (config/fastdds.xml: a 5-s lease)
            while not _replaced(self._old_endpoints, endpoint_gids(self.monitor.node, node)) \
                    and time.monotonic() < deadline:
                time.sleep(0.05)
            if time.monotonic() >= deadline:
                self.monitor.node.get_logger().warning(
                    f"{node} restarted, but the graph did not show it replacing its predecessor within "
                    f"{RESTART_WAIT:g} s: going on")
            time.sleep(RESTART_SETTLE)  # the graph lists them here: let the other nodes' ends match them too
            self.restart_wait_s = round(time.monotonic() - t0, 2)
            self._set_fake_bow(paused=False)

    def _set_fake_bow(self, **values) -> None:
        """Set the fake BOW's parameters through its parameter service (the run's executor spins the monitor)."""
        if self._fake_bow_params is None:  # one client for the run (the monitor node owns and ends it)
            self._fake_bow_params = AsyncParameterClient(self.monitor.node, "fake_bow")
        client = self._fake_bow_params
        if not client.wait_for_services(timeout_sec=5.0):
            raise RuntimeError("the fake BOW's parameter services are not there")
        future = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
        deadline = time.monotonic() + 5.0
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        if not future.done() or not all(r.successful for r in future.result().results):
            raise RuntimeError(f"the fake BOW did not take {values}")

    def sample_memory(self) -> None:
        """Every ``memory_period`` s of wall time: each process's resident memory."""
        if time.monotonic() < self._next_sample:
            return
        self._next_sample += self.config.memory_period
        pids = [("this_process", os.getpid())]
        if self.processes:
            pids += [(n, p.pid) for n, p in self.processes.procs.items()]
        for name, pid in pids:
            rss = _rss_mb(pid)
            if rss is not None:
                self.memory.setdefault(name, []).append((round(self.sim_time, 2), rss))

    def failure(self) -> str | None:
        """Why the graph cannot go on (a node died, a callback raised), or None."""
        if self.processes:
            dead = self.processes.dead([n for n in self.names if self.killed != (n, "killed")])
            if dead:
                return "a node died: " + ", ".join(dead)
        if self.spinner.error is not None:
            return f"a callback raised: {self.spinner.error!r}"
        return None

    def shut_down(self) -> Stopped:
        """Stop the controllers, wait (0.8 s of sim time, 1.3 s on the wall clock) for the robot to come to rest
        (a fake BOW process on its own command timeouts; the fake BOW in this process, told they left, stops it at
        its next lock-step hold, as its watchdog did after the hold), then stop the fake BOW, the executor
        and the monitor."""
        t_stop, statuses = self.sim_time, dict(self.monitor.status)
        now, cpu_now = time.monotonic(), cpu_seconds(self.processes, (self.probe.pid,) if self.probe else ())
        wakeup, self.probe = (self.probe.stop() if self.probe else None), None
        cpu = cpu_share(self._cpu0, cpu_now, now - self.wall0)
        running = None
        if self._clock_started is not None:
            wall_c, sim_c, cpu_c = self._clock_started
            running = {"wall_s": now - wall_c, "sim_s": t_stop - sim_c, "startup_wall_s": wall_c - self.wall0,
                       "cpu": cpu_share(cpu_c, cpu_now, now - wall_c)}
        controllers = [n for n in self.names if n != "fake_bow"]
        released = False
        if self.processes is not None:
            self.processes.stop([n for n in controllers if n in self.processes.procs])
        if "fake_bow" in self.nodes:  # the executor stops running them, as if their processes had died
            # (replacing the executor sometimes left the monitor unspun, and the run waited out its deadline with
            # no sim time recorded)
            self.spinner.remove([self.nodes[n] for n in controllers if n in self.nodes])
            if not self.config.real_time:  # on the wall clock nothing waits for them
                time.sleep(RELEASE_GRACE)
                self.nodes["fake_bow"].release_lock_step()
                released = True
        deadline = time.monotonic() + 30.0
        # on the wall clock the fake BOW's stamps may lag the wall by up to its 0.25-s overrun limit
        rest_wait = 0.8 + (0.5 if self.config.real_time else 0.0)
        while (self.sim_time < t_stop + rest_wait and time.monotonic() < deadline
               and not (self.processes and self.processes.dead(["fake_bow"]))):
            time.sleep(0.02)
        wall = time.monotonic() - self.wall0
        # the recording ends with the rest: a fake BOW process slow to exit runs free, unpaced, meanwhile
        self.monitor.recorder.close()
        if "fake_bow" in self.nodes:
            self.nodes["fake_bow"].stop()
        else:
            self.processes.stop(["fake_bow"])
        self.spinner.stop()
        first_bad, sent = (self.injector.t_first, self.injector.sent) if self.injector else (None, None)
        task_stopped, sheet_failure = self.monitor.task_stopped, self.monitor.sheet_failure
        origin = self.monitor.origin or 0.0
        self.monitor.close()
        self._monitor_open = False
        self._destroy_nodes()
        exits = dict(self.processes.exits) if self.processes is not None else {}
        return Stopped(t_stop, statuses, task_stopped, sheet_failure, cpu, wall, self.memory, first_bad, sent,
                       origin, self.restart_wait_s, running, self.realtime_priority, exits, released, wakeup)

    def note_sim_time(self, t: float) -> None:
        """The watch's sim time ``t`` [s]: the first that is past zero starts the running figures (the graph's
        start-up, process starts and discovery, is not its speed)."""
        if self._clock_started is None and t > 0.0:
            self._clock_started = (time.monotonic(), t, cpu_seconds(self.processes))
            if self.config.real_time:  # beside the control loops: were their misses the machine's?
                self.probe = WakeupProbe(self.out / "wakeup_probe.log")
            if self.config.real_time and self.config.realtime_priority and self.config.processes:
                self.realtime_priority = (self.processes.realtime_priority(REALTIME_NODES)
                                          and realtime_priority(self.processes.children("fake_bow"), CAMERA_PRIORITY))

    def _destroy_nodes(self) -> None:
        """The in-process nodes (the fake BOW closes its render process) and the injector, once."""
        nodes, self.nodes = self.nodes, {}
        for node in nodes.values():
            node.destroy_node()
        if self.injector is not None:
            self.injector.destroy()
            self.injector = None

    def close(self) -> None:
        """Whatever is still up goes down (also after an error half-way through)."""
        if self.probe is not None:
            self.probe.stop()
            self.probe = None
        if self.processes is not None:
            self.processes.stop()
        if self.spinner is not None and self.spinner.thread.is_alive():
            self.spinner.stop()
        self._destroy_nodes()  # the fake BOW's destroy_node stops its physics thread
        if self._monitor_open:
            self.monitor.close()
            self._monitor_open = False
        rclpy.try_shutdown(context=self.context)


def _cpu_seconds() -> float:
    t = os.times()
    return t.user + t.system
