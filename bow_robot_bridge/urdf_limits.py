"""Joint limits from the robot's URDF: what the bridge holds the lab's commands to."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from urdf_parser_py.urdf import URDF

from bow_cloth_control import interface as bow


@dataclass(frozen=True)
class JointLimits:
    """Limits of ``names`` in their order: position [rad] ``lower``/``upper`` and ``velocity`` [rad/s], each (n,)."""

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray


def joint_limits(urdf_file: str | Path, names=bow.JOINT_STATE_NAMES) -> JointLimits:
    """The limits of ``names`` (by default the 14 arm joints and ``head_pan``); a joint the URDF lacks, or one
    without position and velocity limits, is a ``ValueError``."""
    robot = URDF.from_xml_string(Path(urdf_file).read_text(encoding="utf-8"))
    joints = {j.name: j for j in robot.joints}
    rows = []
    for name in names:
        joint = joints.get(name)
        if joint is None or joint.limit is None or not joint.limit.velocity:
            raise ValueError(f"{urdf_file}: joint {name!r} missing or without position and velocity limits")
        rows.append((joint.limit.lower, joint.limit.upper, joint.limit.velocity))
    lower, upper, velocity = (np.array(c, dtype=float) for c in zip(*rows))
    return JointLimits(tuple(names), lower, upper, velocity)
