"""Unit quaternions, scalar-first (w, x, y, z) as in the paper and general-robotics-toolbox.

Small and fast: the control loop calls these every tick; the tests check them against ``rox``.
"""
from __future__ import annotations

import math

import numpy as np

from bow_cloth_control import compiled


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a (x) b, scalar-first (the same as ``rox.quatproduct(a) @ b``, 10x faster)."""
    a0, a1, a2, a3 = np.asarray(a, dtype=float).tolist()  # Python floats: faster than numpy scalars
    b0, b1, b2, b3 = np.asarray(b, dtype=float).tolist()
    return np.array([a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
                     a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1, a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0])


def quat_conj(q: np.ndarray) -> np.ndarray:
    return q * _CONJ


_CONJ = np.array([1.0, -1.0, -1.0, -1.0])


def q2R(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion (w, x, y, z) (the same as ``rox.q2R``, 5x faster)."""
    w, x, y, z = np.asarray(q, dtype=float).tolist()
    return np.array([[1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
                     [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
                     [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)]])


def quat_error_term(e: np.ndarray) -> np.ndarray:
    """e_q0 e_qv of a unit error quaternion: 0.5 sin(theta) times the axis, signed for the short way."""
    return e[0] * e[1:]


def quat_angle(a: np.ndarray, b: np.ndarray) -> float:
    """The angle [rad] of the rotation between two unit quaternions (short way; exact near zero)."""
    w, x, y, z = quat_multiply(a, quat_conj(b)).tolist()
    return 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))


def R2q(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (3, 3), scalar part >= 0 (Shepperd's method, as
    ``rox.R2q``): the compiled kernel the control tick uses, so there is one implementation."""
    return compiled.R2q(np.ascontiguousarray(R, dtype=float))
