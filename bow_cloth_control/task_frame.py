"""The dual-hand task frame psi = (p, q, w) of eq. 1, one implementation for the person and the robot.

    y = p_rl / |p_rl|                     (from the right hand to the left, p_rl = p_left - p_right)
    x = (p_rl x z) / |p_rl x z|           (horizontal, pointing away from the holder: outwards)
    z' = x x y                            (= (p_rl x z) x p_rl normalised; up-ish)
    p = (p_left + p_right) / 2,  w = |p_left - p_right|

Quaternions are scalar-first (w, x, y, z), as in the paper and general-robotics-toolbox.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bow_cloth_control.quaternions import R2q, q2R

Z_UP = np.array([0.0, 0.0, 1.0])


class TaskFrameError(ValueError):
    """The hands do not define a frame (coincident, or one straight above the other)."""


@dataclass(frozen=True)
class TaskFrame:
    """psi_OX of eq. 1: position p (3,) [m], orientation quat_wxyz (4,), hand separation w [m]."""

    p: np.ndarray
    quat_wxyz: np.ndarray
    w: float

    @property
    def R(self) -> np.ndarray:
        """Rotation (3, 3): columns x (outwards), y (right to left hand), z."""
        return q2R(self.quat_wxyz)

    def hands(self) -> tuple[np.ndarray, np.ndarray]:
        """(p_left, p_right) (3,) each: p +- (w / 2) R y (the rigid translations of section III-A)."""
        y = self.R[:, 1]
        return self.p + 0.5 * self.w * y, self.p - 0.5 * self.w * y


def rotation_from_hands(p_left: np.ndarray, p_right: np.ndarray, min_horizontal: float = 1e-6) -> np.ndarray:
    """R_OX_t of eq. 1 (3, 3) from the two hand positions (arithmetic on Python floats: this runs every
    control tick, and numpy's per-call cost on 3-vectors is many times the arithmetic)."""
    (lx, ly, lz), (rx, ry, rz) = np.asarray(p_left, dtype=float).tolist(), np.asarray(p_right, dtype=float).tolist()
    px, py, pz = lx - rx, ly - ry, lz - rz  # p_rl
    w = math.sqrt(px * px + py * py + pz * pz)
    if not math.isfinite(w) or w < 1e-9:
        raise TaskFrameError(f"hands {p_left} and {p_right} coincide or are not finite")
    h = math.hypot(px, py)  # |p_rl x z|
    if h < min_horizontal * w:
        raise TaskFrameError("the line between the hands is vertical: eq. 1 has no outward axis")
    x0, x1 = py / h, -px / h  # x = p_rl x z / |p_rl x z| (x2 = 0)
    y0, y1, y2 = px / w, py / w, pz / w
    return np.array([[x0, y0, x1 * y2], [x1, y1, -x0 * y2], [0.0, y2, x0 * y1 - x1 * y0]])  # z = x cross y


def task_frame(p_left: np.ndarray, p_right: np.ndarray) -> TaskFrame:
    """psi of eq. 1 from the left and right hand (or gripper) positions (3,) [m]."""
    R = rotation_from_hands(p_left, p_right)
    p_left, p_right = np.asarray(p_left, dtype=float), np.asarray(p_right, dtype=float)
    d = (p_left - p_right).tolist()
    return TaskFrame((p_left + p_right) * 0.5, R2q(R), math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]))
