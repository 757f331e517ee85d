"""A stand-in of the lab's Kinect v2 host (``sensors.kinect2``, object ``Kinect``) with a known calibration.

It serves, as the Kinect SDK delivers them (mirrored left-right), a colour image (1920 x 1080, 4 channels B G R A)
and a depth image (512 x 424, uint16 millimetres along the depth camera's axis, 0 where there is no return) of a
scene whose
geometry is known exactly: a plane 1.5 m ahead, tilted, textured with a checkerboard, and a coloured disc on it.
The depth camera sits 5.2 cm beside the colour camera, both with lens distortion, as a Kinect v2's do; each
depth frame carries new sensor noise (a real one never repeats a frame exactly).
"""
from __future__ import annotations

import threading

import numpy as np
import RobotRaconteur as RR

from bow_robot_bridge.registration import KinectCalibration, nominal_calibration, pixel_rays

RRN = RR.RobotRaconteurNode.s


class PlaneScene:
    """The plane n . p = d in the colour camera's frame, with a disc of ``disc_rgb`` around ``disc_center``."""

    def __init__(self, calib: KinectCalibration, distance: float = 1.5, tilt_deg: float = 25.0):
        self.calib = calib
        a = np.radians(tilt_deg)
        self.n = np.array([np.sin(a), 0.0, np.cos(a)])  # turned about the camera's y axis
        self.d = distance * self.n[2]  # the plane meets the optical axis at ``distance``
        self.disc_center = np.array([0.1, 0.05, 0.0])
        self.disc_center[2] = (self.d - self.n[:2] @ self.disc_center[:2]) / self.n[2]
        self.disc_radius, self.disc_rgb = 0.06, (40, 190, 50)

    def depth_along(self, rays_c: np.ndarray) -> np.ndarray:
        """z of the plane along colour-frame rays (n, 3) with z = 1."""
        return self.d / (rays_c @ self.n)

    def depth_mm(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """The depth camera's image (424, 512) uint16 [mm]: the plane's z in the depth frame, plus noise."""
        z = self._depth_m if hasattr(self, "_depth_m") else self._depth()
        if rng is not None:
            z = z + rng.normal(0.0, 0.0003, z.shape)  # well below the 1-mm step
        return np.rint(z * 1000.0).astype(np.uint16)

    def _depth(self) -> np.ndarray:
        c = self.calib
        w, h = c.depth.size
        rays = pixel_rays(c.depth)
        # n . (R z r + t) = d
        self._depth_m = ((self.d - self.n @ c.t) / ((rays @ c.R.T) @ self.n)).reshape(h, w)
        return self._depth_m

    def color_bgra(self) -> np.ndarray:
        """The colour camera's image (1080, 1920, 4) uint8: a 5-cm checkerboard on the plane, and the disc."""
        c = self.calib
        w, h = c.color.size
        rays = pixel_rays(c.color)
        p = rays * self.depth_along(rays)[:, None]
        checker = ((np.floor(p[:, 0] / 0.05) + np.floor(p[:, 1] / 0.05)) % 2).astype(np.uint8)
        img = np.where(checker[:, None] == 1, 200, 90).astype(np.uint8).repeat(3, axis=1)
        disc = np.linalg.norm(p - self.disc_center, axis=1) < self.disc_radius
        img[disc] = self.disc_rgb[::-1]  # B G R
        out = np.concatenate([img, np.full((len(img), 1), 255, np.uint8)], axis=1)
        return out.reshape(h, w, 4)


class RecordedScene:
    """Frames from a file (``color_bgra`` (H, W, 4) uint8, ``depth_mm`` (h, w) uint16), with ``calib`` the
    calibration they were made with: served again and again, each depth frame with +-1 mm of fresh noise."""

    def __init__(self, path, calib: KinectCalibration):
        with np.load(path) as f:
            self._color, self._depth = f["color_bgra"], f["depth_mm"]
        self.calib = calib
        if (self._color.shape[1], self._color.shape[0]) != calib.color.size or \
                (self._depth.shape[1], self._depth.shape[0]) != calib.depth.size:
            raise ValueError(f"{path}: images {self._color.shape} and {self._depth.shape} are not the "
                             "calibration's sizes")

    def color_bgra(self) -> np.ndarray:
        return self._color

    def depth_mm(self, rng: np.random.Generator | None = None) -> np.ndarray:
        if rng is None:
            return self._depth
        noise = rng.integers(-1, 2, self._depth.shape)
        return np.where(self._depth > 0, self._depth.astype(np.int32) + noise, 0).astype(np.uint16)


class KinectStandIn:
    """``sensors.kinect2.Kinect``: the current colour and depth images of a scene (:class:`PlaneScene` by
    default, or a :class:`RecordedScene`)."""

    def __init__(self, scene: PlaneScene | RecordedScene | None = None):
        self.scene = scene or PlaneScene(nominal_calibration())
        self._color_mirrored = np.ascontiguousarray(self.scene.color_bgra()[:, ::-1])
        self._rng = np.random.default_rng(1)
        self._lock = threading.Lock()
        self.enabled = 0

    def EnableSensors(self, s):
        self.enabled = {f: int(getattr(s, f)) for f in ("Color", "Depth", "Infrared", "Body", "BodyIndex",
                                                         "LongExposureInfrared")}
        return 1

    def _image(self, kind: str, size, channels: int, data: np.ndarray):
        im = RRN.NewStructure(f"sensors.kinect2.{kind}")
        im.width, im.height, im.channels = size[0], size[1], channels
        im.data = data.ravel()
        return im

    # served mirrored left-right, as the Kinect SDK delivers them
    def getCurrentColorImage(self):
        return self._image("Image", self.scene.calib.color.size, 4, self._color_mirrored)

    def getCurrentDepthImage(self):
        with self._lock:
            depth = self.scene.depth_mm(self._rng)
        return self._image("DepthImage", self.scene.calib.depth.size, 1, np.ascontiguousarray(depth[:, ::-1]))

    def host_down(self) -> None:
        pass

    def close(self) -> None:
        pass

