"""The fake Baxter-On-Wheels node: a pybullet BOW that speaks the real robot's topics.

Steps :class:`~bow_sim_bridge.world.BowWorld` at ``physics_rate`` on its own thread, paced by
``real_time_factor`` against the wall clock (or, with ``lock_step``, waiting for the controllers' commands),
and owns ``/clock`` (published with the joint states); with ``clock`` wall it stamps in wall-clock time, publishes
no ``/clock`` and runs at real time, as against the physical robot. Publishes ``/joint_states``, ``/odom``,
the head camera's RGB, depth and ``CameraInfo``, ``/robot_description`` and ``/diagnostics``; obeys
``/arm_velocity_controller/commands`` (or the named ``/joint_velocity_command``) and ``/cmd_vel``.
A command older than its timeout (sim time) is replaced by zero; rejected commands never move the robot.
With ``cloth`` on (the default) the world also holds the sheet between the grippers and the simulated
person's gloves (:mod:`~bow_sim_bridge.scene`; stepped by :mod:`~bow_sim_bridge.sheet_solver` at
``cloth_rate`` with the ``cloth_*`` settings, the authors' by default): it publishes the sheet's strain, nodes
and markers and the person's ground truth. A sheet that diverges is no longer published; ``/diagnostics``
says so (ERROR, ``sheet: diverged``). The camera renders in a process of its own (``camera_process``); a frame
goes out ``camera_latency`` after its exposure, and with the lock-step the simulation then waits for the
perception chain's answer to it (``lock_step_perception``), so camera runs, too, do not depend on the machine.

    ros2 run bow_sim_bridge fake_bow --ros-args --params-file config/fake_bow.yaml
"""
from __future__ import annotations

import sys
import threading
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseArray, PoseStamped, Twist, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header, String

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.node_main import run
from bow_cloth_control.node_params import Param, ParameterError, declare_all, guard_updates, params_dataclass
from bow_cloth_control.resources import urdf_path
from bow_sim_bridge import floor, sheet_solver
from bow_sim_bridge.camera import PinholeCamera
from bow_sim_bridge.cloth import ClothSpec, SheetSettings
from bow_sim_bridge.markers import cloth_markers
from bow_sim_bridge.nodes_up import NodesUp
from bow_sim_bridge.person import PathError, load_path
from bow_sim_bridge.render import AsyncRenderer, SceneConfig, snapshot
from bow_sim_bridge.scene import CoTransportScene, SceneSpec
from bow_sim_bridge.unicycle import Pose2D
from bow_sim_bridge.world import BaseLimits, BowWorld, WorldError, new_client

NEUTRAL_ARMS = [0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0] * 2  # baxter_interface move_to_neutral, both arms
# carry pose: gripper tips at (0.75, +-0.20, 0.40) in the torso frame (0.845 m above the floor), approach
# axis 20 deg below horizontal, elbows out and low: upper arms and forearms stay below 0.98 m, under the head
# camera (1.195 m) and its sight lines to the person's hands (with the approach at 45 deg and the elbows up,
# the forearms crossed those lines in the turn and the robot lost the gloves); 0.2 rad from every joint
# limit (solved once by least squares on the URDF, minimising the elbow's and wrist's height)
CARRY_LEFT = [0.1943, -0.2151, -1.9629, 2.418, 2.3502, 1.5346, -1.4635]
CARRY_ARMS = CARRY_LEFT + [-v if i % 2 == 0 else v for i, v in enumerate(CARRY_LEFT)]  # y-mirror

FIRST_WAIT = 10  # the lock-step waits this many times lock_step_wait_wall for the controllers' first command
# once a base command has come, the lock-step also waits this long [s] of wall time after a tick's arm command for
# the same tick's base command (its own topic: in one process the executor may run other callbacks, a camera
# frame's ~10 ms, in between); after one that does not come it waits for none until a base command comes again
BASE_GRACE_WALL = 0.1
_SHEET = SheetSettings()  # the authors' sheet: the defaults of the cloth_* parameters

