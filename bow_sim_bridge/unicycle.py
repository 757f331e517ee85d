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
    th = pose.theta
    dth = omega * dt
    if abs(dth) < 1e-9:
        # second-order series of the arc; exact to ~1e-18 relative for |dth| < 1e-9
        c = 1.0 - dth * dth / 6.0
        s = 0.5 * dth
    else:
        c = math.sin(dth) / dth
        s = (1.0 - math.cos(dth)) / dth
    dist = v * dt
    x = pose.x + dist * (c * math.cos(th) - s * math.sin(th))
    y = pose.y + dist * (c * math.sin(th) + s * math.cos(th))
    return Pose2D(x, y, math.atan2(math.sin(th + dth), math.cos(th + dth)))
