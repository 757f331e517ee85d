"""The hand-extraction node: head RGB-D images -> the person's hands and task frame psi_H (eq. 1).

Subscribes to the colour and depth images and the colour ``CameraInfo`` (approximate time alignment:
pairs whose stamps differ by at most ``sync_slop``), ``/odom`` and ``/joint_states`` (camera pose =
odom x URDF head mount at ``head_pan``). Publishes, stamped with the image time, in ``odom``:

- ``/human/hands``  geometry_msgs/PoseArray: poses[0] left, poses[1] right (while both are tracked, or one is and
  both were seen within ``pair_timeout``: the hidden hand keeps its last offset from the other, turned at the
  offset's yaw rate over the last ``pair_turn_window``; :mod:`pairing`)
- ``/human/task_frame``  geometry_msgs/PoseStamped: p and q of eq. 1 (w = |left - right|)
- ``/human/no_hands``  std_msgs/Header (in the optical frame): a pair that gave neither of the two
- ``/diagnostics``  detection rate, latency, dropouts, rejected input

Images and camera_info must be in ``head_camera_optical_frame`` (the frame whose pose the URDF head mount
gives); others are rejected and counted as ``wrong_frame``. An image dropped without a partner within
``sync_slop`` is counted as ``unpaired``. Images that arrive before the first camera_info wait for it (up to
eight of each: the executor may take the three topics of one frame in any order).

    ros2 run bow_cloth_perception hand_extraction --ros-args --params-file config/hand_extraction.yaml
"""
from __future__ import annotations

import sys
import time
from collections import deque
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseArray, PoseStamped
from rclpy.node import Node
from std_msgs.msg import Header

from bow_cloth_control import cdr, ros_io
from bow_cloth_control import interface as bow
from bow_cloth_control.kinematics import HeadCamera, planar_transform
from bow_cloth_control.node_main import run
from bow_cloth_control.node_params import Param, ParameterError, declare_all, guard_updates
from bow_cloth_control.robot_model import URDF_PARAM, RobotModel
from bow_cloth_control.robot_state import planar_odom
from bow_cloth_control.task_frame import TaskFrameError, load_kernels, task_frame
from bow_cloth_perception.hands import DetectorParams, GloveColour, detect_hands
from bow_cloth_perception.pairing import HandPair
from bow_cloth_perception.tracking import HandTrack, TrackerParams

COLOUR_ENCODINGS = ("rgb8", "bgr8")
DEPTH_ENCODINGS = ("32FC1", "16UC1")

SCHEMA = (
    URDF_PARAM,
    Param("left_hsv_low", [45.0, 120.0, 40.0], "left glove: lower HSV bound (OpenCV: H 0-179, S, V 0-255)", "",
          0.0, 255.0, length=3),
    Param("left_hsv_high", [85.0, 255.0, 255.0], "left glove: upper HSV bound", "", 0.0, 255.0, length=3),
    Param("right_hsv_low", [135.0, 120.0, 40.0], "right glove: lower HSV bound", "", 0.0, 255.0, length=3),
    Param("right_hsv_high", [160.0, 255.0, 255.0], "right glove: upper HSV bound", "", 0.0, 255.0, length=3),
    Param("glove_radius", 0.045, "radius of a glove (sphere fit)", "m", 0.005, 0.2),
    Param("min_pixels", 12, "smallest glove blob", "px", 1, 100000),
    Param("depth_min", 0.4, "nearest valid depth", "m", 0.0, 20.0),
    Param("depth_max", 4.0, "farthest valid depth", "m", 0.1, 20.0),
    Param("sync_slop", 0.02, "largest stamp difference of a colour/depth pair", "s", 0.0, 1.0),
    Param("max_dropout", 0.5, "a hand unseen this long is lost", "s", 0.0, 10.0),
    Param("pair_timeout", 3.0, "a hidden hand is placed at its last seen offset from the other for this long "
          "after both were last measured; 0: off", "s", 0.0, 30.0),
    Param("pair_turn_window", 1.0, "that offset keeps turning at its yaw rate fitted over this much of the "
          "time both were seen; 0: kept fixed", "s", 0.0, 10.0),
    Param("gate", 0.3, "a measurement this far from the prediction is an outlier", "m", 0.01, 10.0),
    Param("measurement_noise", 0.005, "position noise of a detection", "m", 1e-5, 1.0),
    Param("accel_noise", 2.0, "hand acceleration noise of the constant-velocity model", "m/s^2", 1e-3, 100.0),
    Param("state_timeout", 0.5, "odom/joint_states older than this (vs the image) are not trusted", "s",
          0.001, 10.0),
    Param("diagnostics_period", 1.0, "period of /diagnostics", "s", 0.05, 60.0),
)