SCHEMA = (
    Param("urdf_path", "", "URDF of the robot; empty: the shipped config/bow.urdf"),
    Param("physics_rate", 240.0, "physics steps per second of sim time", "Hz", 30.0, 2000.0),
    Param("real_time_factor", 1.0, "sim seconds per wall second; 0 runs as fast as possible (clock sim only)", "",
          0.0, 1000.0, dynamic=True),
    Param("paused", False, "hold the simulation: no steps, no /clock (a fault run holds it while a killed node's "
          "replacement starts, so that the start-up's wall time is not sim time)", dynamic=True),
    Param("clock", "sim", "sim: stamps in sim time, published on /clock (controllers use_sim_time:=true); wall: "
          "stamps in wall-clock time, no /clock, paced at real time, as the physical robot's drivers",
          choices=("sim", "wall")),
    Param("lock_step", False, "the simulation waits for the controllers: at each /clock tick that passes a "
          "multiple of lock_step_period it holds until an arm command arrives, so the control loop sees every "
          "tick's state at any machine load (clock sim only)"),
    Param("lock_step_period", 0.01, "the period of the arm commands the lock-step waits for (the whole-body QP's "
          "control_rate; sim-time timers tick on multiples of their period)", "s", 0.001, 1.0),
    Param("lock_step_wait_wall", 1.0, "wall time the simulation waits for an arm command before it runs on "
          "without them until the next one arrives (ten times as long for the first)", "s", 0.01, 60.0),
    Param("lock_step_perception", True, "with lock_step, a camera frame waits for the perception chain too: once "
          "the frame is out the simulation holds until /robot/desired_hands stamped with the frame's exposure "
          "arrives (or /human/no_hands: the frame gave no hands; /robot/no_desired_hands: its hands gave no "
          "desired frame), so the controllers act on each frame at the same sim time at any machine load"),
    Param("perception_wait_wall", 1.0, "wall time the simulation waits for the perception chain's answer to a "
          "frame; after an answer that does not come it waits for none until one comes again", "s", 0.01, 60.0),
    Param("state_rate", 120.0, "rate of /joint_states and /odom; every rate is rounded to a whole number "
          "of physics steps", "Hz", 1.0, 1000.0),
    Param("camera_rate", 15.0, "rate of the head camera images; 0 switches the camera off", "Hz", 0.0, 60.0),
    Param("camera_latency", 0.0667, "sim time from a frame's exposure to its publication (the camera and its "
          "driver); a longer one than a camera period is one period; the lock-step waits for a render that takes "
          "longer", "s", 0.0, 1.0),
    Param("camera_width", 320, "image width", "px", 16, 1920),
    Param("camera_height", 240, "image height", "px", 16, 1080),
    Param("camera_fov_y", 60.0, "vertical field of view (Kinect v2 depth: 60)", "deg", 10.0, 150.0),
    Param("depth_min", 0.4, "nearest measurable depth; nearer pixels are -inf", "m", 0.0, 100.0),
    Param("depth_max", 4.5, "farthest measurable depth; farther pixels are +inf", "m", 0.01, 100.0),
    Param("arm_command_timeout", 0.2, "arm velocities drop to 0 when no command is newer (Baxter's own "
          "default)", "s", 0.001, 10.0),
    Param("base_command_timeout", 0.5, "base velocity drops to 0 when no command is newer "
          "(diff_drive_controller's default)", "s", 0.001, 10.0),
    Param("command_watchdog_wall", 0.5, "arms and base drop to 0 when no command has arrived for this much WALL "
          "time, whatever the real-time factor (the robot's own watchdogs count wall time); 0 switches it off",
          "s", 0.0, 60.0),
    Param("cmd_vel_stamped", True, "take /cmd_vel as TwistStamped (diff_drive_controller); false: Twist"),
    Param("base_max_linear_velocity", 1.0, "|v| limit of the wheelchair", "m/s", 0.0, 5.0),
    Param("base_max_angular_velocity", 1.0, "|omega| limit of the wheelchair", "rad/s", 0.0, 10.0),
    Param("initial_arm_positions", list(CARRY_ARMS), "arm joints at start, ARM_JOINTS order (default: the "
          "carry pose)", "rad", -3.2, 3.2, length=bow.N_ARM_JOINTS),
    Param("initial_base_pose", [0.0, 0.0, 0.0], "x, y, theta of base_link in odom at start", "m, m, rad",
          -1000.0, 1000.0, length=3),
    Param("head_pan", 0.0, "head pan angle, held", "rad", -1.3963, 1.3963),
    Param("diagnostics_period", 1.0, "period of /diagnostics", "s", 0.05, 60.0),
    Param("camera_process", True, "render the camera in a process of its own (false: on the physics thread)"),
    Param("camera_process_nice", 5, "niceness of that process: the render yields the cores to the physics and the "
          "controllers, whose 100 Hz loops a real camera would not compete with", "", 0, 19),
    Param("cloth", True, "simulate the sheet and the person"),
    Param("cloth_rate", 1.0 / _SHEET.time_step, "steps of the sheet per sim second (the authors' 120): "
          "physics_rate or a whole divisor of it", "Hz", 30.0, 2000.0),
    Param("cloth_structural_stiffness", _SHEET.structural_stiffness, "kLST of the sheet's structural and "
          "diagonal links, in (0, 1] (the authors' 0.1)", "", 0.0, 1.0),
    Param("cloth_bending_stiffness", _SHEET.bending_stiffness, "kLST of the sheet's bending links (nodes two "
          "links apart), in (0, 1] (the authors' 0.1)", "", 0.0, 1.0),
    Param("cloth_damping", _SHEET.damping, "kDP: share of the sheet's velocity removed each step (the authors' "
          "0.1)", "", 0.0, 1.0),
    Param("cloth_iterations", _SHEET.iterations, "position iterations per sheet step (the authors' 5)", "", 1, 1000),
    Param("cloth_mesh", _SHEET.mesh, "the sheet's links: authors (one alternating diagonal per quad, as Bullet's "
          "CreatePatch) or both_diagonals", choices=("authors", "both_diagonals")),
    Param("cloth_mass", ClothSpec().mass, "mass of the sheet", "kg", 0.01, 10.0),
    Param("grasp_radius", 0.04, "nodes this close to a corner are held with it", "m", 0.0, 0.2),
    Param("held_edge", "short", "which edge of the 0.6 x 0.4 m sheet each party holds", choices=("short", "long")),
    Param("person_path", "", "the person's path: backwards_turn, forward_park, rotate_in_place, a .yaml file, "
          "or empty to stand still"),
    Param("person_start_delay", 2.0, "sim time before the person starts walking (the sheet settles)", "s", 0.0, 600.0),
    Param("glove_left_rgb", [0.1, 0.75, 0.2], "colour of the left glove", "0..1", 0.0, 1.0, length=3),
    Param("glove_right_rgb", [0.7, 0.1, 0.8], "colour of the right glove", "0..1", 0.0, 1.0, length=3),
    Param("strain_rate", 60.0, "rate of /cloth/strain", "Hz", 1.0, 1000.0),
    Param("cloth_points_rate", 15.0, "rate of /cloth/points; 0 = off", "Hz", 0.0, 240.0),
    Param("wait_for_nodes", "", "comma-separated node names that must be up (answering their parameter service) "
          "before the clock starts (a launched graph starts together); empty: start at once"),
    Param("fault_start", 0.0, "sensor faults (simulation only) act from this sim time...", "s", 0.0, 1e6),
    Param("fault_duration", 0.0, "...for this long; 0: no sensor fault", "s", 0.0, 1e6),
    Param("fault_freeze", "", "comma-separated topics not published during the fault (e.g. /joint_states,/odom)"),
    Param("fault_camera_drop", 0.0, "fraction of camera frames dropped during the fault", "", 0.0, 1.0),
    Param("fault_state_delay", 0.0, "joint_states/odom published this late (with their true stamps) during the "
          "fault", "s", 0.0, 5.0),
    Param("markers_rate", 2.0, "rate of /cloth/markers (~0.1 ms each to build); 0 = off", "Hz", 0.0, 60.0),
)


FakeBowParams = params_dataclass("FakeBowParams", SCHEMA)

