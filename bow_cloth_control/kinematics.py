"""Kinematics of the BOW from its URDF (the one the fake BOW loads), with general-robotics-toolbox.

Product-of-exponentials chains are read from ``config/bow.urdf`` with ``rox.urdf``; transforms are
(4, 4) homogeneous matrices named ``T_<to>_<from>``.
"""
from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import general_robotics_toolbox as rox
import numpy as np
from general_robotics_toolbox import urdf as rox_urdf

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


class HeadCamera:
    """T_base_camera (optical frame in base_link) as a function of ``head_pan`` [rad]."""

    def __init__(self, urdf_file: str | None = None):
        self.robot = _chain(str(urdf_file or urdf_path()), FRAME_BASE, FRAME_CAMERA_OPTICAL)
        if list(self.robot.joint_names) != [HEAD_JOINT]:
            raise ValueError(f"base_link -> camera chain has joints {self.robot.joint_names}, expected [{HEAD_JOINT}]")

    def T_base_camera(self, head_pan: float) -> np.ndarray:
        T = rox.fwdkin(self.robot, np.array([head_pan]))
        return homogeneous(T.R, T.p)
