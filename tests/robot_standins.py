"""The lab's hosts as stand-in processes (``python -m bow_robot_bridge.standins``), and a client to look at them
directly, as the host sees the robot: the ground truth the bridge's topics are checked against."""
from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import RobotRaconteur as RR

from bow_robot_bridge import robdef
from bow_robot_bridge.service_link import ensure_client_node, register_service_types
from bow_robot_bridge.standins import url

RRN = RR.RobotRaconteurNode.s


class StandIn:
    """One stand-in host in a process of its own; ``url`` is where the bridge reaches it."""

    def __init__(self, kind: str, *args: str):
        self.kind = kind
        self.proc = subprocess.Popen([sys.executable, "-m", "bow_robot_bridge.standins", kind, "--port", "0", *args],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline().split()
        if line[:1] != ["ready"]:
            self.proc.kill()
            raise RuntimeError(f"stand-in {kind} did not start: {line}")
        self.port = int(line[1])
        self.url = url(kind, self.port)

    def say(self, word: str) -> None:
        """``down`` (the host dies, its clients lose it) or ``up`` (served again on the same port)."""
        self.proc.stdin.write(word + "\n")
        self.proc.stdin.flush()
        assert self.proc.stdout.readline().strip() == f"{word} done"

    def kill(self) -> None:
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


def host_view(standin: StandIn):
    """A client of the stand-in of our own: what the host has (positions, velocities in force)."""
    ensure_client_node()
    register_service_types(robdef.BAXTER_JOINT, robdef.BAXTER_PERIPHERALS, robdef.KINECT2)
    return RRN.ConnectService(standin.url)


def wait_for(predicate, timeout: float, step: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step)
    return bool(predicate())


def velocities(client) -> np.ndarray:
    return np.asarray(client.joint_velocities, dtype=float)