# SheetSettings field -> the parameter that sets it
_SHEET_PARAMS = {"structural_stiffness": "cloth_structural_stiffness", "bending_stiffness": "cloth_bending_stiffness",
                 "damping": "cloth_damping", "iterations": "cloth_iterations", "time_step": "cloth_rate",
                 "mesh": "cloth_mesh"}


def sheet_spec(p) -> ClothSpec:
    """The sheet the parameters ``p`` describe; a bad setting raises ParameterError naming its parameter."""
    try:
        solver = SheetSettings(structural_stiffness=p.cloth_structural_stiffness,
                               bending_stiffness=p.cloth_bending_stiffness, damping=p.cloth_damping,
                               iterations=p.cloth_iterations, time_step=1.0 / p.cloth_rate, mesh=p.cloth_mesh)
    except ValueError as err:
        field = str(err).split(" ", 1)[0]
        name = _SHEET_PARAMS.get(field, "cloth_*")
        raise ParameterError(f"parameter '{name}' = {getattr(p, name, '?')!r} not allowed: {err}") from None
    try:
        return ClothSpec(mass=p.cloth_mass, grasp_radius=p.grasp_radius, held_edge=p.held_edge, solver=solver)
    except ValueError as err:
        raise ParameterError(f"parameter 'cloth_mass' / 'held_edge': {err}") from None


class _Command:
    """The latest accepted command and when it arrived, in sim and in wall time; shared by the callbacks and the
    sim thread."""

    def __init__(self, zero: np.ndarray):
        self.zero = zero
        self.value = zero
        self.received = -np.inf
        self.received_wall = -np.inf

    def set(self, value: np.ndarray, now: float) -> None:
        self.value, self.received, self.received_wall = value, now, time.monotonic()

    def get(self, now: float, timeout: float) -> tuple[np.ndarray, bool]:
        """(command, fresh): the zero command once ``timeout`` [s] of sim time has passed since the last one."""
        if now - self.received > timeout:
            return self.zero, False
        return self.value, True

    def wall_age(self) -> float:
        """Wall time since the last command [s] (inf before the first)."""
        return time.monotonic() - self.received_wall


