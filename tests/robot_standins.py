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


def host_view(standin: StandInProcess, within: float = 10.0):
    """A client of the stand-in of our own: what the host has (positions, velocities in force). Tried again for
    ``within`` [s]: the process's connect timeout is the smallest a bridge asked for (the arms' 0.5 s), and a loaded
    machine can stall a connection longer than that."""
    ensure_client_node()
    register_service_types(robdef.BAXTER_JOINT, robdef.BAXTER_PERIPHERALS, robdef.KINECT2)
    deadline = time.monotonic() + within
    while True:
        try:
            return RRN.ConnectService(standin.url)
        except (RR.RequestTimeoutException, RR.ConnectionException):
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def wait_for(predicate, timeout: float, step: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step)
    return bool(predicate())


def velocities(client) -> np.ndarray:
    return np.asarray(client.joint_velocities, dtype=float)
