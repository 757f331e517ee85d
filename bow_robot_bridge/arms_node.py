"""Baxter's arms and head on the physical BOW, through the lab's Robot Raconteur hosts, as the fake BOW speaks them.

Publishes ``/joint_states`` (the 14 arm joints and ``head_pan``, wall-clock stamps) at ``rate`` from the
``Baxter`` service's ``joint_positions``/``joint_velocities`` and the peripherals' ``getHeadPanAngle``; takes
``/arm_velocity_controller/commands`` and sends them with ``setJointCommand`` per arm every tick, in velocity mode;
takes ``/head_position_controller/commands`` to ``panHead``; latches ``/robot_description`` (the URDF it holds the
commands to). The lab's host re-sends the last command it got, so
this node sends zero itself: when no valid command is newer than ``command_timeout``, after a rejected command,
while the state is stale or a service is out of reach, and at shut-down (then it returns the arms to position
mode, holding where they are).

All Robot Raconteur calls run on one thread of the node's own (a call takes ~1.3 ms on loopback, a hung host up to
``request_timeout``): the executor only queues commands and publishes diagnostics.

    ros2 run bow_robot_bridge arms --ros-args --params-file config/baxter_arms.yaml
"""
from __future__ import annotations

import math
import sys
import threading
import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, String

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.node_main import run
from bow_cloth_control.node_params import Param, ParameterError, declare_all, guard_updates, params_dataclass
from bow_cloth_control.resources import urdf_path
from bow_robot_bridge import robdef
from bow_robot_bridge.command_gate import CommandGate, RejectedCommand
from bow_robot_bridge.service_link import ServiceLink, ensure_client_node, link_backoff, link_params
from bow_robot_bridge.urdf_limits import joint_limits
from bow_robot_bridge.wall_clock import require_wall_clock, wall_clock_kwargs

SCHEMA = [
    Param("baxter_url", "tcp://localhost:1111/BaxterJointServer/Baxter",
          "URL of the lab's Baxter joint host (BaxterJoint_Interface.Baxter)"),
    Param("peripherals_url", "tcp://localhost:2222/BaxterPeripheralServer/BaxterPeripherals",
          "URL of the lab's peripherals host (BaxterPeripheral_interface.BaxterPeripherals: the head)"),
    Param("rate", 100.0, "rate of /joint_states and of the arm commands sent (the host's own loop is 100 Hz)", "Hz",
          1.0, 500.0),
    Param("command_timeout", 0.2, "the arms get zero when no valid command is newer than this", "s", 0.01, 5.0),
    Param("state_max_age", 0.1, "a joint state that took longer than this to read is not published (stale)", "s",
          0.005, 1.0),
    *link_params(0.5),
    Param("velocity_limit_scale", 1.0, "commands above this share of the URDF's joint velocity limits are rejected "
          "(lower it for the first runs)", "", 0.01, 1.0),
    Param("urdf_path", "", "URDF with the joint limits; empty: the shipped config/bow.urdf"),
    Param("diagnostics_period", 1.0, "period of /diagnostics", "s", 0.05, 60.0),
]
ArmsBridgeParams = params_dataclass("ArmsBridgeParams", SCHEMA)
HEAD_READ_EVERY = 5  # ticks: the head pan is read at 20 Hz of the 100, so it is at most 50 ms old