class FakeBow(Node):
    """The node; ``start()`` is called by the constructor unless ``autostart=False``."""

    def __init__(self, *, context=None, autostart: bool = True, node_name: str = "fake_bow", **kwargs):
        super().__init__(node_name, context=context, **kwargs)
        self.params = FakeBowParams(**declare_all(self, SCHEMA))
        p = self.params
        if p.depth_min >= p.depth_max:
            raise ParameterError(f"parameter 'depth_min' = {p.depth_min} must be below depth_max = {p.depth_max}")
        guard_updates(self, SCHEMA, self._on_param_change)
        self._rtf = p.real_time_factor
        self._paused = p.paused
        self._wall_clock = p.clock == "wall"
        if self._wall_clock:
            self._rtf = 1.0  # the robot's own time
        # stamp = sim time + origin: 0 on the sim clock; on the wall clock the epoch of sim time 0, moved on by
        # any time the simulation could not keep up with (stamps stay the wall clock's)
        self._origin = time.time() if self._wall_clock else 0.0
        self._origin0 = self._origin  # the stamp of sim time 0, said on /diagnostics as clock_origin
        self._lock_step = p.lock_step and not self._wall_clock
        self._arm_arrived = threading.Event()  # an arm or a base command arrived (the lock-step's wake-up)
        self._base_commanded = False  # a base command has arrived (and none was waited for in vain since)
        self._lock_released = False  # lock-step waited lock_step_wait_wall in vain: runs on until a command
        self._controllers_gone = False  # release_lock_step(): the next hold in vain ends at once
        self._released = False  # ... and has: no more holds, no more commands taken
        self._synced_tick = 0  # the last multiple of lock_step_period the lock-step waited at (timers first fire at 1)
        self._commanded = False  # an arm command has arrived (the first may take the controllers' start-up)
        self.urdf_file = p.urdf_path or str(urdf_path())
        physics_every = p.physics_rate / p.cloth_rate
        if abs(physics_every - round(physics_every)) > 1e-9:
            raise ParameterError(f"parameter 'cloth_rate' = {p.cloth_rate:g}: allowed physics_rate "
                                 f"({p.physics_rate:g} Hz) divided by a whole number")
        try:
            self.world = BowWorld(
                new_client(), self.urdf_file, 1.0 / p.physics_rate, np.array(p.initial_arm_positions),
                Pose2D(*p.initial_base_pose), p.head_pan,
                BaseLimits(p.base_max_linear_velocity, p.base_max_angular_velocity))
        except (WorldError, OSError) as err:
            raise ParameterError(f"parameter 'urdf_path' / initial pose: {err}") from None
        self.scene_spec = None
        if p.cloth:
            try:
                path = load_path(p.person_path) if p.person_path else None
            except (PathError, ValueError) as err:
                raise ParameterError(f"parameter 'person_path' = {p.person_path!r}: {err}") from None
            self.scene_spec = SceneSpec(sheet_spec(p), path, p.person_start_delay, tuple(p.glove_left_rgb) + (1.0,),
                                        tuple(p.glove_right_rgb) + (1.0,))
            sheet_solver.warm_up()  # compile (or load) the sheet's kernel now, not on the first physics step
            try:
                drawn = p.camera_rate > 0 and not p.camera_process  # the camera renders this world itself
                self.scene = CoTransportScene(self.world, self.scene_spec, drawn=drawn)
            except ValueError as err:  # check_sheet: a mass or grasp radius that leaves nothing to simulate
                raise ParameterError(f"parameter 'cloth_mass' / 'grasp_radius': {err}") from None
        else:
            self.scene = None
        self.camera = PinholeCamera.from_vertical_fov(
            p.camera_width, p.camera_height, p.camera_fov_y, depth_min=p.depth_min, depth_max=p.depth_max)
        self.renderer = None
        if p.camera_rate > 0 and not p.camera_process:
            floor.warm_up()  # the physics thread renders: not on its first frame
        if p.camera_rate > 0 and p.camera_process:
            self.renderer = AsyncRenderer(SceneConfig(self.urdf_file, tuple(p.initial_arm_positions),
                                                      Pose2D(*p.initial_base_pose), p.head_pan, self.camera,
                                                      self.scene_spec), nice=p.camera_process_nice)
        self._lock = threading.Lock()
        self._arm = _Command(np.zeros(bow.N_ARM_JOINTS))
        self._base = _Command(np.zeros(2))
        self.counts = {"arm_accepted": 0, "arm_rejected": 0, "base_accepted": 0, "base_rejected": 0,
                       "arm_timeouts": 0, "base_timeouts": 0, "arm_watchdog_stops": 0, "base_watchdog_stops": 0,
                       "overruns": 0, "head_accepted": 0, "head_rejected": 0, "lock_step_waits": 0,
                       "lock_step_timeouts": 0, "base_late": 0, "camera_late": 0, "perception_waits": 0,
                       "perception_timeouts": 0, "arm_after_release": 0, "base_after_release": 0}
        self._head_target = None  # held at head_pan until a head command
        self._was_fresh = {"arm": False, "base": False}
        self._step_time = 0.0  # wall time of the last physics step [s], EMA
        self._render_time = 0.0  # wall time from a snapshot to its rendered frame [s], EMA
        self._render_start = 0.0
        self._frame_due = None  # the physics step at which the frame in flight is published
        self._exposure_stamp = None  # its stamp, taken at the exposure
        self._rendered = None  # (t, rgb, depth) of the frame in flight once rendered, until its step is due
        self._latency_steps = self._every(1.0 / p.camera_latency) if p.camera_latency > 0 else 0
        camera_every = self._every(p.camera_rate)
        if camera_every and self._latency_steps > camera_every:  # one frame in flight at a time
            self._latency_steps = camera_every
            self.get_logger().info(f"camera_latency {p.camera_latency:g} s is longer than a camera period at "
                                   f"{p.camera_rate:g} Hz: frames go out one period after their exposure")
        self._await_answers = self._lock_step and p.lock_step_perception and camera_every > 0
        self._answered = threading.Event()
        self._answer_ns = -1  # the newest stamp of an answer (desired hands, no hands, no desired hands) [ns] ...
        self._frame_ns = -1  # ... and of the frame in flight (set as it goes out, if a fault then drops it too) [ns]
        self._answers_released = False  # an answer did not come: no waiting until one comes again
        self._perception_time = 0.0  # wall time the simulation held for a frame's answer [s], EMA

        def pub(topic):
            return self.create_publisher(ros_io.msg_class(topic), topic.relative, ros_io.qos(topic))
        self.pub_clock = pub(bow.CLOCK)
        self.pub_joints = pub(bow.JOINT_STATES)
        self.pub_odom = pub(bow.ODOM)
        self.pub_color = pub(bow.COLOR_IMAGE)
        self.pub_color_info = pub(bow.COLOR_INFO)
        self.pub_depth = pub(bow.DEPTH_IMAGE)
        self.pub_depth_info = pub(bow.DEPTH_INFO)
        self.pub_diag = pub(bow.DIAGNOSTICS)
        self.pub_description = pub(bow.ROBOT_DESCRIPTION)
        if self.scene is not None:
            self.pub_strain = pub(bow.CLOTH_STRAIN)
            self.pub_points = pub(bow.CLOTH_POINTS)
            self.pub_markers = pub(bow.CLOTH_MARKERS)
            self.pub_person = pub(bow.GT_PERSON_POSE)
            self.pub_hands = pub(bow.GT_HANDS)
        with open(self.urdf_file, encoding="utf-8") as f:
            self.pub_description.publish(String(data=f.read()))

        self.create_subscription(Float64MultiArray, bow.ARM_VELOCITY_COMMAND.relative, self._on_arm_command,
                                 ros_io.driver_qos(bow.ARM_VELOCITY_COMMAND))
        self.create_subscription(Float64MultiArray, bow.HEAD_PAN_COMMAND.relative, self._on_head_command,
                                 ros_io.driver_qos(bow.HEAD_PAN_COMMAND))
        self.create_subscription(JointState, bow.JOINT_VELOCITY_COMMAND.relative, self._on_named_command,
                                 ros_io.driver_qos(bow.JOINT_VELOCITY_COMMAND))
        twist_type = TwistStamped if p.cmd_vel_stamped else Twist
        self.create_subscription(twist_type, bow.CMD_VEL.relative, self._on_cmd_vel, ros_io.driver_qos(bow.CMD_VEL))
        self._chain_checked = not self._await_answers  # the camera's and the answer's topics matched before
        if self._await_answers:
            self._answer_sub = self.create_subscription(PoseArray, bow.DESIRED_HANDS.relative,
                                                        lambda m: self._on_answer(m.header.stamp),
                                                        ros_io.qos(bow.DESIRED_HANDS))
            # a frame that gave no hands ends at hand extraction, one whose hands gave no desired frame at the
            # lookup: its stamp there is the chain's answer too
            for topic in (bow.NO_HANDS, bow.NO_DESIRED_HANDS):
                self.create_subscription(Header, topic.relative, lambda m: self._on_answer(m.stamp),
                                         ros_io.qos(topic))

        self._frozen = {t.strip() for t in p.fault_freeze.split(",") if t.strip()}
        unknown = self._frozen - {t.name for t in bow.TOPICS}
        if unknown:
            raise ParameterError(f"parameter 'fault_freeze': unknown topic(s) {sorted(unknown)}")
        self._fault_rng = np.random.default_rng(7)
        self._delayed: list = []  # (publish at, joint_state msg, odom msg) while fault_state_delay acts
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="fake_bow_physics", daemon=True)
        self.get_logger().info(
            f"fake BOW: {p.physics_rate:g} Hz physics, real-time factor {p.real_time_factor:g}, state at "
            f"{p.state_rate:g} Hz, camera {p.camera_width}x{p.camera_height} at {p.camera_rate:g} Hz"
            f"{' (own process)' if self.renderer else ''}, "
            + (f"sheet at {p.cloth_rate:g} Hz, person path '{p.person_path or 'none'}', " if self.scene
               else "no sheet, ")
            + f"URDF {self.urdf_file}")
        self.context.on_shutdown(self._stop.set)
        self._waiting_for = [n.strip().lstrip("/") for n in p.wait_for_nodes.split(",") if n.strip()]
        if autostart:
            self.start_when_up()

    # --- commands (executor thread) ---------------------------------------------------------------
    @property
    def sim_time(self) -> float:
        return self.world.time

    def _reject(self, what: str, reason: str) -> None:
        with self._lock:
            self.counts[f"{what}_rejected"] += 1
        self.get_logger().warning(f"rejected {what} command: {reason}", throttle_duration_sec=1.0)

    def _accept(self, what: str, cmd: _Command, value: np.ndarray, stamp=None) -> None:
        now = self.sim_time
        timeout = self.params.arm_command_timeout if what == "arm" else self.params.base_command_timeout
        if stamp is not None and (stamp.sec or stamp.nanosec):
            age = now + self._origin - ros_io.time_from_msg(stamp)
            if age > timeout:
                self._reject(what, f"stamp is {age:.3f} s old (timeout {timeout} s)")
                return
        with self._lock:
            if self._released:
                self.counts[f"{what}_after_release"] += 1
                return
            cmd.set(value, now)
            self.counts[f"{what}_accepted"] += 1
            if what == "arm":
                self._lock_released, self._commanded = False, True
            else:
                self._base_commanded = True
        self._arm_arrived.set()

    def _on_arm_command(self, msg: Float64MultiArray) -> None:
        try:
            u = ros_io.velocity_array_from_msg(msg.data, bow.N_ARM_JOINTS)
        except ros_io.RejectedInput as err:
            return self._reject("arm", f"{err} (order: {', '.join(bow.ARM_JOINTS)})")
        self._accept("arm", self._arm, u)

    def _on_head_command(self, msg: Float64MultiArray) -> None:
        try:
            data = ros_io.velocity_array_from_msg(msg.data, 1)  # (the same check as a command vector's)
        except ros_io.RejectedInput as err:
            return self._reject("head", f"{err} (one pan target [rad])")
        lo, hi = self.world.head_limits
        if not lo <= data[0] <= hi:
            return self._reject("head", f"pan target {data[0]:.3f} rad outside [{lo:.4f}, {hi:.4f}]")
        with self._lock:
            self._head_target = float(data[0])
            self.counts["head_accepted"] += 1

    def _on_named_command(self, msg: JointState) -> None:
        try:
            u = ros_io.named_velocities_from_msg(msg, bow.ARM_JOINTS)
        except ros_io.RejectedInput as err:
            return self._reject("arm", str(err))
        self._accept("arm", self._arm, u, msg.header.stamp)

    def _on_cmd_vel(self, msg) -> None:
        twist, stamp = (msg.twist, msg.header.stamp) if isinstance(msg, TwistStamped) else (msg, None)
        try:
            v, omega = ros_io.base_velocity_from_twist(twist)
        except ros_io.RejectedInput as err:
            return self._reject("base", str(err))
        self._accept("base", self._base, np.array([v, omega]), stamp)

    def _on_answer(self, stamp) -> None:
        """The perception chain's answer to the frame ``stamp`` (the lock-step on the camera waits for it): its
        desired hands, or hand extraction's word that it gave none, or the lookup's that they gave no desired
        frame."""
        with self._lock:  # no later than the frame in flight: an answer's stamp never releases a frame to come
            self._answer_ns = max(self._answer_ns, min(_ns(stamp), self._frame_ns))
            self._answers_released = False
        self._answered.set()

    def _on_param_change(self, name: str, value) -> None:
        if name == "real_time_factor" and not self._wall_clock:
            self._rtf = value
        if name == "paused":
            self._paused = value
            self.get_logger().info("paused" if value else "resumed")

    def stamp(self, t: float):
        """The ``builtin_interfaces/Time`` of sim time ``t`` [s] on this node's clock (sim or wall)."""
        return ros_io.time_msg(t + self._origin)

    # --- the physics thread -----------------------------------------------------------------------
    def start(self) -> None:
        self._thread.start()

    def start_when_up(self) -> None:
        """:meth:`start` once every node in wait_for_nodes is up: listed in the graph and answering its parameter
        service, so built and spinning (checked by a wall-time timer, so this node must be spun); at once if it
        names none."""
        if self._waiting_for:
            self._nodes_up = NodesUp(self, self._waiting_for)
            self._wait_timer = self.create_timer(0.1, self._check_nodes)
        else:
            self.start()

    def _check_nodes(self) -> None:
        """Wall-time timer: start the clock once every node in wait_for_nodes is up."""
        if self._stop.is_set():  # stopped before it ever started
            self.destroy_timer(self._wait_timer)
            self._nodes_up.close()
            return
        missing = self._nodes_up.missing()
        if not missing:
            self.destroy_timer(self._wait_timer)
            self._nodes_up.close()
            self.get_logger().info(f"all of {', '.join(self._waiting_for)} are up: starting the clock")
            self.start()
        else:
            self.get_logger().info(f"waiting for {', '.join(missing)} before starting the clock",
                                   throttle_duration_sec=5.0)

    def release_lock_step(self) -> None:
        """The controllers are gone (a run ending in this process): the next lock-step hold that finds no command
        or answer for its tick ends at once, as its wait in vain would have, without waiting it (a hold under way
        ends too): see :meth:`_end_without_controllers`."""
        with self._lock:
            self._controllers_gone = True
        self._arm_arrived.set()
        self._answered.set()

    def _end_without_controllers(self, wait: float) -> None:
        """What a lock-step hold of ``wait`` [s] of wall time in vain ends in, at this tick and without the wait
        (physics thread, holding the lock): the simulation runs on, and where the wall-clock watchdog would have
        fired by then (``0 < command_watchdog_wall < wait``) the arms and the base stop here, as it would have
        stopped them at the next step; so a run's end is the same at any pace. Commands that come later are from
        nodes no longer in the run: ignored and counted (``*_after_release``)."""
        self._lock_released = self._answers_released = self._released = True
        if 0.0 < self.params.command_watchdog_wall < wait:
            for what, cmd in (("arm", self._arm), ("base", self._base)):
                cmd.set(cmd.zero, -np.inf)
                self._was_fresh[what] = False  # stopped here, not timed out

    def stop(self) -> None:
        """Stop stepping (the robot holds still); idempotent."""
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=5.0)

    def destroy_node(self) -> None:
        self.stop()
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None
        super().destroy_node()

    def _every(self, rate: float) -> int:
        return max(1, int(round(self.params.physics_rate / rate))) if rate > 0 else 0

    def _run(self) -> None:
        p = self.params
        state_every = self._every(p.state_rate)
        camera_every = self._every(p.camera_rate)
        diag_every = self._every(1.0 / p.diagnostics_period)
        strain_every = self._every(p.strain_rate) if self.scene else 0
        points_every = self._every(p.cloth_points_rate) if self.scene else 0
        markers_every = self._every(p.markers_rate) if self.scene else 0
        step = 0
        wall0, sim0, rtf0 = time.monotonic(), self.world.time, self._rtf
        if self._wall_clock:  # the clock starts now, not when the node was built (wait_for_nodes)
            self._origin = self._origin0 = time.time() - self.world.time
        try:
            self._publish_state()
            self._publish_diagnostics()  # the clock's origin, for whoever records the run
            while not self._stop.is_set() and rclpy.ok(context=self.context):
                if self._paused:
                    time.sleep(0.01)
                    wall0, sim0 = time.monotonic(), self.world.time  # the pace starts again at the resume
                    if self._wall_clock:  # the robot's time went on: stamps stay the wall clock's
                        self._origin = time.time() - self.world.time
                    continue
                t0 = time.perf_counter()
                self._step_once()
                step += 1
                self._step_time = 0.99 * self._step_time + 0.01 * (time.perf_counter() - t0)
                if self._frame_due is not None and self._rendered is None and self.renderer is not None:
                    self._collect_render()
                if self._frame_due is not None and step >= self._frame_due:
                    # before this step's /clock: the controllers' tick at it sees the frame's answer
                    self._deliver_frame(wait=self._lock_step)
                if step % state_every == 0:
                    # /clock with the state: every sim-time node takes a callback per /clock message, and no
                    # message is stamped between two states (all rates are multiples of the state's here). The
                    # state first: a timer that the clock fires at once then has the state of its own time
                    self._publish_state()
                    if not self._wall_clock:
                        self.pub_clock.publish(Clock(clock=ros_io.time_msg(self.world.time)))
                    if self._lock_step:
                        self._await_controllers()
                if camera_every and step % camera_every == 0:
                    self._expose(step)
                if strain_every and step % strain_every == 0:
                    self._publish_cloth(points=points_every and step % points_every == 0,
                                        markers=markers_every and step % markers_every == 0)
                if step % diag_every == 0:
                    self._publish_diagnostics()
                rtf = self._rtf
                if rtf != rtf0:
                    wall0, sim0, rtf0 = time.monotonic(), self.world.time, rtf
                if rtf > 0:
                    lag = time.monotonic() - (wall0 + (self.world.time - sim0) / rtf)
                    if lag < 0:
                        time.sleep(-lag)
                    elif lag > 0.25:  # cannot keep up: count it and re-anchor instead of bursting
                        with self._lock:
                            self.counts["overruns"] += 1
                        wall0, sim0 = time.monotonic(), self.world.time
                        if self._wall_clock:
                            self._origin += lag
        except Exception as err:  # a crash of the physics thread must be seen, not silently stop the clock
            if self._stop.is_set() or not rclpy.ok(context=self.context):
                return  # shutting down: publishers may already be gone
            self.get_logger().fatal(f"physics thread stopped: {err!r}")
            raise

    def _wait_for(self, ready, timeout: float, event: threading.Event | None = None, poll: float = 0.1) -> bool:
        """Wait until ``ready()`` (called under the lock) holds, for at most ``timeout`` s of wall time, woken by
        ``event`` or every ``poll`` s; False if the time ran out or the node stops."""
        deadline = time.monotonic() + timeout
        while True:
            if event is not None:
                event.clear()  # before the check: a message between the two still wakes the wait
            with self._lock:
                if ready():
                    return True
            remaining = deadline - time.monotonic()
            if remaining <= 0 or self._stop.is_set():
                return False
            if event is not None:
                event.wait(min(remaining, poll))
            else:
                time.sleep(min(remaining, poll))

    def _await_controllers(self) -> None:
        """Lock-step, after a /clock tick that passed a multiple of lock_step_period (the controllers' timers, made
        before the clock started, fire there): wait until an arm command arrives at this sim time, for at most
        lock_step_wait_wall of wall time (a dead controller must not stop the world)."""
        p = self.params
        tick = self._clock_ns() // int(round(p.lock_step_period * 1e9))
        if tick <= self._synced_tick:
            return
        self._synced_tick = tick
        now = self.world.time
        with self._lock:
            if self._lock_released:
                return
            arrived = self._arm.received >= now
            # the first command may take the controllers' start-up: wait longer for it
            wait = p.lock_step_wait_wall * (1 if self._commanded else FIRST_WAIT)
            if not arrived and not self._controllers_gone:
                self.counts["lock_step_waits"] += 1
        if not arrived:
            came = self._wait_for(lambda: self._controllers_gone or self._arm.received >= now, wait,
                                  self._arm_arrived)
            with self._lock:
                gone = self._controllers_gone and self._arm.received < now
                if gone:
                    self._end_without_controllers(wait)
                elif not came:
                    self._lock_released = True
                    self.counts["lock_step_timeouts"] += 1
            if gone:
                self.get_logger().info(f"the controllers left: running on without them from t = {now:.3f} s")
                return
            if not came:
                self.get_logger().warning(f"lock-step: no arm command for {wait:g} s of wall time: running on "
                                          "without the controllers", throttle_duration_sec=5.0)
                return
        self._await_base(now)

    def _await_base(self, now: float) -> None:
        """After this tick's arm command, its base command, for at most BASE_GRACE_WALL."""
        def ready():
            return not self._base_commanded or self._controllers_gone or self._base.received >= now
        if not self._wait_for(ready, BASE_GRACE_WALL, self._arm_arrived) and not self._stop.is_set():
            with self._lock:
                self._base_commanded = False  # until a base command comes again
                self.counts["base_late"] += 1

    def _clock_ns(self) -> int:
        return int(round(self.world.time * 1e9))

    def _step_once(self) -> None:
        now = self.world.time
        with self._lock:
            u_arm = self._command_now("arm", self._arm, now, self.params.arm_command_timeout)
            u_base = self._command_now("base", self._base, now, self.params.base_command_timeout)
            head = self._head_target
        self.world.step(u_arm, u_base[0], u_base[1], head)

    def _command_now(self, what: str, cmd: _Command, now: float, timeout: float) -> np.ndarray:
        """The command to apply at sim time ``now``: zero once it timed out in sim time, or once it went
        ``command_watchdog_wall`` of wall time without a new one (caller holds the lock)."""
        u, fresh = cmd.get(now, timeout)
        watchdog = self.params.command_watchdog_wall
        # a slow sim must not stretch a dead controller's last command (at RTF 0.1 the 0.2-s arm timeout is
        # 2 s of motion): the robot's own watchdogs count wall time
        if fresh and watchdog > 0 and cmd.wall_age() > watchdog:
            cmd.set(cmd.zero, -np.inf)  # stays stopped until the next command
            u, fresh = cmd.zero, False
            self.counts[f"{what}_watchdog_stops"] += 1
            self.get_logger().info(f"no {what} command for {watchdog:g} s of wall time: stopping the {what}")
        elif self._was_fresh[what] and not fresh:
            self.counts[f"{what}_timeouts"] += 1
            self.get_logger().info(f"{what} command timed out: stopping the {what}")
        self._was_fresh[what] = fresh
        return u

    # --- publishing (physics thread) --------------------------------------------------------------
    def _fault(self, what: str = "") -> bool:
        """Whether a sensor fault acts now (and, given a topic, whether it freezes that topic)."""
        p = self.params
        active = p.fault_duration > 0 and p.fault_start <= self.world.time < p.fault_start + p.fault_duration
        return active and (not what or what in self._frozen)

    def _publish_state(self) -> None:
        w = self.world
        stamp = self.stamp(w.time)
        joints = ros_io.joint_state_msg(bow.JOINT_STATE_NAMES, np.append(w.q, w.head_pan), np.append(w.qd, w.head_qd),
                                        stamp)
        odom = Odometry()
        odom.header.stamp = stamp
        odom.header.frame_id = bow.FRAME_ODOM
        odom.child_frame_id = bow.FRAME_BASE
        odom.pose.pose.position.x, odom.pose.pose.position.y = w.base.x, w.base.y
        odom.pose.pose.orientation.z = float(np.sin(w.base.theta / 2.0))
        odom.pose.pose.orientation.w = float(np.cos(w.base.theta / 2.0))
        odom.twist.twist.linear.x, odom.twist.twist.angular.z = w.base_twist
        # exact odometry: a tiny diagonal covariance, as simulators publish
        odom.pose.covariance[0] = odom.pose.covariance[7] = odom.pose.covariance[35] = 1e-9
        odom.twist.covariance[0] = odom.twist.covariance[35] = 1e-9
        delay = self.params.fault_state_delay if self._fault() else 0.0
        self._delayed.append((w.time + delay, joints, odom))
        while self._delayed and self._delayed[0][0] <= w.time + 1e-9:
            _, joints, odom = self._delayed.pop(0)
            if not self._fault(bow.JOINT_STATES.name):
                self.pub_joints.publish(joints)
            if not self._fault(bow.ODOM.name):
                self.pub_odom.publish(odom)

    def _expose(self, step: int) -> None:
        """A frame's exposure at this step: rendered here or by the render child, published camera_latency later."""
        if self._frame_due is not None:  # the previous frame must be out first: every frame, at exactly camera_rate
            self._deliver_frame(wait=True)
        self._render_start = time.perf_counter()
        self._exposure_stamp = self.stamp(self.world.time)
        if self.renderer is None:
            if self.scene is not None:
                self.scene.draw()
            self._rendered = (self.world.time, *self.world.render(self.camera))
            self._render_time = 0.9 * self._render_time + 0.1 * (time.perf_counter() - self._render_start)
        else:
            self.renderer.submit(snapshot(self.world, self.scene))
        self._frame_due = step + self._latency_steps
        if self._latency_steps == 0:
            self._deliver_frame(wait=self._lock_step)

    def _collect_render(self, wait: bool = False) -> None:
        """Take the render child's frame once it is done (every step, so that render_ms is the render's time)."""
        frame = self.renderer.result(wait)
        if frame is not None:
            self._rendered = frame
            self._render_time = 0.9 * self._render_time + 0.1 * (time.perf_counter() - self._render_start)

    def _deliver_frame(self, wait: bool) -> None:
        """Publish the frame in flight once rendered (with ``wait``, wait for the render); with the lock-step on
        the camera, then hold until the perception chain has answered it."""
        if self._rendered is None and self.renderer is not None:
            self._collect_render()
            if self._rendered is None and wait:
                with self._lock:
                    self.counts["camera_late"] += 1  # not rendered when due: the physics waits for it
                self._collect_render(wait=True)
        if self._rendered is None:
            return  # on a free-running clock a late frame goes out when it is done
        (_, rgb, depth), self._rendered, self._frame_due = self._rendered, None, None
        if not self._chain_checked:
            self._await_chain()
        with self._lock:  # before it goes out: its answer may come at once
            self._frame_ns = _ns(self._exposure_stamp)
        stamp = self._publish_frame(self._exposure_stamp, rgb, depth)
        if stamp is not None and self._await_answers:
            self._await_perception(_ns(stamp))

    def _await_chain(self) -> None:
        """Before the first frame with the lock-step on the camera: hold until the camera's topics have a reader
        and /robot/desired_hands a writer, for at most perception_wait_wall of wall time. A frame sent before
        discovery matched them is lost and its answer waited for in vain, so whether the first frame counted
        would depend on the machine."""
        self._chain_checked = True
        pubs = (self.pub_color_info, self.pub_color, self.pub_depth)

        def matched():
            return all(p.get_subscription_count() > 0 for p in pubs) and self._answer_sub.get_publisher_count() > 0
        if not self._wait_for(matched, self.params.perception_wait_wall, poll=0.005):
            self.get_logger().info("lock-step: no perception chain on the camera's topics: frames go out "
                                   "without waiting for an answer until one comes")
            with self._lock:
                self._answers_released = True
                self.counts["perception_timeouts"] += 1  # a wait in vain, as for an answer that never comes

    def _await_perception(self, stamp_ns: int) -> None:
        """Hold the simulation until /robot/desired_hands (or /human/no_hands, /robot/no_desired_hands) stamped
        ``stamp_ns`` or later arrives, for at most perception_wait_wall of wall time (a frame the chain drops, or a
        dead node, must not stop the world)."""
        with self._lock:
            if self._answers_released:
                return
        t0 = time.monotonic()
        answered = self._wait_for(lambda: self._controllers_gone or self._answer_ns >= stamp_ns,
                                  self.params.perception_wait_wall, self._answered)
        with self._lock:
            if self._controllers_gone and self._answer_ns < stamp_ns:
                self._end_without_controllers(self.params.perception_wait_wall)
                return
            self.counts["perception_waits"] += 1
            if not answered:
                self._answers_released = True
                self.counts["perception_timeouts"] += 1
        if answered:  # the chain's own time: a wait in vain says nothing of it
            self._perception_time = 0.9 * self._perception_time + 0.1 * (time.monotonic() - t0)

    def _publish_frame(self, stamp, rgb: np.ndarray, depth: np.ndarray):
        """Publish a frame with its exposure's ``stamp``; returns the stamp, or None if its images did not go out
        (a dropped or frozen frame)."""
        if self._fault() and self._fault_rng.random() < self.params.fault_camera_drop:
            return None  # a dropped frame
        c = self.camera
        info = ros_io.camera_info_msg(c.K, c.width, c.height, stamp, bow.FRAME_CAMERA_OPTICAL)
        # the camera_info first: a reader's first image pair then has its intrinsics
        for pub, topic, msg in ((self.pub_color_info, bow.COLOR_INFO, lambda: info),
                                (self.pub_depth_info, bow.DEPTH_INFO, lambda: info),
                                (self.pub_color, bow.COLOR_IMAGE, lambda: ros_io.image_msg(rgb, "rgb8", stamp,
                                                                                          bow.FRAME_CAMERA_OPTICAL)),
                                (self.pub_depth, bow.DEPTH_IMAGE, lambda: ros_io.image_msg(depth, "32FC1", stamp,
                                                                                          bow.FRAME_CAMERA_OPTICAL))):
            if not self._fault(topic.name):
                pub.publish(msg())
        frozen = {bow.COLOR_IMAGE.name, bow.DEPTH_IMAGE.name} & self._frozen
        return None if frozen and self._fault() else stamp

    def _publish_cloth(self, points: bool, markers: bool) -> None:
        sc, stamp = self.scene, self.stamp(self.world.time)
        person = PoseStamped(pose=ros_io.pose_msg([sc.person.x, sc.person.y, 0.0],
                                                  ros_io.yaw_quat_xyzw(sc.person.theta)))
        person.header.stamp, person.header.frame_id = stamp, bow.FRAME_ODOM
        self.pub_person.publish(person)
        hands = PoseArray(poses=[ros_io.pose_msg(h, ros_io.yaw_quat_xyzw(sc.person.theta)) for h in sc.hands])
        hands.header.stamp, hands.header.frame_id = stamp, bow.FRAME_ODOM
        self.pub_hands.publish(hands)
        if sc.sheet_failure is not None:
            return  # a diverged sheet is never published: /diagnostics says why
        p = sc.sheet.positions()
        s = sc.strain(p)
        msg = Vector3Stamped()
        msg.header.stamp, msg.header.frame_id = stamp, bow.FRAME_ODOM
        msg.vector.x, msg.vector.y, msg.vector.z = s.V, s.max_stretch, s.min_stretch
        self.pub_strain.publish(msg)  # ground truth: never frozen
        if points:
            self.pub_points.publish(ros_io.point_cloud_msg(p, stamp, bow.FRAME_ODOM, {"cost": s.node_cost}))
        if markers:
            self.pub_markers.publish(cloth_markers(sc.mesh, p, s.node_cost, stamp, bow.FRAME_ODOM))

    def _publish_diagnostics(self) -> None:
        with self._lock:
            counts = dict(self.counts)
        rejected = counts["arm_rejected"] + counts["base_rejected"]
        level = DiagnosticStatus.WARN if rejected else DiagnosticStatus.OK
        message = f"{rejected} commands rejected" if rejected else "running"
        if self.scene is not None:
            failure = self.scene.sheet_failure
            counts["sheet"] = "ok" if failure is None else "diverged"
            if failure is None:
                counts["strain_V"] = f"{self.scene.strain().V:.6f}"
            else:
                level, message = DiagnosticStatus.ERROR, f"not publishing the sheet: {failure}"
            counts["person_phase"] = self.scene.phase
        values = dict(counts, sim_time_s=f"{self.world.time:.3f}", step_ms=f"{self._step_time * 1e3:.3f}",
                      render_ms=f"{self._render_time * 1e3:.2f}",
                      perception_hold_ms=f"{self._perception_time * 1e3:.2f}", real_time_factor=f"{self._rtf:g}",
                      clock=self.params.clock, clock_origin=f"{self._origin0:.9f}")
        self.pub_diag.publish(ros_io.status_msg(f"{self.get_name()}: fake BOW", "bow_sim_bridge", level, message,
                                                values, self.stamp(self.world.time)))


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def main(args=None) -> int:
    """``ros2 run bow_sim_bridge fake_bow`` / ``bow-fake-bow``."""
    return run(FakeBow, "fake_bow", args)


if __name__ == "__main__":
    sys.exit(main())
