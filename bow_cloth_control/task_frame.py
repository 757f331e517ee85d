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

from bow_cloth_control import compiled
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


MIN_HORIZONTAL = 1e-6  # |p_rl x z| / |p_rl| below this: the hand line counts as vertical


def rotation_from_hands(p_left: np.ndarray, p_right: np.ndarray, min_horizontal: float = MIN_HORIZONTAL) -> np.ndarray:
    """R_OX_t of eq. 1 (3, 3) from the two hand positions (compiled: the robot's task law runs the same
    function every control tick, :func:`bow_cloth_control.compiled.task_command`)."""
    f = np.ascontiguousarray
    R, status = compiled.hand_frame(f(p_left, dtype=float), f(p_right, dtype=float), float(min_horizontal))
    if status == 1:
        raise TaskFrameError(f"hands {p_left} and {p_right} coincide or are not finite")
    if status == 2:
        raise TaskFrameError("the line between the hands is vertical: eq. 1 has no outward axis")
    return R


def task_frame(p_left: np.ndarray, p_right: np.ndarray) -> TaskFrame:
    """psi of eq. 1 from the left and right hand (or gripper) positions (3,) [m]."""
    R = rotation_from_hands(p_left, p_right)
    p_left, p_right = np.asarray(p_left, dtype=float), np.asarray(p_right, dtype=float)
    d = (p_left - p_right).tolist()
    return TaskFrame((p_left + p_right) * 0.5, R2q(R), math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]))


def load_kernels() -> None:
    """Build one frame now, so that a node's first message does not wait for numba to load the compiled
    kernels (~0.4 s and ~45 MB of resident memory, once per process)."""
    task_frame(np.array([1.0, 0.3, 1.0]), np.array([1.0, -0.3, 1.0]))
