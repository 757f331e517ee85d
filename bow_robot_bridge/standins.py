"""Stand-ins of the lab's Robot Raconteur hosts, for rehearsing the bridge without the robot.

Each serves the lab's service definition (:mod:`~bow_robot_bridge.robdef`) under the lab's node and service
names, on loopback:

- :class:`ArmsStandIn` (``BaxterJointServer``/``Baxter``): kinematic arms that integrate the commanded
  velocities at 100 Hz within the URDF's joint limits. Like the lab's host it keeps the last command in force
  until another arrives, and entering velocity mode zeroes it.
- :class:`PeripheralsStandIn` (``BaxterPeripheralServer``/``BaxterPeripherals``): the head, turning to its pan
  target at 1 rad/s.
- :class:`KinectStandIn` (``sensors.kinect2``/``Kinect``, :mod:`~bow_robot_bridge.kinect_standin`): colour and
  depth frames as a Kinect v2 takes them.

    python -m bow_robot_bridge.standins arms --port 1111

serves one host until stdin closes or says ``quit``; ``down`` closes the service (its clients lose it, as when
the host dies; the arms stop, as Baxter does when its commands stop) and ``up`` serves it again on the same
port (a process killed and restarted cannot take its port back for a minute: Robot Raconteur's server does not
reuse an address in TCP's TIME_WAIT). The first line on stdout is ``ready <port>``.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import RobotRaconteur as RR

from bow_cloth_control.resources import urdf_path
from bow_robot_bridge import robdef
from bow_robot_bridge.kinect_standin import KinectStandIn, RecordedScene
from bow_robot_bridge.registration import KinectCalibration, nominal_calibration
from bow_robot_bridge.urdf_limits import joint_limits

RRN = RR.RobotRaconteurNode.s
HOST_RATE = 100.0  # [Hz] the lab's host re-sends the last command and reads the joints at this rate
HEAD_SPEED = 1.0  # [rad/s] the URDF's head_pan velocity limit


class ArmsStandIn:
    """``BaxterJoint_Interface.Baxter``: 14 joints (left s0..w2, right s0..w2) [rad], commanded per arm."""

    def __init__(self, q0=None, urdf_file=None):
        self.limits = joint_limits(urdf_file or urdf_path())
        n = 14
        self._lower, self._upper = self.limits.lower[:n], self.limits.upper[:n]
        self._vmax = self.limits.velocity[:n]
        self._q = np.clip(np.zeros(n) if q0 is None else np.array(q0, dtype=float), self._lower, self._upper)
        self._qd = np.zeros(n)
        self._command = np.zeros(n)  # velocities in velocity mode, positions in position mode
        self._mode = robdef.POSITION_MODE
        self._position_speed = 0.3  # share of the velocity limit in position mode (the SDK's default)
        self._command[:] = self._q
        self._lock = threading.Lock()
        self.commands = 0  # setJointCommand calls taken
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="arms_standin", daemon=True)
        self._thread.start()

    # --- the service's members ---
    @property
    def joint_positions(self):
        with self._lock:
            return self._q.copy()

    @property
    def joint_velocities(self):
        with self._lock:
            return self._qd.copy()

    @property
    def joint_torques(self):
        return np.zeros(14)

    def setControlMode(self, mode):
        with self._lock:
            self._mode = int(mode)
            self._command[:] = 0.0 if self._mode == robdef.VELOCITY_MODE else self._q

    def setJointCommand(self, limb, command):
        command = np.asarray(command, dtype=float)
        side = {"left": slice(0, 7), "right": slice(7, 14)}.get(str(limb).lower())
        if side is None or command.shape != (7,):
            raise ValueError(f"setJointCommand: limb left or right and 7 values (got {limb!r}, {command.size})")
        with self._lock:
            self._command[side] = command
            self.commands += 1

    def setPositionModeSpeed(self, speed):
        with self._lock:
            self._position_speed = float(np.clip(speed, 0.0, 1.0))

    # --- the host's loop ---
    def _run(self) -> None:
        dt = 1.0 / HOST_RATE
        while not self._stop.wait(dt):
            with self._lock:
                if self._mode == robdef.VELOCITY_MODE:
                    qd = np.clip(self._command, -self._vmax, self._vmax)
                else:
                    qd = np.clip((self._command - self._q) / dt, -1, 1) * self._vmax * self._position_speed
                q = np.clip(self._q + qd * dt, self._lower, self._upper)
                self._qd = (q - self._q) / dt  # zero against a limit
                self._q = q

    def host_down(self) -> None:
        """The host died: nothing re-sends the command, and Baxter's own command timeout stops the arms."""
        with self._lock:
            self._mode, self._command[:] = robdef.POSITION_MODE, self._q

    def close(self) -> None:
        self._stop.set()


class PeripheralsStandIn:
    """``BaxterPeripheral_interface.BaxterPeripherals``: the head pan [rad], turning at ``HEAD_SPEED``."""

    def __init__(self, pan0: float = 0.0, urdf_file=None):
        limits = joint_limits(urdf_file or urdf_path(), ("head_pan",))
        self._lo, self._hi = float(limits.lower[0]), float(limits.upper[0])
        self._pan, self._target, self._t = float(pan0), float(pan0), time.monotonic()
        self._lock = threading.Lock()

    def _advance(self) -> None:
        now = time.monotonic()
        step = HEAD_SPEED * (now - self._t)
        self._pan += float(np.clip(self._target - self._pan, -step, step))
        self._t = now

    def panHead(self, angle):
        with self._lock:
            self._advance()
            self._target = float(np.clip(angle, self._lo, self._hi))

    def getHeadPanAngle(self):
        with self._lock:
            self._advance()
            return self._pan

    def host_down(self) -> None:
        pass

    def close(self) -> None:
        pass