@dataclass(frozen=True)
class HandExtractionParams:
    urdf_path: str
    left_hsv_low: list
    left_hsv_high: list
    right_hsv_low: list
    right_hsv_high: list
    glove_radius: float
    min_pixels: int
    depth_min: float
    depth_max: float
    sync_slop: float
    max_dropout: float
    pair_timeout: float
    pair_turn_window: float
    gate: float
    measurement_noise: float
    accel_noise: float
    state_timeout: float
    diagnostics_period: float

    def detector(self) -> DetectorParams:
        def i(v):
            return tuple(int(round(x)) for x in v)
        return DetectorParams(GloveColour("left", i(self.left_hsv_low), i(self.left_hsv_high)),
                              GloveColour("right", i(self.right_hsv_low), i(self.right_hsv_high)),
                              self.glove_radius, self.min_pixels, depth_min=self.depth_min, depth_max=self.depth_max)

    def tracker(self) -> TrackerParams:
        return TrackerParams(self.accel_noise, self.measurement_noise, self.max_dropout, self.gate)


def depth_in_metres(msg) -> np.ndarray:
    """Metric depth (H, W) float32 from a 32FC1 [m] or 16UC1 [mm, 0 = no return] image."""
    d = ros_io.image_from_msg(msg, accept=DEPTH_ENCODINGS)
    if msg.encoding == "16UC1":
        out = d.astype(np.float32) * 1e-3
        out[d == 0] = np.nan
        return out
    return d


class PoseHistory:
    """A short history of stamped values; ``at(t)`` interpolates (Pose2D-like tuples: x, y, theta)."""

    def __init__(self, length: int = 400):
        self.items = deque(maxlen=length)

    def add(self, t: float, value: tuple) -> None:
        if self.items and t < self.items[-1][0]:
            self.items.clear()  # time went backwards (sim restarted)
        self.items.append((t, value))

    def at(self, t: float, max_age: float):
        """Interpolated value at ``t`` or None when no sample lies within ``max_age`` of it."""
        if not self.items:
            return None
        times = [s for s, _ in self.items]
        k = int(np.searchsorted(times, t))
        if k == 0:
            s, v = self.items[0]
            return v if s - t <= max_age else None
        if k == len(times):
            s, v = self.items[-1]
            return v if t - s <= max_age else None
        (s0, v0), (s1, v1) = self.items[k - 1], self.items[k]
        a = (t - s0) / (s1 - s0) if s1 > s0 else 0.0
        out = [x0 + a * (x1 - x0) for x0, x1 in zip(v0, v1)]
        if len(v0) == 3:  # heading: interpolate on the circle
            out[2] = v0[2] + a * float(np.arctan2(np.sin(v1[2] - v0[2]), np.cos(v1[2] - v0[2])))
        return tuple(out)


