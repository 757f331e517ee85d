"""``bow-cloth rehearse``: the graph as it will run on the physical BOW, against stand-ins of the lab's hosts.

Every node runs in its own process on the wall clock (``use_sim_time:=false``), as on the robot: the bridge
(:mod:`bow_robot_bridge`: arms and head, Kinect, commanded odometry) and the controller side (hand extraction,
pose lookup, task controller, whole-body QP with ``cmd_vel_stamped:=false``, the wheelchair's Twist). In place
of the lab's hosts, the stand-ins of :mod:`bow_robot_bridge.standins`: kinematic arms starting in the carry pose, a
head, and a Kinect serving the co-transport's start as the head's Kinect sees it (:mod:`kinect_scene`: the
person holding the sheet with the robot, standing still).

The rehearsal runs ``duration`` seconds once the task controller is tracking, then kills one stand-in (SIGKILL,
as a host crashes) and measures how long until every command the graph sends (the 14 arm velocities and the
base's twist) is zero. ``summary.json`` and the last printed line (JSON) hold the figures: the control loops'
deadline misses and worst lateness, what reached the stand-in arms, the camera's rate, the time to zero.
"""
from __future__ import annotations

import json
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import Twist
from rclpy.context import Context
from rclpy.node import Node
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64MultiArray

from bow_cloth_bringup.cotransport import control_deadlines, misses_line
from bow_cloth_bringup.graph import CONTROL_LOOPS, ProcessGraph, Spinner, cpu_of
from bow_cloth_bringup.kinect_scene import record_scene
from bow_cloth_bringup.run_config import RunConfig
from bow_cloth_bringup.shipped import shipped_parameters
from bow_cloth_bringup.wakeup_probe import WakeupProbe, machine_line
from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_robot_bridge.standins import StandInProcess
from bow_sim_bridge.fake_bow_node import CARRY_ARMS

NODES = ["baxter_arms", "kinect", "commanded_odom", "hand_extraction", "pose_lookup", "task_controller",
         "wholebody_qp"]
STANDINS = ("arms", "peripherals", "kinect")
START_TIMEOUT = 90.0  # [s] for the graph to start and the task controller to track (numba kernels load per node)
AFTER_KILL = 2.0  # [s] watched after the kill
ZERO_WITHIN = 0.2  # [s] every command zero this soon after a host dies
# the lab's hosts run on computers of their own, not the robot's: here the stand-ins share its cores, and yield them
NICE = 10
# the 100 Hz loop and what feeds it, on a robot computer at a real-time priority (chrt -f), above perception
CONTROL_PATH = ("baxter_arms", "commanded_odom", *CONTROL_LOOPS)


@dataclass
class RehearsalConfig:
    out: str = "results/rehearsal"
    duration: float = 60.0  # [s] of wall time with the task controller tracking
    kill: str = "arms"  # the stand-in killed at the end: arms, peripherals, kinect, or "" (none)
    domain_id: int | None = None
    quiet: bool = False
    realtime: bool = True  # the control path's threads at SCHED_FIFO (as on a robot computer), if allowed

    def __post_init__(self):
        if self.kill not in STANDINS + ("",):
            raise ValueError(f"kill must be one of {', '.join(STANDINS)} or empty, not {self.kill!r}")
        if not self.duration > 0:
            raise ValueError(f"duration must be > 0, not {self.duration}")


class _Watch:
    """What the graph sends and says, with the wall-clock arrival times [s, monotonic]."""

    def __init__(self, context: Context):
        self.node = Node("rehearsal_watch", context=context)
        self.lock = threading.Lock()
        self.arm: list[tuple[float, np.ndarray]] = []
        self.base: list[tuple[float, float, float]] = []
        self.joints: list[tuple[float, np.ndarray]] = []
        self.images = 0
        self.last_image: float | None = None  # [s] monotonic time of the newest image
        self.status: dict[str, tuple] = {}

        def sub(topic, kind, cb):
            self.node.create_subscription(kind, topic.relative, cb, ros_io.qos(topic))

        def on_arm(m):
            with self.lock:
                self.arm.append((time.monotonic(), np.asarray(m.data, dtype=float)))

        def on_base(m):
            with self.lock:
                self.base.append((time.monotonic(), m.linear.x, m.angular.z))

        def on_joints(m):
            with self.lock:
                self.joints.append((time.monotonic(), np.asarray(m.position[:bow.N_ARM_JOINTS], dtype=float)))

        def on_image(_):
            self.images += 1
            self.last_image = time.monotonic()

        def on_diag(m):
            for s in m.status:
                level = s.level[0] if isinstance(s.level, bytes) else int(s.level)
                with self.lock:
                    self.status[s.name] = (level, s.message, {kv.key: kv.value for kv in s.values})

        sub(bow.ARM_VELOCITY_COMMAND, Float64MultiArray, on_arm)
        sub(bow.CMD_VEL, Twist, on_base)
        sub(bow.JOINT_STATES, JointState, on_joints)
        sub(bow.COLOR_IMAGE, Image, on_image)
        sub(bow.DIAGNOSTICS, ros_io.msg_class(bow.DIAGNOSTICS), on_diag)

    def statuses(self) -> dict:
        with self.lock:
            return dict(self.status)

    def mode(self) -> str:
        task = next((v for k, v in self.statuses().items() if k.startswith("task_controller")), None)
        return task[2].get("mode", "") if task else ""