# kind -> (node name, service name, definition, type): the lab's names
HOSTS = {
    "arms": ("BaxterJointServer", "Baxter", robdef.BAXTER_JOINT, robdef.BAXTER_JOINT_TYPE),
    "peripherals": ("BaxterPeripheralServer", "BaxterPeripherals", robdef.BAXTER_PERIPHERALS,
                    robdef.BAXTER_PERIPHERALS_TYPE),
    "kinect": ("sensors.kinect2", "Kinect", robdef.KINECT2, robdef.KINECT2_TYPE),
}


def url(kind: str, port: int, host: str = "localhost") -> str:
    """The URL a client reaches stand-in ``kind`` at, in the form the lab's clients use."""
    node, service, _, _ = HOSTS[kind]
    return f"tcp://{host}:{port}/{node}/{service}"


class StandInProcess:
    """One stand-in host started as ``python -m bow_robot_bridge.standins KIND --port 0 ARGS`` (a free port, read
    from its first line); ``url`` is where a bridge reaches it. ``log``: its stderr; ``nice``: its priority."""

    def __init__(self, kind: str, args=(), env: dict | None = None, log: Path | None = None, nice: int = 0):
        self.kind = kind
        self._log = open(log, "w") if log is not None else None
        self.proc = subprocess.Popen([sys.executable, "-m", "bow_robot_bridge.standins", kind, "--port", "0",
                                      *map(str, args)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=self._log, text=True, env=env,
                                     preexec_fn=(lambda: os.nice(nice)) if nice else None)
        line = self.proc.stdout.readline().split()
        if line[:1] != ["ready"]:
            self.proc.kill()
            raise RuntimeError(f"the {kind} stand-in did not start: {line}" + (f" (see {log})" if log else ""))
        self.port = int(line[1])
        self.url = url(kind, self.port)

    def say(self, word: str) -> None:
        """``down`` (the host dies, its clients lose it) or ``up`` (served again on the same port)."""
        self.proc.stdin.write(word + "\n")
        self.proc.stdin.flush()
        answer = self.proc.stdout.readline().strip()
        if answer != f"{word} done":
            raise RuntimeError(f"the {self.kind} stand-in answered {answer!r} to {word!r}")

    def kill(self) -> None:
        """SIGKILL, as a host crashes."""
        self.proc.kill()
        self.proc.wait()

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.proc.stdin.write("quit\n")
                self.proc.stdin.flush()
                self.proc.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired):
                self.kill()
        if self._log is not None:
            self._log.close()


def make(kind: str, args: argparse.Namespace):
    if kind == "arms":
        return ArmsStandIn(q0=args.q0)
    if kind == "peripherals":
        return PeripheralsStandIn()
    if args.scene:
        return KinectStandIn(RecordedScene(args.scene, KinectCalibration.load(args.scene_calibration)))
    return KinectStandIn()


def server_node(name: str, port: int):
    """A Robot Raconteur node named ``name`` serving TCP on loopback ``port``, and nothing else: no local
    transport (which registers the name machine-wide: two stand-ins of one kind, e.g. in parallel tests, would
    clash) and no announcements on the network."""
    flags = (RR.RobotRaconteurNodeSetupFlags_ENABLE_TCP_TRANSPORT
             | RR.RobotRaconteurNodeSetupFlags_TCP_TRANSPORT_START_SERVER
             | RR.RobotRaconteurNodeSetupFlags_TCP_TRANSPORT_LISTEN_LOCALHOST)
    return RR.RobotRaconteurNodeSetup(name, port, flags)


def serve(kind: str, args: argparse.Namespace) -> int:
    node, service, definition, type_name = HOSTS[kind]
    obj = make(kind, args)
    with server_node(node, args.port) as setup:
        RRN.RegisterServiceType(definition)
        RRN.RegisterService(service, type_name, obj)
        print(f"ready {setup.tcp_transport.GetListenPort()}", flush=True)
        for line in sys.stdin:
            word = line.strip()
            if word == "quit":
                break
            if word == "down":  # the robot stays where it is; a new host starts in position mode
                RRN.CloseService(service)
                obj.host_down()
            elif word == "up":
                RRN.RegisterService(service, type_name, obj)
            print(f"{word} done", flush=True)
        obj.close()
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bow_robot_bridge.standins", description=__doc__.split("\n\n")[0])
    ap.add_argument("kind", choices=sorted(HOSTS))
    ap.add_argument("--port", type=int, default=0, help="TCP port (0: any free one, said on the first line)")
    ap.add_argument("--q0", type=float, nargs=14, default=None, help="arms: start joint positions [rad]")
    ap.add_argument("--calibration", default="", help="kinect: write its calibration (iai_kinect2 files) here")
    ap.add_argument("--scene", default="", help="kinect: serve this scene file (kinect_scene.npz) instead of the "
                    "plane; its calibration is --scene-calibration's")
    ap.add_argument("--scene-calibration", default="", help="kinect: the folder of the scene's calibration")
    args = ap.parse_args(argv)
    if args.scene and not args.scene_calibration:
        ap.error("--scene needs --scene-calibration")
    if args.kind == "kinect" and args.calibration and not args.scene:
        nominal_calibration().save(args.calibration)
    return serve(args.kind, args)


if __name__ == "__main__":
    sys.exit(main())
