"""Kinematics of the BOW from its URDF (the one the fake BOW loads), with general-robotics-toolbox.

Product-of-exponentials chains are read from ``config/bow.urdf`` with ``rox.urdf``; transforms are
(4, 4) homogeneous matrices named ``T_<to>_<from>``. :class:`ArmChain` holds a chain's arrays;
:class:`BowKinematics`, which the controller calls every tick, walks both arms compiled
(:func:`bow_cloth_control.compiled.bow_kinematics`); :mod:`bow_cloth_control.reference` walks them in numpy,
the readable reference the tests hold the compiled walk to.
"""
from __future__ import annotations

import math
import struct
from functools import lru_cache
from pathlib import Path

import general_robotics_toolbox as rox
import numpy as np
from general_robotics_toolbox import urdf as rox_urdf

from bow_cloth_control import compiled
from bow_cloth_control.interface import FRAME_BASE, FRAME_CAMERA_OPTICAL, HEAD_JOINT
from bow_cloth_control.resources import urdf_path


def homogeneous(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def planar_transform(x: float, y: float, theta: float) -> np.ndarray:
    """T_odom_base (4, 4) of a planar base pose."""
    c, s = math.cos(theta), math.sin(theta)
    return homogeneous(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), np.array([x, y, 0.0]))


@lru_cache(maxsize=8)
def _chain(urdf_file: str, root: str, tip: str):
    return rox_urdf.robot_from_xml_string(Path(urdf_file).read_text(), root, tip)


SKELETON_JOINTS = (1, 3, 5)  # s1, e1, w1: with the tip, the segments upper arm, forearm, wrist + gripper


def point_in_odom(p_base: np.ndarray, base: tuple) -> tuple[np.ndarray, np.ndarray]:
    """A point fixed to base_link, in odom, and its linear Jacobian (3, 16) with respect to u (base columns)."""
    x, y, theta = base
    c, s = math.cos(theta), math.sin(theta)
    px, py, pz = np.asarray(p_base, dtype=float).tolist()
    wx, wy = x + c * px - s * py, y + s * px + c * py
    J = np.zeros((3, 16))
    # eq. 2: v moves the point along the heading, omega turns it about base_link's vertical
    J[0, 14], J[1, 14], J[0, 15], J[1, 15] = c, s, -(wy - y), wx - x
    return np.array([wx, wy, pz]), J


class HeadCamera:
    """T_base_camera (optical frame in base_link) as a function of ``head_pan`` [rad]."""

    def __init__(self, urdf_file: str | None = None):
        self.robot = _chain(str(urdf_file or urdf_path()), FRAME_BASE, FRAME_CAMERA_OPTICAL)
        if list(self.robot.joint_names) != [HEAD_JOINT]:
            raise ValueError(f"base_link -> camera chain has joints {self.robot.joint_names}, expected [{HEAD_JOINT}]")
        self.axis_origin = np.asarray(self.robot.P, dtype=float)[:, 0]  # the pan axis' origin in base_link
        self.limits = (float(self.robot.joint_lower_limit[0]), float(self.robot.joint_upper_limit[0]))
        r = self.robot
        self._axis = np.asarray(r.H, dtype=float)[:, 0]
        self._arm = np.asarray(r.P, dtype=float)[:, 1] + (0.0 if r.p_tool is None else np.asarray(r.p_tool, float))

    def T_base_camera(self, head_pan: float) -> np.ndarray:
        T = rox.fwdkin(self.robot, np.array([head_pan]))
        return homogeneous(T.R, T.p)

    def origin(self, head_pan: float) -> np.ndarray:
        """The camera's origin in base_link (3,): ``T_base_camera(pan)[:3, 3]`` without rox's overhead."""
        (h0, h1, h2), (v0, v1, v2) = self._axis.tolist(), self._arm.tolist()
        c, s = math.cos(head_pan), math.sin(head_pan)  # Rodrigues: v c + (h x v) s + h (h . v)(1 - c)
        k = (h0 * v0 + h1 * v1 + h2 * v2) * (1.0 - c)
        o0, o1, o2 = self.axis_origin.tolist()
        return np.array([o0 + v0 * c + (h1 * v2 - h2 * v1) * s + h0 * k, o1 + v1 * c + (h2 * v0 - h0 * v2) * s + h1 * k,
                         o2 + v2 * c + (h0 * v1 - h1 * v0) * s + h2 * k])