def _zero_after(times_values, t_kill: float) -> tuple[float | None, int]:
    """(seconds from the kill to the first command of the all-zero run that ends the record, or None if the last
    command is not zero or nothing came after the kill; the number of commands after the kill)."""
    after = [(t, np.asarray(v)) for t, v in times_values if t >= t_kill]
    if not after or np.any(after[-1][1] != 0.0):
        return None, len(after)
    k = len(after) - 1
    while k > 0 and not np.any(after[k - 1][1] != 0.0):
        k -= 1
    return after[k][0] - t_kill, len(after)


def _misses_since(start: dict, end: dict) -> dict:
    """The deadline misses between two :func:`control_deadlines` readings, also by loop and by cause; the worst
    lateness and the longest interval are the whole run's (the nodes report only their maximum)."""
    if end["control_deadline_misses"] is None:
        return end

    def since(key):
        before = start[key] or {}
        return None if end[key] is None else {k: v - before.get(k, 0) for k, v in end[key].items()}

    return dict(end, control_deadline_misses=end["control_deadline_misses"] - (start["control_deadline_misses"] or 0),
                control_deadline_misses_by_loop=since("control_deadline_misses_by_loop"),
                control_deadline_misses_by_cause=since("control_deadline_misses_by_cause"),
                control_deadline_misses_start_up=start["control_deadline_misses"])