class ArmsBridge(Node):
    """The node; its I/O thread starts with it and stops in :meth:`destroy_node`."""

    link_class = ServiceLink  # how it reaches a host (the tests put hosts that misbehave behind it)

    def __init__(self, *, context=None, node_name: str = "baxter_arms", **kwargs):
        super().__init__(node_name, context=context, **wall_clock_kwargs(kwargs))
        p = self.params = ArmsBridgeParams(**declare_all(self, SCHEMA))
        guard_updates(self, SCHEMA)
        require_wall_clock(self)
        backoff = link_backoff(p)
        if 2.0 / p.rate > p.command_timeout:  # a tick must come twice within the timeout, or stale commands linger
            raise ParameterError(f"parameter 'rate' = {p.rate:g} Hz: at least 2 / command_timeout "
                                 f"({2.0 / p.command_timeout:g} Hz)")
        if HEAD_READ_EVERY / p.rate >= p.state_max_age:  # the head's pan alone would make every state stale
            raise ParameterError(f"parameter 'rate' = {p.rate:g} Hz: the head is read every {HEAD_READ_EVERY} ticks, "
                                 f"so at least {HEAD_READ_EVERY / p.state_max_age:g} Hz for state_max_age "
                                 f"{p.state_max_age:g} s")
        self.urdf_file = str(p.urdf_path or urdf_path())
        try:
            self.limits = joint_limits(self.urdf_file)
        except (OSError, ValueError) as err:
            raise ParameterError(f"parameter 'urdf_path': {err}") from None
        self.gate = CommandGate(self.limits.velocity[:bow.N_ARM_JOINTS] * p.velocity_limit_scale, p.command_timeout)
        ensure_client_node(p.request_timeout)
        log = self.get_logger()
        self.baxter = self.link_class(p.baxter_url, (robdef.BAXTER_JOINT,), "Baxter joint", log.warning, backoff,
                                  on_connect=self._on_baxter_connect)
        self.peripherals = self.link_class(p.peripherals_url, (robdef.BAXTER_PERIPHERALS,), "Baxter peripherals",
                                       log.warning, backoff, on_connect=self._on_peripherals_connect)
        self._lock = threading.Lock()
        self._head_target: float | None = None  # the newest accepted pan target
        self._head_sent = (None, 0)  # (target, connection number) last sent
        self.counts = {"state_published": 0, "stale_states": 0, "bad_states": 0, "head_accepted": 0,
                       "head_rejected": 0, "late_ticks": 0}
        self._fresh = False  # the last tick read a fresh state
        self._ticks = 0
        self._pan: float | None = None  # the head's last read pan [rad], and when [s, wall clock]
        self._pan_time = 0.0
        self._worst_lateness = 0.0  # [s] of a tick, since the last diagnostics
        self._tick_time = 0.0  # [s] EMA of a tick's work
        self.pub_joints = self.create_publisher(ros_io.msg_class(bow.JOINT_STATES), bow.JOINT_STATES.relative,
                                                ros_io.qos(bow.JOINT_STATES))
        self.pub_diag = self.create_publisher(ros_io.msg_class(bow.DIAGNOSTICS), bow.DIAGNOSTICS.relative,
                                              ros_io.qos(bow.DIAGNOSTICS))
        # the robot's model, latched, as the fake BOW says it: the controllers build their kinematics from it
        self.pub_description = self.create_publisher(String, bow.ROBOT_DESCRIPTION.relative,
                                                     ros_io.qos(bow.ROBOT_DESCRIPTION))
        self.pub_description.publish(String(data=Path(self.urdf_file).read_text(encoding="utf-8")))
        self.create_subscription(Float64MultiArray, bow.ARM_VELOCITY_COMMAND.relative, self._on_arm_command,
                                 ros_io.driver_qos(bow.ARM_VELOCITY_COMMAND))
        self.create_subscription(Float64MultiArray, bow.HEAD_PAN_COMMAND.relative, self._on_head_command,
                                 ros_io.driver_qos(bow.HEAD_PAN_COMMAND))
        self.create_timer(p.diagnostics_period, self._publish_diagnostics)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="baxter_arms_io", daemon=True)
        self._thread.start()
        log.info(f"arms bridge: {p.baxter_url} and {p.peripherals_url} at {p.rate:g} Hz, command timeout "
                 f"{p.command_timeout:g} s, velocity limits x{p.velocity_limit_scale:g}")

    # --- commands (executor thread) ---------------------------------------------------------------
    def _on_arm_command(self, msg: Float64MultiArray) -> None:
        try:
            self.gate.put(msg.data, time.monotonic())
        except RejectedCommand as err:
            self.get_logger().warning(f"rejected arm command: {err} (order: {', '.join(bow.ARM_JOINTS)}); "
                                      "the arms get zero", throttle_duration_sec=1.0)

    def _on_head_command(self, msg: Float64MultiArray) -> None:
        lo, hi = self.limits.lower[-1], self.limits.upper[-1]
        values = list(msg.data)
        ok = len(values) == 1 and math.isfinite(values[0]) and lo <= values[0] <= hi
        with self._lock:
            self.counts["head_accepted" if ok else "head_rejected"] += 1
            if ok:
                self._head_target = float(values[0])
        if not ok:
            self.get_logger().warning(f"rejected head command {values}: one pan target within [{lo}, {hi}] rad",
                                      throttle_duration_sec=1.0)

    # --- the I/O thread ---------------------------------------------------------------------------
    def _on_baxter_connect(self, client) -> None:
        """Velocity mode (which zeroes the host's command); nothing is sent until the state is fresh."""
        self.gate.disarm()
        self._fresh = False
        client.setControlMode(robdef.VELOCITY_MODE)

    def _on_peripherals_connect(self, _client) -> None:
        self._pan = None  # read afresh from the new connection

    def _loop(self) -> None:
        period = 1.0 / self.params.rate
        next_tick = time.monotonic()
        while not self._stop.is_set():
            start = time.monotonic()
            lateness = start - next_tick
            if lateness > period:
                with self._lock:
                    self.counts["late_ticks"] += 1
            self._worst_lateness = max(self._worst_lateness, lateness)
            try:
                self._tick()
            except Exception as err:  # noqa: BLE001 - the loop must go on sending zero, whatever one tick met
                self.gate.disarm()
                self._send_arms(np.zeros(bow.N_ARM_JOINTS))  # this tick's command, which may not have gone out
                self.get_logger().error(f"arms bridge tick failed: {type(err).__name__}: {err}",
                                        throttle_duration_sec=1.0)
            self._tick_time = 0.9 * self._tick_time + 0.1 * (time.monotonic() - start)
            next_tick += period
            if next_tick < time.monotonic() - period:  # fell far behind (a hung host): start afresh
                next_tick = time.monotonic()
            self._stop.wait(max(0.0, next_tick - time.monotonic()))

    def _tick(self) -> None:
        self._ticks += 1
        fresh = self._read_state()
        if fresh and not self._fresh:
            self.gate.arm(time.monotonic())
        elif not fresh:
            self.gate.disarm()
        self._fresh = fresh
        u = self.gate.command(time.monotonic())
        self._send_arms(u)
        self._send_head()
        if not self.peripherals.connected:  # reconnecting last: however long it takes, the arms have had their zero
            self.peripherals.client()

    def _read_state(self) -> bool:
        """Read and publish the joint state; True if it was fresh and valid."""
        arms, head = self.baxter.client(), self.peripherals.current
        if arms is None or head is None:
            return False
        t0 = time.time()
        try:
            q = np.asarray(arms.joint_positions, dtype=float)
            qd = np.asarray(arms.joint_velocities, dtype=float)
        except Exception as err:  # noqa: BLE001 - RR raises its own types
            self._lose_arms(arms, err)
            return False
        pan, pan_age = self._head_pan(head, t0)
        if pan is None:
            return False
        t1 = time.time()
        if t1 - t0 + pan_age > self.params.state_max_age:
            with self._lock:
                self.counts["stale_states"] += 1
            return False
        if q.shape != (bow.N_ARM_JOINTS,) or qd.shape != (bow.N_ARM_JOINTS,) or not (
                np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and math.isfinite(pan)):
            with self._lock:
                self.counts["bad_states"] += 1
            self.get_logger().error(f"the Baxter host sent {q.size} positions and {qd.size} velocities (or NaN); "
                                    "not published, the arms get zero", throttle_duration_sec=2.0)
            return False
        # stamped mid-read of the arms (the pan was read within 50 ms, and its age counts against state_max_age)
        stamp = ros_io.time_msg(0.5 * (t0 + t1))
        # the head's velocity is not served: 0 (the controllers use only its position)
        self.pub_joints.publish(ros_io.joint_state_msg(bow.JOINT_STATE_NAMES, np.append(q, pan),
                                                       np.append(qd, 0.0), stamp))
        with self._lock:
            self.counts["state_published"] += 1
        return True

    def _head_pan(self, head, now: float) -> tuple[float | None, float]:
        """(pan [rad], its age [s]): read every ``HEAD_READ_EVERY``-th tick (the head turns at <= 1 rad/s; one call
        fewer per tick is ~1/5 of this node's CPU); None if the host failed."""
        if self._pan is None or self._ticks % HEAD_READ_EVERY == 0:
            try:
                self._pan, self._pan_time = float(head.getHeadPanAngle()), time.time()
            except Exception as err:  # noqa: BLE001
                self.peripherals.lost(err)
                self._pan = None
                return None, 0.0
        return self._pan, max(0.0, now - self._pan_time)

    def _send_arms(self, u: np.ndarray) -> None:
        arms = self.baxter.client()
        if arms is None:
            return
        try:
            arms.setJointCommand("left", u[:7])
            arms.setJointCommand("right", u[7:])
        except Exception as err:  # noqa: BLE001
            self._lose_arms(arms, err)

    def _lose_arms(self, arms, err: Exception) -> None:
        """A call to the arms' host failed: one last zero through the same connection (the host keeps the last
        command it got, and a call that timed out may be the only one lost), then the link is remade."""
        for limb in ("left", "right"):
            try:
                arms.setJointCommand(limb, np.zeros(7))
            except Exception:  # noqa: BLE001 - the host is gone; nothing more can be sent to it
                break
        self.baxter.lost(err)

    def _send_head(self) -> None:
        """The newest pan target, once per target and connection (the host holds it)."""
        with self._lock:
            target = self._head_target
        sent = (target, self.peripherals.connects)
        if target is None or sent == self._head_sent:
            return
        head = self.peripherals.current
        if head is None:
            return
        try:
            head.panHead(target)
            self._head_sent = (target, self.peripherals.connects)
        except Exception as err:  # noqa: BLE001
            self.peripherals.lost(err)

    # --- shut-down ----------------------------------------------------------------------------------
    def destroy_node(self) -> None:
        """Stop the I/O thread; then zero the arms and return them to position mode, holding where they are."""
        self._stop.set()
        self._thread.join(timeout=2.0 + self.params.request_timeout * 8)
        arms = self.baxter.current
        if self._thread.is_alive():  # stuck in a call: its next command could land after the mode switch
            self.get_logger().error("the arms bridge's I/O thread did not stop: the arms are left in velocity mode "
                                    "(the host's last command may still be in force: stop it, or press the e-stop)")
        elif arms is not None:
            try:
                arms.setJointCommand("left", np.zeros(7))
                arms.setJointCommand("right", np.zeros(7))
                q = np.asarray(arms.joint_positions, dtype=float)
                arms.setControlMode(robdef.POSITION_MODE)
                if q.shape == (bow.N_ARM_JOINTS,) and np.all(np.isfinite(q)):  # hold, not a stale target
                    arms.setJointCommand("left", q[:7])
                    arms.setJointCommand("right", q[7:])
                self.get_logger().info("arms zeroed and back in position mode")
            except Exception as err:  # noqa: BLE001
                self.get_logger().error(f"could not zero the arms at shut-down: {err}")
        self.baxter.close()
        self.peripherals.close()
        super().destroy_node()

    # --- diagnostics --------------------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        down = [link for link in (self.baxter, self.peripherals) if not link.connected]
        with self._lock:
            counts = dict(self.counts)
        g = self.gate
        if down:
            level, message = DiagnosticStatus.ERROR, "; ".join(link.error for link in down)
        elif not self._fresh:
            level, message = DiagnosticStatus.WARN, "joint state stale: the arms get zero"
        else:
            level, message = DiagnosticStatus.OK, "connected"
        values = dict(counts, baxter_url=self.baxter.url, peripherals_url=self.peripherals.url,
                      baxter="connected" if self.baxter.connected else self.baxter.error,
                      peripherals="connected" if self.peripherals.connected else self.peripherals.error,
                      connects=self.baxter.connects + self.peripherals.connects,
                      connect_failures=self.baxter.failures + self.peripherals.failures,
                      arm_accepted=g.accepted, arm_rejected=g.rejected, arm_timeouts=g.timeouts,
                      last_rejection=g.last_rejection, tick_us=f"{self._tick_time * 1e6:.0f}",
                      worst_lateness_ms=f"{self._worst_lateness * 1e3:.1f}")
        self._worst_lateness = 0.0
        self.pub_diag.publish(ros_io.status_msg(f"{self.get_name()}: arms bridge", "baxter", level, message, values,
                                                self.get_clock().now().to_msg()))


def main(args=None) -> int:
    """``ros2 run bow_robot_bridge arms`` / ``bow-robot-arms``."""
    return run(ArmsBridge, "arms", args)


if __name__ == "__main__":
    sys.exit(main())
