"""The interface contract of the Baxter-On-Wheels, defined once.

Topic names, message types, QoS, frame ids and joint order that the fake BOW, the real robot's
drivers, the controllers, the recorder and the tests share. Pure Python: no rclpy import, so any core
module or test may use it. ``docs/interfaces.md`` describes the same contract (a test checks that both
name the same topics).

Units follow REP-103 (m, rad, s, m/s, rad/s); frames follow REP-105 (``odom`` -> ``base_link``).
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

# --- frames (REP-105; links of config/bow.urdf) -------------------------------------------------
FRAME_ODOM = "odom"  # world-fixed, continuous; the fake BOW's odometry is exact
FRAME_BASE = "base_link"  # on the floor under the mid-point of the drive axle (unicycle point, eq. 2)
FRAME_TORSO = "torso"  # Baxter's `base` frame
FRAME_CAMERA_OPTICAL = "head_camera_optical_frame"  # RGB-D camera, x right, y down, z forward
LINK_LEFT_GRIPPER = "left_gripper"  # tool points between the finger tips
LINK_RIGHT_GRIPPER = "right_gripper"

# --- joints ---------------------------------------------------------------------------------------
ARM_JOINT_SUFFIXES = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
LEFT_ARM_JOINTS = tuple(f"left_{s}" for s in ARM_JOINT_SUFFIXES)
RIGHT_ARM_JOINTS = tuple(f"right_{s}" for s in ARM_JOINT_SUFFIXES)
ARM_JOINTS = LEFT_ARM_JOINTS + RIGHT_ARM_JOINTS  # order of the 14 arm velocity commands
HEAD_JOINT = "head_pan"
JOINT_STATE_NAMES = ARM_JOINTS + (HEAD_JOINT,)  # order of /joint_states
N_ARM_JOINTS = len(ARM_JOINTS)
N_U = N_ARM_JOINTS + 2  # the whole-body command u = [u_L (7), u_R (7), v, omega]


class Qos(Enum):
    """QoS classes. Every publisher is reliable, so subscribers may ask for reliable or best effort."""

    STATE = "reliable, volatile, keep last 10"
    COMMAND = "reliable, volatile, keep last 1 (the newest command wins)"
    SENSOR = "reliable, volatile, keep last 2"
    LATCHED = "reliable, transient local, keep last 1"
    CLOCK = "reliable, volatile, keep last 1 (rclpy's time source subscribes best effort)"


@dataclass(frozen=True)
class Topic:
    """One topic of the contract: name (as resolved in the root namespace), ROS message type (``pkg/msg/Name``)
    and QoS class."""

    name: str
    msg_type: str
    qos: Qos
    description: str

    @property
    def relative(self) -> str:
        """The name a node publishes or subscribes with: relative, so that a namespace (``__ns:=/bow1``) moves the
        robot's whole graph; ``/clock`` and ``/diagnostics`` stay global (one sim clock, one diagnostics bus)."""
        return self.name if self.name in GLOBAL_TOPICS else self.name.lstrip("/")


GLOBAL_TOPICS = ("/clock", "/diagnostics")


CLOCK = Topic("/clock", "rosgraph_msgs/msg/Clock", Qos.CLOCK,
              "simulation time, published by the fake BOW every physics step")
ROBOT_DESCRIPTION = Topic("/robot_description", "std_msgs/msg/String", Qos.LATCHED,
                          "the URDF (config/bow.urdf) as loaded by the fake BOW")
JOINT_STATES = Topic("/joint_states", "sensor_msgs/msg/JointState", Qos.STATE,
                     "positions [rad] and velocities [rad/s] of the 14 arm joints and head_pan, in "
                     "JOINT_STATE_NAMES order")
ODOM = Topic("/odom", "nav_msgs/msg/Odometry", Qos.STATE,
             "base pose in odom (planar, z = 0) and its twist in base_link (linear.x = v, angular.z = w)")
CMD_VEL = Topic("/cmd_vel", "geometry_msgs/msg/TwistStamped", Qos.COMMAND,
                "base command as Jazzy's diff_drive_controller takes it: linear.x [m/s], angular.z "
                "[rad/s]; other components must be 0. geometry_msgs/Twist with the `cmd_vel_stamped` "
                "parameter set false (the real wheelchair driver)")
HEAD_PAN_COMMAND = Topic("/head_position_controller/commands", "std_msgs/msg/Float64MultiArray", Qos.COMMAND,
                         "the head pan target [rad] as ros2_control's JointGroupPositionController takes it: one "
                         "value; the head turns to it at its own speed limit and holds it")
ARM_VELOCITY_COMMAND = Topic("/arm_velocity_controller/commands", "std_msgs/msg/Float64MultiArray",
                             Qos.COMMAND,
                             "joint velocities [rad/s] of both arms as ros2_control's "
                             "JointGroupVelocityController takes them: 14 values in ARM_JOINTS order")
JOINT_VELOCITY_COMMAND = Topic("/joint_velocity_command", "sensor_msgs/msg/JointState", Qos.COMMAND,
                               "named alternative to the arm command: `name` any subset of ARM_JOINTS, "
                               "`velocity` [rad/s] of the same length; unnamed arm joints get 0")
COLOR_IMAGE = Topic("/head_camera/color/image_raw", "sensor_msgs/msg/Image", Qos.SENSOR,
                    "head camera colour image, rgb8")
COLOR_INFO = Topic("/head_camera/color/camera_info", "sensor_msgs/msg/CameraInfo", Qos.SENSOR,
                   "intrinsics of the colour image")