def rehearse(config: RehearsalConfig) -> dict:
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    say = (lambda *a: None) if config.quiet else (lambda *a: print(*a, flush=True))
    scene, calibration = record_scene(out)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    if config.domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(config.domain_id)
    standins, graph, ctx, spinner, probe = {}, None, None, None, None
    try:
        for kind, args in (("arms", ["--q0", *CARRY_ARMS]), ("peripherals", []),
                           ("kinect", ["--scene", scene, "--scene-calibration", calibration])):
            standins[kind] = StandInProcess(kind, args, env, out / f"standin_{kind}.log", NICE)
        run = RunConfig(out=str(out), real_time=True, domain_id=config.domain_id, overrides={
            "baxter_arms": {"baxter_url": standins["arms"].url, "peripherals_url": standins["peripherals"].url},
            "kinect": {"kinect_url": standins["kinect"].url, "calibration_dir": str(calibration)},
            # the base held: the recorded scene stands still in the camera wherever the base drives, so hands seen
            # from a moving base move with it and the QP would chase them (52 m in 60 s, seen once)
            "wholebody_qp": {"cmd_vel_stamped": False, "base_max_linear_velocity": 0.0,
                             "base_max_angular_velocity": 0.0},
            # the robot's Kinect bridge is here (runs against the fake BOW watch no camera driver's status)
            "task_controller": {"camera_status": shipped_parameters("task_controller")["camera_status"]}})
        ctx = Context()
        rclpy.init(context=ctx, domain_id=config.domain_id)
        watch = _Watch(ctx)
        spinner = Spinner(ctx, "lean", [watch.node])
        graph = ProcessGraph(NODES, run, env, out)
        say(f"rehearsal: stand-ins at {', '.join(s.url for s in standins.values())}; waiting for the graph")
        deadline = time.monotonic() + START_TIMEOUT
        while watch.mode() != "tracking" and time.monotonic() < deadline and not graph.dead():
            time.sleep(0.1)
        if watch.mode() != "tracking":
            raise RuntimeError(f"the task controller did not track within {START_TIMEOUT:g} s (mode "
                               f"{watch.mode() or 'unknown'}; dead: {graph.dead() or 'none'}; logs in {out})")
        # once they run: the threads they have by then (executor, DDS, the bridge's I/O) are all there
        realtime = config.realtime and graph.realtime_priority(CONTROL_PATH)
        probe = WakeupProbe(out / "wakeup_probe.log")  # beside the loops: were their misses the machine's?
        t0 = time.monotonic()
        at_start = control_deadlines(watch.statuses())  # the misses of the start-up (kernels loading) are not counted
        pids = {**{n: p.pid for n, p in graph.procs.items()},
                **{f"standin_{k}": s.proc.pid for k, s in standins.items()}, "rehearsal": os.getpid()}
        cpu0 = {n: cpu_of([pid]) for n, pid in pids.items()}
        with watch.lock:
            q_start = watch.joints[-1][1] if watch.joints else None
            images0 = watch.images
        say(f"rehearsal: tracking; running {config.duration:g} s")
        while time.monotonic() - t0 < config.duration and not graph.dead():
            time.sleep(0.2)
        statuses = watch.statuses()
        wall = time.monotonic() - t0
        wakeup, probe = probe.stop(), None
        cpu = {n: round((cpu_of([pid]) - cpu0[n]) / wall, 3) for n, pid in pids.items()
               if cpu0[n] is not None and cpu_of([pid]) is not None}
        with watch.lock:
            arm_run = [v for t, v in watch.arm if t >= t0]
            q_end = watch.joints[-1][1] if watch.joints else None
            images = watch.images - images0
            t_end, last_image = time.monotonic(), watch.last_image
        t_kill = time.monotonic()
        if config.kill:
            standins[config.kill].proc.kill()
            say(f"rehearsal: killed the {config.kill} stand-in")
        time.sleep(AFTER_KILL)
        with watch.lock:
            arm_zero, arm_after = _zero_after(watch.arm, t_kill)
            base_zero, base_after = _zero_after([(t, (v, w)) for t, v, w in watch.base], t_kill)
        dead = graph.dead()
        summary = {
            "duration_s": config.duration,
            "nodes_died": dead,
            **_misses_since(at_start, control_deadlines(statuses)),
            "arm_commands": len(arm_run),
            "arm_commands_nonzero": int(sum(np.any(v != 0.0) for v in arm_run)),
            "arm_command_max_rad_s": float(max((np.max(np.abs(v)) for v in arm_run), default=0.0)),
            "arm_joint_travel_rad": (float(np.max(np.abs(q_end - q_start))) if q_start is not None
                                     and q_end is not None else None),
            "camera_rate_hz": round(images / config.duration, 2),
            # [s] from the newest image to the window's end: frames still coming, not only a burst at the start
            "camera_last_frame_age_s": None if last_image is None else round(t_end - last_image, 3),
            "cpu_share": dict(cpu, total=round(sum(cpu.values()), 3)),  # [core-s per s] during the window
            "task_controller": {k: v for k, v in next((s[2] for n, s in statuses.items()
                                                       if n.startswith("task_controller")), {}).items()
                                if k in ("mode", "position_error_m", "orientation_error_deg", "width_error_m",
                                         "camera_status_seen")},
            "base_pose_end": {k: v for k, v in next((s[2] for n, s in statuses.items()
                                                     if n.startswith("commanded_odom")), {}).items()
                              if k in ("x", "y", "theta")},
            "realtime_priority": realtime,
            "machine_wakeup": wakeup,
            "killed": config.kill,
            "arm_zero_after_kill_s": None if arm_zero is None else round(arm_zero, 4),
            "base_zero_after_kill_s": None if base_zero is None else round(base_zero, 4),
            "commands_after_kill": {"arm": arm_after, "base": base_after},
        }
    finally:
        if probe is not None:
            probe.stop()
        if graph is not None:
            graph.stop()
        if spinner is not None:
            spinner.stop()
        if ctx is not None:
            rclpy.try_shutdown(context=ctx)
        for s in standins.values():
            s.close()
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    say(f"rehearsal: {misses_line(summary)}, worst lateness "
        f"{summary['control_worst_lateness_ms']} ms{machine_line(summary['machine_wakeup'])}; "
        f"{summary['arm_commands_nonzero']} moving arm commands, camera {summary['camera_rate_hz']} Hz; after the "
        f"{config.kill or 'no'} kill every arm command zero in {summary['arm_zero_after_kill_s']} s, the base's in "
        f"{summary['base_zero_after_kill_s']} s")
    return summary
