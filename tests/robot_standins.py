"""The lab's hosts as stand-in processes (``python -m bow_robot_bridge.standins``), and a client to look at them
directly, as the host sees the robot: the ground truth the bridge's topics are checked against."""
from __future__ import annotations

import time

import numpy as np
import RobotRaconteur as RR

from bow_robot_bridge import robdef
from bow_robot_bridge.service_link import ensure_client_node, register_service_types
from bow_robot_bridge.standins import StandInProcess

RRN = RR.RobotRaconteurNode.s


def StandIn(kind: str, *args: str) -> StandInProcess:
    """One stand-in host in a process of its own (its stderr the test's)."""
    return StandInProcess(kind, args)


def host_view(standin: StandInProcess):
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
