"""Which URDF a node's kinematics come from: its ``urdf_path`` parameter if set, else the robot's own
``/robot_description`` (latched: the fake BOW's, or the real robot's driver's), with the shipped
``config/bow.urdf`` until a description arrives.

A description that differs from the model in use is written to a file of its own and handed to the node's
``rebuild(path)``; a description that does not build (not a URDF, missing chains) is logged and counted and the
node keeps the model it had.
"""
from __future__ import annotations

import hashlib
import tempfile
from pathlib import Path
from typing import Callable

from std_msgs.msg import String

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.node_params import Param
from bow_cloth_control.resources import urdf_path

URDF_PARAM = Param("urdf_path", "", "URDF of the robot model; empty: the robot's /robot_description (the shipped "
                   "config/bow.urdf until it arrives)")


class RobotModel:
    """The file a node's kinematics are built from, following ``/robot_description`` unless a file was given."""

    def __init__(self, node, urdf_file: str, rebuild: Callable[[str], None]):
        self.node, self.rebuild = node, rebuild
        self.file = urdf_file or str(urdf_path())
        self.source = "parameter urdf_path" if urdf_file else "the shipped config/bow.urdf"
        self._text = Path(self.file).read_text(encoding="utf-8")
        self.rejected = 0
        if not urdf_file:
            node.create_subscription(String, bow.ROBOT_DESCRIPTION.relative, self._on_description,
                                     ros_io.qos(bow.ROBOT_DESCRIPTION))

    def _on_description(self, msg: String) -> None:
        if msg.data == self._text:
            return  # the model in use (the fake BOW publishes the shipped file)
        digest = hashlib.sha1(msg.data.encode()).hexdigest()[:12]
        path = Path(tempfile.gettempdir()) / f"bow_robot_description_{digest}.urdf"
        path.write_text(msg.data, encoding="utf-8")
        try:
            self.rebuild(str(path))
        except Exception as err:  # urdf parsing and chain extraction raise whatever they meet
            self.rejected += 1
            self.node.get_logger().error(f"robot description not used ({err}); keeping {self.source}")
            return
        self.file, self._text, self.source = str(path), msg.data, "/robot_description"
        self.node.get_logger().info(f"robot model from /robot_description ({path})")
