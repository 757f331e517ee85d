"""The Kinect v2 on the physical BOW, through the lab's ``sensors.kinect2`` host, as the fake BOW's camera speaks.

Polls the host's current colour and depth images at ``rate`` and publishes ``/head_camera/color/*`` (``rgb8``,
undistorted) and ``/head_camera/depth/*`` (``32FC1`` metres, registered to the colour image: the same ideal
pinhole camera, same stamp), both decimated and cropped to the configured size, in ``head_camera_optical_frame``.
Depth registration uses iai_kinect2-format calibration files (:mod:`~bow_robot_bridge.registration`); without
them, a Kinect v2's nominal values (diagnostics say so: calibrate before trusting positions).

The host stamps nothing, so images are stamped when their fetch began; a pair that took longer than
``max_image_age`` to fetch is not published, and a depth frame identical to the previous one (a real sensor's
never is) is taken for a frozen host and dropped.

    ros2 run bow_robot_bridge kinect --ros-args --params-file config/kinect.yaml
"""
from __future__ import annotations

import math
import sys
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.node_main import run
from bow_cloth_control.node_params import Param, ParameterError, declare_all, guard_updates, params_dataclass
from bow_robot_bridge import registration, robdef
from bow_robot_bridge.registration import (
    ColorUndistortion,
    KinectCalibration,
    Registration,
    nominal_calibration,
    output_camera,
)
from bow_robot_bridge.service_link import RRN, ServiceLink, ensure_client_node, link_backoff, link_params
from bow_robot_bridge.wall_clock import require_wall_clock, wall_clock_kwargs

SCHEMA = [
    Param("kinect_url", "tcp://localhost:8888/sensors.kinect2/Kinect", "URL of the lab's Kinect v2 host"),
    Param("calibration_dir", "", "folder with iai_kinect2's calib_color.yaml, calib_ir.yaml, calib_pose.yaml (and "
          "calib_depth.yaml); empty: a Kinect v2's nominal values (uncalibrated)"),
    Param("rate", 15.0, "rate the host is polled at (the hand extraction's camera rate)", "Hz", 0.5, 30.0),
    Param("decimation", 4, "publish every n-th pixel of the colour camera (4: 480 x 270 from 1080p)", "", 1, 16),
    Param("crop", [0.0, 0.0, 0.0, 0.0], "x0, y0, width, height of the published image in the decimated one; "
          "width 0: no crop", "px", 0.0, 4096.0, length=4),
    Param("color_order", "bgra", "channel order of the host's colour data (the Kinect SDK's: bgra)",
          choices=("bgra", "rgba", "bgr", "rgb")),
    Param("mirrored", True, "the host's images are mirrored left-right (the Kinect SDK's are): flip them back"),
    Param("depth_min", 0.5, "nearer depth is -inf (REP-118)", "m", 0.0, 100.0),
    Param("depth_max", 4.5, "farther depth is +inf (REP-118)", "m", 0.01, 100.0),
    Param("max_image_age", 0.2, "a colour and depth pair that took longer to fetch is not published", "s",
          0.01, 5.0),
    *link_params(1.0),
    Param("diagnostics_period", 1.0, "period of /diagnostics", "s", 0.05, 60.0),
]
KinectParams = params_dataclass("KinectParams", SCHEMA)


def _enable_colour_and_depth(client) -> None:
    s = RRN.NewStructure("sensors.kinect2.KinectMultiSource")
    s.Color, s.Depth, s.Infrared, s.Body, s.BodyIndex, s.LongExposureInfrared = 1, 1, 0, 0, 0, 0
    client.EnableSensors(s)


