"""The bring-up scenario behind ``bow-cloth bringup``: the fake BOW driven through a scripted motion.

A commander node on sim time sends the base and arm commands of a short script (drive, turn, arm
motion, then silence so the command timeout must stop the robot); a recorder keeps what the robot
reported. The run writes ``summary.json``, ``bringup.png`` (top-down path against the unicycle model's
prediction, joint positions against their limits) and ``camera.png`` (the head camera's last frame).
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import rclpy
from geometry_msgs.msg import TwistStamped
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.executor import LeanExecutor
from bow_cloth_control.interface import ARM_JOINTS
from bow_sim_bridge.fake_bow_node import FakeBow
from bow_sim_bridge.unicycle import Pose2D, integrate

matplotlib.use("Agg")  # figures go to files; never a window

# phase name -> (start [s], end [s], v [m/s], omega [rad/s], arm amplitude [rad/s])
SCRIPT = (
    ("drive", 0.0, 4.0, 0.3, 0.0, 0.0),
    ("turn", 4.0, 8.0, 0.25, 0.3, 0.0),
    ("arms", 8.0, 11.0, 0.0, 0.0, 0.4),
    ("silence", 11.0, 12.5, None, None, None),  # no commands: the timeouts must stop the robot
)
PATHS = {"bringup": SCRIPT}
ARM_JOINTS_WAVED = ("left_s0", "left_e1", "left_w1", "right_s0", "right_e1", "right_w1")


@dataclass
class Trace:
    t: list
    x: list
    y: list
    theta: list
    v: list
    q: list  # (n, 14)


def _phase(script, t):
    for phase in script:
        if phase[1] <= t < phase[2]:
            return phase
    return None


def predicted_path(script, dt: float = 1.0 / 240.0):
    """The unicycle model's path for the script's base commands (x, y, theta arrays), from (0, 0, 0)."""

    pose, xs, ys = Pose2D(), [0.0], [0.0]
    for _, t0, t1, v, omega, _ in script:
        if v is None:
            continue
        for _ in range(int(round((t1 - t0) / dt))):
            pose = integrate(pose, v, omega, dt)
            xs.append(pose.x)
            ys.append(pose.y)
    return np.array(xs), np.array(ys), pose


def run(path: str, out_dir: str, real_time_factor: float = 1.0, domain_id: int | None = None) -> dict:
    """Run scenario ``path`` and write its results into ``out_dir``; returns the summary."""

    script = PATHS[path]
    end_time = script[-1][2]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    trace = Trace([], [], [], [], [], [])
    frames = []
    wall0 = time.monotonic()
    try:
        sim = FakeBow(context=ctx, autostart=False,  # the robot alone: no sheet, no person
                      parameter_overrides=[Parameter("real_time_factor", value=real_time_factor),
                                           Parameter("cloth", value=False)])
        cmd = Node("bringup_commander", context=ctx, parameter_overrides=[Parameter("use_sim_time", value=True)])
        pub_base = cmd.create_publisher(TwistStamped, bow.CMD_VEL.relative, ros_io.qos(bow.CMD_VEL))
        pub_arm = cmd.create_publisher(Float64MultiArray, bow.ARM_VELOCITY_COMMAND.relative,
                                       ros_io.qos(bow.ARM_VELOCITY_COMMAND))
        waved = [bow.ARM_JOINTS.index(n) for n in ARM_JOINTS_WAVED]

        def on_odom(msg):
            q = msg.pose.pose.orientation
            trace.t.append(ros_io.time_from_msg(msg.header.stamp))
            trace.x.append(msg.pose.pose.position.x)
            trace.y.append(msg.pose.pose.position.y)
            trace.theta.append(2 * math.atan2(q.z, q.w))
            trace.v.append(msg.twist.twist.linear.x)
            trace.q.append(sim.world.q.copy())

        def tick():
            t = cmd.get_clock().now().nanoseconds * 1e-9
            phase = _phase(script, t)
            if phase is None or phase[3] is None:
                return
            _, t0, _, v, omega, amp = phase
            msg = TwistStamped()
            msg.header.stamp = ros_io.time_msg(t)
            msg.twist.linear.x, msg.twist.angular.z = v, omega
            pub_base.publish(msg)
            u = np.zeros(bow.N_ARM_JOINTS)
            u[waved] = amp * math.sin(2 * math.pi * (t - t0) / 3.0) * np.array([1, 1, 1, -1, 1, 1])
            pub_arm.publish(Float64MultiArray(data=u.tolist()))

        cmd.create_subscription(ros_io.msg_class(bow.ODOM), bow.ODOM.relative, on_odom, ros_io.qos(bow.ODOM))
        cmd.create_subscription(ros_io.msg_class(bow.COLOR_IMAGE), bow.COLOR_IMAGE.relative, frames.append,
                                ros_io.qos(bow.COLOR_IMAGE))
        cmd.create_timer(0.02, tick)  # 50 Hz of sim time
        ex = LeanExecutor(context=ctx)
        ex.add_node(sim)
        ex.add_node(cmd)
        sim.start()
        last_print = -1.0
        while sim.sim_time < end_time:
            ex.spin_once(timeout_sec=0.05)
            if len(frames) > 3:
                del frames[:-1]
            if sim.sim_time - last_print >= 1.0:
                last_print = sim.sim_time
                phase = _phase(script, sim.sim_time)
                print(f"t = {sim.sim_time:5.1f} s  phase {phase[0] if phase else 'end':8s}  "
                      f"base ({sim.world.base.x:+.2f}, {sim.world.base.y:+.2f}) m", flush=True)
        sim.stop()
        counts = dict(sim.counts)
        limits = sim.world.limits
        final = sim.world.base
        stopped = bool(np.all(sim.world.qd == 0.0) and sim.world.base_twist == (0.0, 0.0))
        ex.remove_node(cmd)
        ex.remove_node(sim)
        cmd.destroy_node()
        sim.destroy_node()
        ex.shutdown()
    finally:
        rclpy.try_shutdown(context=ctx)
    wall = time.monotonic() - wall0

    q = np.array(trace.q)
    margin = float(np.min(np.minimum(q - limits.lower, limits.upper - q)))
    px, py, predicted = predicted_path(script)
    error = math.hypot(final.x - predicted.x, final.y - predicted.y)
    travelled = float(np.sum(np.hypot(np.diff(trace.x), np.diff(trace.y))))
    summary = {
        "path": path,
        "completed": bool(trace.t and trace.t[-1] >= end_time - 0.05),
        "stopped_safely": stopped,
        "reason": "script finished; command timeouts stopped arms and base" if stopped
                  else "robot still moving after the commands stopped",
        "sim_time_s": round(trace.t[-1], 3) if trace.t else 0.0,
        "wall_time_s": round(wall, 3),
        "real_time_factor": round(trace.t[-1] / wall, 3) if trace.t else 0.0,
        "final_pose": {"x": final.x, "y": final.y, "theta": final.theta},
        "predicted_pose": {"x": predicted.x, "y": predicted.y, "theta": predicted.theta},
        "pose_error_m": error,
        "pose_error_ratio": error / travelled if travelled else 0.0,
        "distance_m": travelled,
        "joint_limit_margin_min_rad": margin,
        "camera_frames": bool(frames),
        "commands": counts,
        "phases": [{"name": p[0], "start_s": p[1], "end_s": p[2]} for p in script],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    _plot(out / "bringup.png", trace, (px, py), limits, script)
    if frames:
        rgb = ros_io.image_from_msg(frames[-1])
        cv2.imwrite(str(out / "camera.png"), cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR))
    print(f"{path}: {'completed' if summary['completed'] else 'NOT completed'}, "
          f"{'stopped safely' if stopped else 'NOT stopped'}; pose error {error * 1e3:.1f} mm over "
          f"{travelled:.2f} m; sim {summary['sim_time_s']} s in {summary['wall_time_s']} s wall; results in {out}")
    return summary


def _plot(file: Path, trace: Trace, predicted, limits, script) -> None:
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(12, 5))
    ax0.plot(predicted[0], predicted[1], "k--", lw=1, label="unicycle model (eq. 2)")
    ax0.plot(trace.x, trace.y, "C0", lw=2, alpha=0.7, label="fake BOW /odom")
    ax0.set_aspect("equal")
    ax0.set_xlabel("x [m]")
    ax0.set_ylabel("y [m]")
    ax0.set_title("base path (top down)")
    ax0.legend()
    q = np.array(trace.q)
    t = np.array(trace.t)
    for n in ARM_JOINTS_WAVED:
        i = ARM_JOINTS.index(n)
        (line,) = ax1.plot(t, q[:, i], label=n)
        ax1.axhline(limits.upper[i], color=line.get_color(), ls=":", lw=0.8)
        ax1.axhline(limits.lower[i], color=line.get_color(), ls=":", lw=0.8)
    for name, t0, _, _, _, _ in script:
        ax1.axvline(t0, color="grey", lw=0.5)
        ax1.text(t0, ax1.get_ylim()[1], f" {name}", va="top", fontsize=8)
    ax1.set_xlabel("sim time [s]")
    ax1.set_ylabel("joint position [rad] (dotted: limits)")
    ax1.set_title("arm joints")
    ax1.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(file, dpi=100)
    plt.close(fig)