class HandExtraction(Node):
    def __init__(self, *, context=None, node_name: str = "hand_extraction", **kwargs):
        super().__init__(node_name, context=context, **kwargs)
        self.params = HandExtractionParams(**declare_all(self, SCHEMA))
        load_kernels()  # now, not on the first message
        p = self.params
        for side in ("left", "right"):
            lo, hi = getattr(p, f"{side}_hsv_low"), getattr(p, f"{side}_hsv_high")
            if lo[0] > 179 or hi[0] > 179:
                raise ParameterError(f"parameter '{side}_hsv_low/high': hue is 0..179 in OpenCV")
            if any(a > b for a, b in zip(lo[1:], hi[1:])):
                raise ParameterError(f"parameter '{side}_hsv_low' must not exceed '{side}_hsv_high' in S and V")
        if p.depth_min >= p.depth_max:
            raise ParameterError(f"parameter 'depth_min' = {p.depth_min} must be below depth_max = {p.depth_max}")
        guard_updates(self, SCHEMA)
        self.detector = p.detector()
        self.tracks = {"left": HandTrack(p.tracker()), "right": HandTrack(p.tracker())}
        self.model = RobotModel(self, p.urdf_path, self._build_camera)
        self._build_camera(self.model.file)
        self.odom = PoseHistory()
        self.head_pan = PoseHistory()
        self._colour, self._depth = deque(maxlen=8), deque(maxlen=8)
        self._info = None
        self.pair = HandPair(p.pair_timeout, p.pair_turn_window)
        self.counts = {"paired": 0, "frames": 0, "detected_left": 0, "detected_right": 0, "published": 0, "rejected": 0,
                       "no_robot_state": 0, "wrong_frame": 0, "unpaired": 0, "no_hands": 0}
        self.last_reason = ""
        self._latency = deque(maxlen=100)  # wall time from image arrival to publication [s]
        self._process = deque(maxlen=100)

        def sub(topic, cb, raw=False):
            return self.create_subscription(ros_io.msg_class(topic), topic.relative, cb, ros_io.qos(topic), raw=raw)
        sub(bow.COLOR_IMAGE, lambda m: self._on_image(self._colour, m, COLOUR_ENCODINGS, "colour image"))
        sub(bow.DEPTH_IMAGE, lambda m: self._on_image(self._depth, m, DEPTH_ENCODINGS, "depth image"))
        sub(bow.COLOR_INFO, self._on_info)
        sub(bow.ODOM, self._on_odom, raw=True)  # 120 Hz each: read from the bytes (bow_cloth_control.cdr)
        sub(bow.JOINT_STATES, self._on_joints, raw=True)
        def pub(topic):
            return self.create_publisher(ros_io.msg_class(topic), topic.relative, ros_io.qos(topic))
        self.pub_hands = pub(bow.HUMAN_HANDS)
        self.pub_no_hands = pub(bow.NO_HANDS)
        self.pub_frame = pub(bow.HUMAN_TASK_FRAME)
        self.pub_diag = pub(bow.DIAGNOSTICS)
        self.create_timer(p.diagnostics_period, self._publish_diagnostics)
        self.get_logger().info(f"hand extraction: gloves {p.left_hsv_low}-{p.left_hsv_high} (left), "
                               f"{p.right_hsv_low}-{p.right_hsv_high} (right), radius {p.glove_radius} m")

    # --- inputs -----------------------------------------------------------------------------------
    def _build_camera(self, urdf_file: str) -> None:
        """The head camera's pose as a function of the pan, from the robot model in ``urdf_file``."""
        self.camera = HeadCamera(urdf_file)

    def _reject(self, reason: str) -> bool:
        """Count and log a rejection; False (what the frame it ends gave: no hands)."""
        self.counts["rejected"] += 1
        self.last_reason = reason
        self.get_logger().warning(reason, throttle_duration_sec=2.0)
        return False

    def _in_camera_frame(self, msg, what: str) -> bool:
        """Whether ``msg`` is in the camera's optical frame; else rejected and counted as ``wrong_frame``."""
        try:
            ros_io.require_frame(msg, bow.FRAME_CAMERA_OPTICAL, what)
        except ros_io.WrongFrame as err:
            self.counts["wrong_frame"] += 1
            self._reject(f"{what} rejected: {err}")
            return False
        return True

    def _on_info(self, msg) -> None:
        if not self._in_camera_frame(msg, "camera_info"):
            return  # the last good camera_info stays
        try:
            ros_io.intrinsics_from_msg(msg)
        except ros_io.RejectedInput as err:
            return self._reject(f"camera_info rejected: {err}")
        first, self._info = self._info is None, msg
        if first:
            self._match()  # images that came before the first camera_info waited for it

    def _on_odom(self, data: bytes) -> None:
        try:
            stamp, pose = planar_odom(data)
        except ros_io.RejectedInput as err:
            return self._reject(str(err))
        self.odom.add(stamp, pose)

    def _on_joints(self, data: bytes) -> None:
        try:
            msg = cdr.joint_state(data)
            q, _ = ros_io.joint_positions_from_msg(msg, (bow.HEAD_JOINT,))
        except (cdr.CdrError, ros_io.RejectedInput) as err:
            return self._reject(f"joint_states rejected: {err}")
        self.head_pan.add(msg.stamp, (float(q[0]),))

    def _on_image(self, queue, msg, accept, what: str) -> None:
        # checked on arrival (a view, no copy): an image that never finds its pair must still be rejected
        if not self._in_camera_frame(msg, what):
            return
        try:
            ros_io.image_from_msg(msg, accept=accept)
        except ros_io.RejectedInput as err:
            return self._reject(f"image rejected: {err}")
        if len(queue) == queue.maxlen:
            self._count_unpaired(1)  # the oldest falls out of the queue without a partner
        queue.append((ros_io.time_from_msg(msg.header.stamp), time.monotonic(), msg))
        self._match()

    def _match(self) -> None:
        """Process the newest colour/depth pair within ``sync_slop``; drop what is older (counted unpaired).
        Until a camera_info has come the images wait (the camera's topics need not arrive in their order)."""
        if self._info is None:
            return
        slop = self.params.sync_slop
        for tc, wall, colour in reversed(self._colour):
            for td, _, depth in reversed(self._depth):
                if abs(tc - td) <= slop + 1e-9:
                    colours = deque([x for x in self._colour if x[0] > tc], maxlen=8)
                    depths = deque([x for x in self._depth if x[0] > td], maxlen=8)
                    self._count_unpaired(len(self._colour) - len(colours) + len(self._depth) - len(depths) - 2)
                    self._colour, self._depth = colours, depths
                    return self._process_pair(tc, wall, colour, depth)

    def _count_unpaired(self, n: int) -> None:
        if n > 0:
            self.counts["unpaired"] += n
            self.get_logger().warning(f"{self.counts['unpaired']} images dropped without a colour/depth partner "
                                      f"within sync_slop ({self.params.sync_slop} s)", throttle_duration_sec=5.0)

    # --- processing -------------------------------------------------------------------------------
    def _process_pair(self, t: float, wall: float, colour_msg, depth_msg) -> None:
        """A matched pair (the colour image's stamp ``t`` [s], its arrival ``wall`` [s, monotonic]): its hands on
        /human/hands, or its stamp on /human/no_hands (a frame the gloves were not found in, or a rejected one, is
        done too)."""
        if not self._extract(t, wall, colour_msg, depth_msg):
            self.pub_no_hands.publish(Header(stamp=colour_msg.header.stamp, frame_id=colour_msg.header.frame_id))
            self.counts["no_hands"] += 1

    def _extract(self, t: float, wall: float, colour_msg, depth_msg) -> bool:
        """The pair's hands (``t``, ``wall`` as for :meth:`_process_pair`), published; False if it gave none."""
        t0 = time.perf_counter()
        self.counts["frames"] += 1
        try:
            rgb = ros_io.image_from_msg(colour_msg, accept=COLOUR_ENCODINGS)
            depth = depth_in_metres(depth_msg)
        except ros_io.RejectedInput as err:
            return self._reject(f"image rejected: {err}")
        if rgb.shape[:2] != depth.shape:
            return self._reject(f"colour {rgb.shape[1]}x{rgb.shape[0]} and depth {depth.shape[1]}x{depth.shape[0]} "
                                "sizes differ (depth must be registered to colour)")
        info = self._info
        if (info.width, info.height) != (rgb.shape[1], rgb.shape[0]):
            return self._reject(f"no camera_info of the image's size: camera_info {info.width}x{info.height}, "
                                f"image {rgb.shape[1]}x{rgb.shape[0]}")
        if colour_msg.encoding == "bgr8":
            rgb = rgb[:, :, ::-1]
        base = self.odom.at(t, self.params.state_timeout)
        pan = self.head_pan.at(t, self.params.state_timeout)
        if base is None or pan is None:
            self.counts["no_robot_state"] += 1
            return self._reject("no odom/joint_states near the image time: camera pose unknown")
        T_odom_cam = planar_transform(*base) @ self.camera.T_base_camera(pan[0])
        observations = detect_hands(np.ascontiguousarray(rgb), depth, ros_io.intrinsics_from_msg(info), self.detector)
        for side, obs in zip(("left", "right"), observations):
            track = self.tracks[side]
            if obs.valid:
                self.counts[f"detected_{side}"] += 1
                track.update(t, T_odom_cam[:3, :3] @ obs.position + T_odom_cam[:3, 3], obs.confidence)
            else:
                self.last_reason = obs.reason
                track.predict(t)
        self._process.append(time.perf_counter() - t0)
        left, right = self.tracks["left"].estimate(), self.tracks["right"].estimate()
        p_left, p_right = (None if e is None else e.position for e in (left, right))
        if p_left is not None and p_right is not None and not (left.bridged or right.bridged):
            self.pair.both_seen(t, p_left, p_right)
        elif (placed := self.pair.place(t, p_left, p_right)) is not None:
            # one glove hidden (an arm in front of it): the person holds the sheet with a steady grip
            p_left, p_right = placed
            self.counts["paired"] += 1
        if p_left is None or p_right is None:
            return False
        try:
            frame = task_frame(p_left, p_right)
        except TaskFrameError as err:
            return self._reject(f"no task frame: {err}")
        stamp = colour_msg.header.stamp
        hands = PoseArray(poses=[ros_io.pose_msg(p_left), ros_io.pose_msg(p_right)])
        hands.header.stamp, hands.header.frame_id = stamp, bow.FRAME_ODOM
        q = frame.quat_wxyz
        pose = PoseStamped(pose=ros_io.pose_msg(frame.p, (q[1], q[2], q[3], q[0])))
        pose.header.stamp, pose.header.frame_id = stamp, bow.FRAME_ODOM
        self.pub_hands.publish(hands)
        self.pub_frame.publish(pose)
        self.counts["published"] += 1
        self._latency.append(time.monotonic() - wall)
        return True

    def _publish_diagnostics(self) -> None:
        c = self.counts
        frames = max(c["frames"], 1)
        lost = [s for s, tr in self.tracks.items() if not tr.tracking]
        if c["frames"] == 0:
            level, message = DiagnosticStatus.WARN, "no images"
        elif lost:
            level, message = DiagnosticStatus.WARN, f"hand lost: {', '.join(lost)} ({self.last_reason})"
        else:
            level, message = DiagnosticStatus.OK, "tracking both hands"
        def ms(xs):
            return f"{np.median(xs) * 1e3:.2f}" if xs else "nan"
        values = dict(c, detection_rate_left=f"{c['detected_left'] / frames:.3f}",
                      detection_rate_right=f"{c['detected_right'] / frames:.3f}",
                      latency_ms_median=ms(self._latency), processing_ms_median=ms(self._process),
                      dropouts_left=self.tracks["left"].losses, dropouts_right=self.tracks["right"].losses,
                      outliers=self.tracks["left"].outliers + self.tracks["right"].outliers,
                      last_reason=self.last_reason, robot_model=self.model.source,
                      robot_description_rejected=self.model.rejected)
        self.pub_diag.publish(ros_io.status_msg(f"{self.get_name()}: hand extraction", "head_camera", level, message,
                                                values, self.get_clock().now().to_msg()))


def main(args=None) -> int:
    """``ros2 run bow_cloth_perception hand_extraction`` / ``bow-hand-extraction``."""
    return run(HandExtraction, "hand_extraction", args)


if __name__ == "__main__":
    sys.exit(main())