class KinectBridge(Node):
    """The node; its I/O thread (polling the host, registering, publishing) starts with it and stops in
    :meth:`destroy_node`."""

    link_class = ServiceLink  # how it reaches the host (the tests put hosts that misbehave behind it)

    def __init__(self, *, context=None, node_name: str = "kinect", **kwargs):
        super().__init__(node_name, context=context, **wall_clock_kwargs(kwargs))
        p = self.params = KinectParams(**declare_all(self, SCHEMA))
        guard_updates(self, SCHEMA)
        require_wall_clock(self)
        if p.depth_min >= p.depth_max:
            raise ParameterError(f"parameter 'depth_min' = {p.depth_min} must be below depth_max = {p.depth_max}")
        try:
            self.calib = KinectCalibration.load(p.calibration_dir) if p.calibration_dir else nominal_calibration()
        except ValueError as err:
            raise ParameterError(f"parameter 'calibration_dir': {err}") from None
        crop = tuple(int(c) for c in p.crop) if p.crop[2] > 0 and p.crop[3] > 0 else None
        self.camera = output_camera(self.calib, p.decimation, crop)
        w, h = self.camera.size
        if crop is not None:
            full = output_camera(self.calib, p.decimation).size
            if crop[0] + crop[2] > full[0] or crop[1] + crop[3] > full[1]:
                raise ParameterError(f"parameter 'crop' = {list(crop)} leaves the {full[0]} x {full[1]} image")
        self.undistort = ColorUndistortion(self.calib.color, self.camera, mirrored=p.mirrored)
        self.register = Registration(self.calib, self.camera)
        registration.warm_up()
        ensure_client_node(p.request_timeout)
        self.link = self.link_class(p.kinect_url, (robdef.KINECT2,), "Kinect", self.get_logger().warning,
                                link_backoff(p), on_connect=_enable_colour_and_depth)
        self.counts = {"published": 0, "stale": 0, "repeated_frames": 0, "bad_frames": 0}
        self.last_problem = ""
        self._last_depth: bytes | None = None
        self._fetch_time = self._work_time = 0.0
        self._announce = True  # not streaming yet, or the host was lost: say so when the first frame is out
        # the I/O thread and the timer both publish the status: each reads the link and publishes under the lock,
        # so the last status out is never one read before the other thread's change
        self._diag_lock = threading.Lock()

        def pub(topic):
            return self.create_publisher(ros_io.msg_class(topic), topic.relative, ros_io.qos(topic))
        self.pub_color, self.pub_color_info = pub(bow.COLOR_IMAGE), pub(bow.COLOR_INFO)
        self.pub_depth, self.pub_depth_info = pub(bow.DEPTH_IMAGE), pub(bow.DEPTH_INFO)
        self.pub_diag = pub(bow.DIAGNOSTICS)
        self.create_timer(p.diagnostics_period, self._publish_diagnostics)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="kinect_io", daemon=True)
        self._thread.start()
        self.get_logger().info(f"Kinect bridge: {p.kinect_url} at {p.rate:g} Hz, {w} x {h} images, "
                               + (f"calibration {p.calibration_dir}" if p.calibration_dir else
                                  "NOMINAL calibration (uncalibrated)"))

    def _loop(self) -> None:
        period = 1.0 / self.params.rate
        next_tick = time.monotonic()
        while not self._stop.is_set():
            try:
                self._tick()
            except Exception as err:  # noqa: BLE001 - a bug in one frame must not end the camera
                self._drop("bad_frames", f"{type(err).__name__}: {err}")
            next_tick = max(next_tick + period, time.monotonic() - period)
            self._stop.wait(max(0.0, next_tick - time.monotonic()))

    def _tick(self) -> None:
        kinect = self.link.client()
        if kinect is None:
            return
        t0 = time.time()
        try:
            color = kinect.getCurrentColorImage()
            depth = kinect.getCurrentDepthImage()
        except Exception as err:  # noqa: BLE001 - RR raises its own types
            self.link.lost(err)
            self._announce = True
            return self._publish_diagnostics()  # now, not at the next period: the controllers hold on it
        t1 = time.time()
        self._fetch_time = 0.9 * self._fetch_time + 0.1 * (t1 - t0)
        if t1 - t0 > self.params.max_image_age:
            return self._drop("stale", f"the pair took {t1 - t0:.3f} s to fetch")
        try:
            raw, depth_mm = self._arrays(color, depth)
        except ValueError as err:
            return self._drop("bad_frames", str(err))
        depth_bytes = depth_mm.tobytes()
        if depth_bytes == self._last_depth:
            return self._drop("repeated_frames", "the depth frame repeats the last one: the host is frozen")
        self._last_depth = depth_bytes
        self._publish(raw, depth_mm, ros_io.time_msg(t0))
        if self._announce:  # streaming (again): said at once, so the controllers need not wait a period
            self._announce = False
            self._publish_diagnostics()
        self._work_time = 0.9 * self._work_time + 0.1 * (time.time() - t1)

    def _drop(self, what: str, why: str) -> None:
        self.counts[what] += 1
        self.last_problem = why
        self.get_logger().warning(f"Kinect frame not published: {why}", throttle_duration_sec=2.0)

    def _arrays(self, color, depth) -> tuple[np.ndarray, np.ndarray]:
        """(colour (H, W, channels) uint8 in the host's order and mirroring, depth (h, w) uint16 [mm] un-mirrored);
        ValueError if the sizes are not the calibration's or the data does not fill them."""
        cw, ch = self.calib.color.size
        dw, dh = self.calib.depth.size
        if (color.width, color.height) != (cw, ch) or (depth.width, depth.height) != (dw, dh):
            raise ValueError(f"images {color.width} x {color.height} and {depth.width} x {depth.height}; the "
                             f"calibration is for {cw} x {ch} and {dw} x {dh}")
        order = self.params.color_order
        n = len(order)
        data = np.asarray(color.data, dtype=np.uint8)
        if color.channels != n or data.size != cw * ch * n:
            raise ValueError(f"colour: {color.channels} channels, {data.size} bytes; expected {order} of "
                             f"{cw} x {ch}")
        d = np.asarray(depth.data, dtype=np.uint16)
        if d.size != dw * dh:
            raise ValueError(f"depth: {d.size} values, expected {dw} x {dh}")
        img, d = data.reshape(ch, cw, n), d.reshape(dh, dw)
        if self.params.mirrored:  # the colour's flip is in its remap; the depth's is a 0.2-MB copy
            d = np.ascontiguousarray(d[:, ::-1])
        return img, d

    def _publish(self, raw: np.ndarray, depth_mm: np.ndarray, stamp) -> None:
        p = self.params
        order = p.color_order  # the channels picked after the remap: on the small image, not the 1080p one
        color = np.ascontiguousarray(self.undistort(raw)[:, :, [order.index(ch) for ch in "rgb"]])
        metres = (depth_mm.astype(np.float64) + self.calib.depth_shift_mm) / 1000.0
        metres[depth_mm == 0] = np.nan  # the Kinect's "no return"
        z = self.register(metres)
        z[z < p.depth_min] = -math.inf
        z[z > p.depth_max] = math.inf
        w, h = self.camera.size
        frame = bow.FRAME_CAMERA_OPTICAL
        self.pub_color.publish(ros_io.image_msg(color, "rgb8", stamp, frame))
        self.pub_color_info.publish(ros_io.camera_info_msg(self.camera.K, w, h, stamp, frame))
        self.pub_depth.publish(ros_io.image_msg(z.astype(np.float32), "32FC1", stamp, frame))
        self.pub_depth_info.publish(ros_io.camera_info_msg(self.camera.K, w, h, stamp, frame))
        self.counts["published"] += 1

    def destroy_node(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0 + 2 * self.params.request_timeout)
        self.link.close()
        super().destroy_node()

    def _publish_diagnostics(self) -> None:
        with self._diag_lock:
            self._publish_status()

    def _publish_status(self) -> None:
        if not self.link.connected:
            level, message = DiagnosticStatus.ERROR, self.link.error
        elif not self.params.calibration_dir:
            level, message = DiagnosticStatus.WARN, "nominal calibration: calibrate before trusting positions"
        else:
            level, message = DiagnosticStatus.OK, "streaming"
        values = dict(self.counts, kinect_url=self.link.url, connects=self.link.connects,
                      connect_failures=self.link.failures, last_problem=self.last_problem,
                      calibration=self.params.calibration_dir or "nominal",
                      fetch_ms=f"{self._fetch_time * 1e3:.1f}", work_ms=f"{self._work_time * 1e3:.1f}")
        self.pub_diag.publish(ros_io.status_msg(f"{self.get_name()}: Kinect bridge", "kinect2", level, message,
                                                values, self.get_clock().now().to_msg()))


def main(args=None) -> int:
    """``ros2 run bow_robot_bridge kinect`` / ``bow-robot-kinect``."""
    return run(KinectBridge, "kinect", args)


if __name__ == "__main__":
    sys.exit(main())