DEPTH_IMAGE = Topic("/head_camera/depth/image_raw", "sensor_msgs/msg/Image", Qos.SENSOR,
                    "depth registered to the colour image, 32FC1 metres along the optical axis "
                    "(REP-118: NaN no return, -inf too near, +inf too far)")
DEPTH_INFO = Topic("/head_camera/depth/camera_info", "sensor_msgs/msg/CameraInfo", Qos.SENSOR,
                   "intrinsics of the depth image (equal to the colour ones: registered depth)")
DIAGNOSTICS = Topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", Qos.STATE,
                    "status of every node: counters of accepted and rejected input, timing")

# --- the person, as the robot perceives them -------------------------------------------------------
HUMAN_HANDS = Topic("/human/hands", "geometry_msgs/msg/PoseArray", Qos.STATE,
                    "the person's hands from the head camera, in odom, stamped with the image time: poses[0] "
                    "left, poses[1] right (orientation identity); published while both are tracked, or one is and "
                    "both were seen within pair_timeout")
NO_HANDS = Topic("/human/no_hands", "std_msgs/msg/Header", Qos.STATE,
                 "a colour/depth pair that gave no /human/hands: its stamp (the image time), so that a reader "
                 "waiting on each frame (the fake BOW's lock-step) knows the frame is done")
HUMAN_TASK_FRAME = Topic("/human/task_frame", "geometry_msgs/msg/PoseStamped", Qos.STATE,
                         "psi_H of eq. 1: position = hand mid-point, orientation = R_OH_t (x outwards, y right "
                         "to left hand); w = |left - right| of /human/hands with the same stamp")

# --- the robot's targets and the controllers ---------------------------------------------------------
DESIRED_TASK_FRAME = Topic("/robot/desired_task_frame", "geometry_msgs/msg/PoseStamped", Qos.STATE,
                           "psi_R^d: the desired robot task frame in odom (position, orientation of eq. 1); its "
                           "width is that of /robot/desired_hands with the same stamp")
DESIRED_HANDS = Topic("/robot/desired_hands", "geometry_msgs/msg/PoseArray", Qos.STATE,
                      "the desired gripper positions in odom: poses[0] left, poses[1] right (w = their distance)")
NO_DESIRED_HANDS = Topic("/robot/no_desired_hands", "std_msgs/msg/Header", Qos.STATE,
                         "a human (frame, hands) pair that gave no /robot/desired_hands (rejected, or held back "
                         "after a rejection): its stamp, so that a reader waiting on each frame knows it is done")
LEFT_GRIPPER_TWIST = Topic("/task_controller/left_gripper_twist", "geometry_msgs/msg/TwistStamped", Qos.COMMAND,
                           "desired left gripper velocity in odom (eqs. 6, 7): linear [m/s], angular [rad/s]")
RIGHT_GRIPPER_TWIST = Topic("/task_controller/right_gripper_twist", "geometry_msgs/msg/TwistStamped", Qos.COMMAND,
                            "desired right gripper velocity in odom, the same stamp as the left one")
BASE_PLAN = Topic("/task_controller/base_plan", "geometry_msgs/msg/TwistStamped", Qos.COMMAND,
                  "the predictive layer's base command for now, in base_link: linear.x = v [m/s], angular.z = "
                  "omega [rad/s]; the whole-body QP follows it while it is fresh (absent: no plan)")

# --- the simulated world (fake BOW only; evaluation and tests) --------------------------------------
CLOTH_STRAIN = Topic("/cloth/strain", "geometry_msgs/msg/Vector3Stamped", Qos.STATE,
                     "the sheet's strain: x = V(p) of eq. 3 [m^2], y = largest, z = smallest edge stretch ratio "
                     "|p_i - p_j| / l_ij")
CLOTH_POINTS = Topic("/cloth/points", "sensor_msgs/msg/PointCloud2", Qos.SENSOR,
                     "the sheet's nodes in odom: float32 fields x, y, z [m] and cost (the node's share of V) "
                     "[m^2], in mesh order")
CLOTH_MARKERS = Topic("/cloth/markers", "visualization_msgs/msg/MarkerArray", Qos.STATE,
                      "the sheet as a triangle list coloured by node cost (blue 0 to red at the max), for "
                      "RViz and Foxglove")
GT_PERSON_POSE = Topic("/ground_truth/person/pose", "geometry_msgs/msg/PoseStamped", Qos.STATE,
                       "GROUND TRUTH (evaluation and tests only): the person's body on the floor, x facing")
GT_HANDS = Topic("/ground_truth/person/hands", "geometry_msgs/msg/PoseArray", Qos.STATE,
                 "GROUND TRUTH (evaluation and tests only): poses[0] the left, poses[1] the right glove centre")

TOPICS = (CLOCK, ROBOT_DESCRIPTION, JOINT_STATES, ODOM, CMD_VEL, ARM_VELOCITY_COMMAND, HEAD_PAN_COMMAND,
          JOINT_VELOCITY_COMMAND, COLOR_IMAGE, COLOR_INFO, DEPTH_IMAGE, DEPTH_INFO, DIAGNOSTICS,
          HUMAN_HANDS, NO_HANDS, HUMAN_TASK_FRAME, DESIRED_TASK_FRAME, DESIRED_HANDS, NO_DESIRED_HANDS,
          LEFT_GRIPPER_TWIST,
          RIGHT_GRIPPER_TWIST, BASE_PLAN, CLOTH_STRAIN, CLOTH_POINTS, CLOTH_MARKERS, GT_PERSON_POSE, GT_HANDS)