class ArmChain:
    """One arm as a product-of-exponentials chain (rox's H, P, R_tool), root ``torso``, tip the gripper, or
    several arms of the same length stacked (:meth:`stack`), each array then with a leading arm axis: the
    arrays the compiled walk takes, and the joint limits. The numpy walk over them is
    :func:`bow_cloth_control.reference.fk_jacobian`."""

    def __init__(self, robot):
        self.robot = robot
        self.H = np.asarray(robot.H, dtype=float)
        self.P = np.asarray(robot.P, dtype=float)
        self.R_tool = np.asarray(robot.R_tool, dtype=float) if robot.R_tool is not None else np.eye(3)
        self.p_tool = np.asarray(robot.p_tool, dtype=float) if robot.p_tool is not None else np.zeros(3)
        self.lower = np.asarray(robot.joint_lower_limit, dtype=float)
        self.upper = np.asarray(robot.joint_upper_limit, dtype=float)
        self.velocity = np.asarray(robot.joint_vel_limit, dtype=float)
        self.n = self.H.shape[1]
        self.Ht = self.H.T.copy()  # (n, 3): the joints' axes in their own frames
        h = self.Ht
        self.K = np.zeros((self.n, 3, 3))  # skew(h_i)
        self.K[:, 0, 1], self.K[:, 0, 2], self.K[:, 1, 2] = -h[:, 2], h[:, 1], -h[:, 0]
        self.K -= self.K.transpose(0, 2, 1)
        self.K2 = self.K @ self.K
        self.Pt = self.P.T.copy()  # (n + 1, 3)

    @classmethod
    def stack(cls, chains) -> "ArmChain":
        """The chains (same number of joints) as one, every array with a leading chain axis: one walk down
        all of them at once (the Python loop over the joints is what costs)."""
        out = cls.__new__(cls)
        out.robot = [c.robot for c in chains]
        out.n = chains[0].n
        if any(c.n != out.n for c in chains):
            raise ValueError("stacked chains must have the same number of joints")
        for name in ("H", "P", "R_tool", "p_tool", "lower", "upper", "velocity", "Ht", "K", "K2", "Pt"):
            setattr(out, name, np.stack([getattr(c, name) for c in chains]))
        return out


class BowKinematics:
    """Both gripper tips of the BOW in ``odom`` and their Jacobians with respect to u = [u_L (7), u_R (7),
    v, omega] (16): the arm columns from the URDF chains, the base columns from the unicycle model (eq. 2).
    """

    def __init__(self, urdf_file: str | None = None):
        f = str(urdf_file or urdf_path())
        self.left = ArmChain(_chain(f, "torso", "left_gripper"))
        self.right = ArmChain(_chain(f, "torso", "right_gripper"))
        self.arms = ArmChain.stack([self.left, self.right])
        base_to_torso = _chain(f, FRAME_BASE, "torso")  # fixed joints only
        T = rox.fwdkin(base_to_torso, np.zeros(0))
        self.T_base_torso = homogeneous(T.R, T.p)
        a = self.arms
        self._consts = tuple(np.ascontiguousarray(x, dtype=float) for x in (
            a.Ht, a.K, a.K2, a.Pt, a.R_tool, a.p_tool, self.T_base_torso[:3, :3], self.T_base_torso[:3, 3]))
        self._skeleton = np.array(SKELETON_JOINTS, dtype=np.int64)
        self.kernel_load_s = compiled.warm_up()  # seconds this process waited for the compiled kernels (once)
        # (q and base as bytes, the kernel's output): grippers and skeletons of one tick share one call (and its
        # arrays: callers must not change them)
        self._last = (None, None)

    def T_odom_torso(self, base: tuple) -> np.ndarray:
        """T_odom_torso (4, 4) for the base pose (x, y, theta)."""
        return planar_transform(*base) @ self.T_base_torso

    def _both(self, q: np.ndarray, base: tuple):
        q = np.ascontiguousarray(q, dtype=float)
        x, y, theta = (float(v) for v in base)
        key = q.tobytes() + struct.pack("3d", x, y, theta)
        if self._last[0] != key:
            if q.shape != (14,):
                raise ValueError(f"arm joints of shape {q.shape}, expected (14,)")
            self._last = (key, compiled.bow_kinematics(q.reshape(2, 7), x, y, theta, *self._consts, self._skeleton))
        return self._last[1]

    def grippers(self, q: np.ndarray, base: tuple):
        """For arm joints q (14,) and base pose (x, y, theta): per gripper (R (3, 3), p (3,), J (6, 16)),
        in odom, J rows [omega; v] (paper order), so that [omega; v] = J u."""
        R, p, J, _, _ = self._both(q, base)
        return [(R[0], p[0], J[0]), (R[1], p[1], J[1])]

    def arm_skeletons(self, q: np.ndarray, base: tuple):
        """Per arm (left, right): the shoulder (s1), elbow (e1), wrist (w1) and gripper tip in odom, (4, 3),
        and their linear Jacobians (4, 3, 16) with respect to u."""
        P, J = self.arm_skeletons_stacked(q, base)
        return [(P[0], J[0]), (P[1], J[1])]

    def arm_skeletons_stacked(self, q: np.ndarray, base: tuple) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`arm_skeletons` as two arrays with a leading arm axis: points (2, 4, 3), Jacobians (2, 4, 3, 16)."""
        _, _, _, P, J = self._both(q, base)
        return P, J

    @property
    def lower(self):
        return np.concatenate([self.left.lower, self.right.lower])

    @property
    def upper(self):
        return np.concatenate([self.left.upper, self.right.upper])

    @property
    def velocity(self):
        return np.concatenate([self.left.velocity, self.right.velocity])
