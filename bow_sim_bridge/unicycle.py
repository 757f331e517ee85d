"""The unicycle model of the wheelchair base (eq. 2), integrated exactly.

    x' = v cos(theta),  y' = v sin(theta),  theta' = omega

For (v, omega) held constant over a step the solution is closed form (an arc of radius v/omega), so
the fake BOW has no integration error and no lateral slip.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Pose2D:
    """Planar base pose in ``odom``: x, y [m], theta [rad] (heading of base_link's x axis)."""

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0


def integrate(pose: Pose2D, v: float, omega: float, dt: float) -> Pose2D:
    """The pose after ``dt`` [s] at constant linear ``v`` [m/s] and angular ``omega`` [rad/s]."""
    return integrate_planar(pose, v, 0.0, omega, dt)


def integrate_planar(pose: Pose2D, vx: float, vy: float, omega: float, dt: float) -> Pose2D:
    """The pose after ``dt`` [s] at a constant body twist: forward ``vx``, leftward ``vy`` [m/s] and
    ``omega`` [rad/s] (a holonomic body such as a walking person; ``vy = 0`` is the unicycle)."""
    th = pose.theta
    dth = omega * dt
    if abs(dth) < 1e-9:
        # second-order series of the arc; exact to ~1e-18 relative for |dth| < 1e-9
        c = 1.0 - dth * dth / 6.0
        s = 0.5 * dth
    else:
        c = math.sin(dth) / dth
        s = (1.0 - math.cos(dth)) / dth
    # displacement in the start frame: integral of R(omega t) (vx, vy) over dt
    dx = (c * vx - s * vy) * dt
    dy = (s * vx + c * vy) * dt
    x = pose.x + dx * math.cos(th) - dy * math.sin(th)
    y = pose.y + dx * math.sin(th) + dy * math.cos(th)
    return Pose2D(x, y, math.atan2(math.sin(th + dth), math.cos(th + dth)))
