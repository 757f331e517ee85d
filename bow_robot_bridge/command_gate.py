"""What the arms bridge sends the lab's host, tick by tick: the controller's command while it is fresh, valid and
the robot's state is trustworthy, zero otherwise.

The host re-sends the last command it got at 100 Hz, so silence from the bridge keeps the arms moving: the gate
never returns "nothing", it returns zero. Pure logic, no ROS and no Robot Raconteur: the node feeds it arrivals
and asks it once per tick.
"""
from __future__ import annotations

import math
import threading

import numpy as np


class RejectedCommand(ValueError):
    """A command the bridge will not forward; the message says why."""


class CommandGate:
    """Holds the newest accepted arm command (14 velocities [rad/s], ``ARM_JOINTS`` order).

    ``velocity_limit`` (14,) [rad/s]: a command with any |u_i| above it is rejected (the URDF's limits, scaled for
    first runs). ``timeout`` [s]: a command older than this is replaced by zero. A rejected command also zeroes
    the output at once (the previous command is not kept in force). ``arm()`` is called when the state has become
    fresh after an outage; commands that arrived before it are not sent (they were computed from stale state)."""

    def __init__(self, velocity_limit: np.ndarray, timeout: float):
        self.velocity_limit = np.asarray(velocity_limit, dtype=float)
        self.timeout = float(timeout)
        self._lock = threading.Lock()
        self._u = np.zeros(self.velocity_limit.shape)
        self._t = -math.inf  # arrival [s, monotonic] of the command in force
        self._armed_at = math.inf  # commands before this are not sent
        self.accepted = self.rejected = self.timeouts = 0
        self.last_rejection = ""
        self._was_fresh = False

    def put(self, data, now: float) -> None:
        """A command's values, arrived at ``now`` [s]; raises :class:`RejectedCommand` (counted)."""
        try:
            u = _check(data, self.velocity_limit)
        except RejectedCommand as err:
            with self._lock:
                self.rejected += 1
                self.last_rejection = str(err)
                self._t = -math.inf  # zero from now on, until a good command
            raise
        with self._lock:
            self._u, self._t = u, now
            self.accepted += 1

    def arm(self, now: float) -> None:
        """The robot's state is fresh (again) from ``now``: commands arriving from now on may be sent."""
        with self._lock:
            self._armed_at = now

    def disarm(self) -> None:
        """The state is not trustworthy: send zero until :meth:`arm`."""
        with self._lock:
            self._armed_at = math.inf

    def command(self, now: float) -> np.ndarray:
        """The 14 velocities to send at ``now``: zero unless a valid command arrived within ``timeout`` and after
        the gate was armed."""
        with self._lock:
            fresh = self._t >= self._armed_at and now - self._t <= self.timeout
            if self._was_fresh and not fresh and now - self._t > self.timeout:
                self.timeouts += 1
            self._was_fresh = fresh
            return self._u.copy() if fresh else np.zeros_like(self._u)


def _check(data, limit: np.ndarray) -> np.ndarray:
    u = np.asarray(data, dtype=float)
    if u.shape != limit.shape:
        raise RejectedCommand(f"expected {limit.size} values, got {u.size}")
    if not np.all(np.isfinite(u)):
        raise RejectedCommand("command holds NaN or inf")
    over = np.flatnonzero(np.abs(u) > limit)
    if over.size:
        i = int(over[0])
        raise RejectedCommand(f"joint {i} velocity {u[i]:.3f} rad/s above its limit {limit[i]:.3f} rad/s")
    return u
