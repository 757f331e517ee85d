"""The Kinect v2's depth registered to its colour image, from iai_kinect2-format calibration files.

A Kinect v2's colour (1920 x 1080) and depth (512 x 424) are two cameras ~5 cm apart. Hand extraction needs
depth at the colour pixels, so each depth pixel is undistorted to its ray, placed at its depth, moved into the
colour camera by the calibrated extrinsic and projected (with the colour camera's distortion) into the output
image; where several land on one pixel the nearest wins, and pixels no depth lands on are NaN (REP-118: no
return).

The calibration files are those iai_kinect2's ``kinect2_calibration`` writes (OpenCV FileStorage YAML):
``calib_color.yaml`` and ``calib_ir.yaml`` (the depth camera is the IR camera) with ``cameraMatrix`` (3 x 3) and
``distortionCoefficients`` (1 x 5, OpenCV's k1 k2 p1 p2 k3), ``calib_pose.yaml`` with ``rotation`` (3 x 3) and
``translation`` (3 x 1, m) taking a point from the depth camera's frame into the colour camera's:
p_c = R p_d + t, and ``calib_depth.yaml`` with ``depthShift`` [mm], added to every raw depth (optional: 0).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numba
import numpy as np


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera with OpenCV's distortion: ``K`` (3, 3) [px], ``dist`` (5,), image ``size`` (w, h) [px]."""

    K: np.ndarray
    dist: np.ndarray
    size: tuple[int, int]

    def scaled(self, factor: float, crop: tuple[int, int, int, int] | None = None) -> "Intrinsics":
        """The camera of the image scaled by ``factor`` (decimation: 0.25 for every fourth pixel), then cropped to
        ``crop`` = (x0, y0, w, h) in the scaled image."""
        K = self.K.copy()
        K[:2] *= factor
        w, h = int(round(self.size[0] * factor)), int(round(self.size[1] * factor))
        if crop is not None:
            x0, y0, w, h = crop
            K[0, 2] -= x0
            K[1, 2] -= y0
        return replace(self, K=K, size=(w, h))


@dataclass(frozen=True)
class KinectCalibration:
    color: Intrinsics
    depth: Intrinsics
    R: np.ndarray  # (3, 3) depth frame -> colour frame
    t: np.ndarray  # (3,) [m]
    depth_shift_mm: float = 0.0  # added to every raw depth value

    @classmethod
    def load(cls, folder: str | Path, color_size=(1920, 1080), depth_size=(512, 424)) -> "KinectCalibration":
        """The files of ``folder``; a missing file (``calib_depth.yaml`` aside) or matrix is a ``ValueError``
        naming it."""
        folder = Path(folder)
        color = _read(folder / "calib_color.yaml", ("cameraMatrix", "distortionCoefficients"))
        depth = _read(folder / "calib_ir.yaml", ("cameraMatrix", "distortionCoefficients"))
        pose = _read(folder / "calib_pose.yaml", ("rotation", "translation"))
        R, t = pose["rotation"].reshape(3, 3), pose["translation"].reshape(3)
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise ValueError(f"{folder / 'calib_pose.yaml'}: rotation is not a rotation matrix")
        shift = 0.0
        if (folder / "calib_depth.yaml").is_file():
            fs = cv2.FileStorage(str(folder / "calib_depth.yaml"), cv2.FILE_STORAGE_READ)
            node = fs.getNode("depthShift")
            shift = 0.0 if node.empty() else float(node.real())
            fs.release()
        return cls(Intrinsics(color["cameraMatrix"].reshape(3, 3), _dist(color), tuple(color_size)),
                   Intrinsics(depth["cameraMatrix"].reshape(3, 3), _dist(depth), tuple(depth_size)), R, t, shift)

    def save(self, folder: str | Path) -> None:
        """Write the four files as iai_kinect2 does (the stand-ins' known calibration)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        for name, values in (("calib_color.yaml", {"cameraMatrix": self.color.K,
                                                    "distortionCoefficients": self.color.dist.reshape(1, 5)}),
                             ("calib_ir.yaml", {"cameraMatrix": self.depth.K,
                                                 "distortionCoefficients": self.depth.dist.reshape(1, 5)}),
                             ("calib_pose.yaml", {"rotation": self.R, "translation": self.t.reshape(3, 1)}),
                             ("calib_depth.yaml", {"depthShift": self.depth_shift_mm})):
            fs = cv2.FileStorage(str(folder / name), cv2.FILE_STORAGE_WRITE)
            for key, m in values.items():
                fs.write(key, m if isinstance(m, float) else np.asarray(m, dtype=float))
            fs.release()


def pixel_rays(cam: Intrinsics) -> np.ndarray:
    """The ray (z = 1, in the camera's frame) of every pixel of ``cam``, row by row: (h * w, 3)."""
    w, h = cam.size
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    pixels = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
    xy = cv2.undistortPoints(pixels, cam.K, cam.dist).reshape(-1, 2)
    return np.column_stack([xy, np.ones(len(xy))])


def output_camera(calib: KinectCalibration, decimation: int = 1,
                  crop: tuple[int, int, int, int] | None = None) -> Intrinsics:
    """The ideal pinhole camera (no distortion) the bridge publishes: the colour camera's matrix at 1 /
    ``decimation`` of its resolution (each pixel the centre of a ``decimation``-square block), cropped to
    ``crop`` = (x0, y0, w, h) of the decimated image."""
    out = replace(calib.color, dist=np.zeros(5)).scaled(1.0 / decimation, crop)
    K = out.K.copy()
    K[:2, 2] += (1.0 / decimation - 1.0) * 0.5  # pixel centres: (i + 0.5) / d - 0.5
    return replace(out, K=K)


class ColorUndistortion:
    """Raw colour images to the ``output`` camera: undistorted, decimated and cropped in one remap; with
    ``mirrored``, raw images mirrored left-right (the flip folded into the map: no 8-MB copy of each frame)."""

    def __init__(self, color: Intrinsics, output: Intrinsics, mirrored: bool = False):
        self.output = output
        mx, my = cv2.initUndistortRectifyMap(color.K, color.dist, None, output.K, output.size, cv2.CV_32FC1)
        if mirrored:
            mx = (color.size[0] - 1) - mx
        self._maps = (mx, my)

    def __call__(self, image: np.ndarray) -> np.ndarray:
        return cv2.remap(image, *self._maps, interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)


def nominal_calibration() -> KinectCalibration:
    """A Kinect v2's typical factory values (colour f ~1060 px, depth f ~365 px, 52 mm apart): the stand-in's
    known calibration, and a start before a real one (``kinect2_calibration``) exists."""
    color = Intrinsics(np.array([[1060.0, 0.0, 959.5], [0.0, 1060.0, 539.5], [0.0, 0.0, 1.0]]),
                       np.array([0.040, -0.050, 0.0005, -0.0003, 0.010]), (1920, 1080))
    depth = Intrinsics(np.array([[365.0, 0.0, 256.5], [0.0, 365.0, 207.0], [0.0, 0.0, 1.0]]),
                       np.array([0.090, -0.270, 0.0, 0.0, 0.090]), (512, 424))
    a = np.radians(0.3)  # the two cameras are not quite parallel
    R = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
    return KinectCalibration(color, depth, R, np.array([0.052, 0.0, 0.0]))


class Registration:
    """Depth images (h_d, w_d) [m] to depth at the pixels of ``output`` (an ideal pinhole camera at the colour
    camera, :func:`output_camera`). The depth camera's rays are computed once."""

    def __init__(self, calib: KinectCalibration, output: Intrinsics):
        self.calib, self.output = calib, output
        self._rays = pixel_rays(calib.depth)

    def __call__(self, depth_m: np.ndarray, refine: int = 1) -> np.ndarray:
        """Registered depth (h, w) float32 [m] along the output camera's axis; NaN where no depth landed.

        Each depth pixel lands within half an output pixel of a pixel centre; on a sloped surface its depth is off
        the centre's by the slope times that offset (~3 mm at 1.5 m on a surface 25 deg from square-on, at a
        quarter of 1080p). ``refine`` times, each pixel's depth is re-measured where its own ray meets the depth
        image (interpolated between the four nearest depth pixels, unless they straddle an edge)."""
        c = self.calib
        depth = np.ascontiguousarray(depth_m, dtype=np.float64)
        w, h = self.output.size
        out = np.full(h * w, np.inf)
        _splat(self._rays, depth.ravel(), c.R, c.t, self.output.K, w, h, out)
        out[np.isinf(out)] = np.nan
        for _ in range(refine):
            out = _refine(out, depth, c.R, c.t, self.output.K, w, c.depth.K, c.depth.dist)
        return out.reshape(h, w).astype(np.float32)


# the registration's two loops, compiled (numpy's temporaries of the 217k rays took ~60 ms a frame; these ~3 ms)
_jit = numba.njit(cache=True, nogil=True)


@_jit
def _splat(rays, z, R, t, K, w, h, out):
    """Each depth ray (n, 3) at its depth z (n,) [m] into the output camera K: the nearest per pixel into out."""
    for i in range(rays.shape[0]):
        d = z[i]
        if not (d > 0.0) or not np.isfinite(d):
            continue
        x, y, zz = rays[i, 0] * d, rays[i, 1] * d, d
        px = R[0, 0] * x + R[0, 1] * y + R[0, 2] * zz + t[0]
        py = R[1, 0] * x + R[1, 1] * y + R[1, 2] * zz + t[1]
        pz = R[2, 0] * x + R[2, 1] * y + R[2, 2] * zz + t[2]
        if pz <= 1e-6:
            continue
        u = int(np.rint(K[0, 0] * px / pz + K[0, 2]))
        v = int(np.rint(K[1, 1] * py / pz + K[1, 2]))
        if 0 <= u < w and 0 <= v < h and pz < out[v * w + u]:
            out[v * w + u] = pz


@_jit
def _refine(out, depth, R, t, K, w, Kd, dist):
    """One fixed-point step, pixel by pixel: z = the depth measured where the pixel's ray at depth z meets the
    depth image (bilinear between four pixels that lie within 5 cm of each other; else left as it was)."""
    refined = out.copy()
    hd, wd = depth.shape
    k1, k2, p1, p2, k3 = dist[0], dist[1], dist[2], dist[3], dist[4]
    for idx in range(out.size):
        z = out[idx]
        if not np.isfinite(z):
            continue
        rx, ry = ((idx % w) - K[0, 2]) / K[0, 0], ((idx // w) - K[1, 2]) / K[1, 1]
        # into the depth frame: R^T (z r - t)
        qx, qy, qz = rx * z - t[0], ry * z - t[1], z - t[2]
        dx = R[0, 0] * qx + R[1, 0] * qy + R[2, 0] * qz
        dy = R[0, 1] * qx + R[1, 1] * qy + R[2, 1] * qz
        dz = R[0, 2] * qx + R[1, 2] * qy + R[2, 2] * qz
        if dz <= 1e-6:
            continue
        x, y = dx / dz, dy / dz
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        u, v = Kd[0, 0] * xd + Kd[0, 1] * yd + Kd[0, 2], Kd[1, 1] * yd + Kd[1, 2]
        u0, v0 = int(np.floor(u)), int(np.floor(v))
        if u0 < 0 or v0 < 0 or u0 + 1 >= wd or v0 + 1 >= hd:
            continue
        a, b, c, d = depth[v0, u0], depth[v0, u0 + 1], depth[v0 + 1, u0], depth[v0 + 1, u0 + 1]
        # each neighbour checked itself: min and max pass a NaN on only as their first argument
        if not (np.isfinite(a) and np.isfinite(b) and np.isfinite(c) and np.isfinite(d)
                and a > 0.0 and b > 0.0 and c > 0.0 and d > 0.0):
            continue
        if max(max(a, b), max(c, d)) - min(min(a, b), min(c, d)) >= 0.05:
            continue
        fu, fv = u - u0, v - v0
        measured = (a * (1 - fu) + b * fu) * (1 - fv) + (c * (1 - fu) + d * fu) * fv
        # the point z' r on the pixel's ray whose depth-frame z is the measured one: (R^T (z' r - t))_z = measured
        rz = R[0, 2] * rx + R[1, 2] * ry + R[2, 2]
        refined[idx] = (measured + R[0, 2] * t[0] + R[1, 2] * t[1] + R[2, 2] * t[2]) / rz
    return refined


def warm_up() -> None:
    """Compile (or load) the kernels before the first frame."""
    r = nominal_calibration()
    Registration(r, output_camera(r, 16))(np.ones(r.depth.size[::-1]))


def _read(path: Path, keys) -> dict:
    if not path.is_file():
        raise ValueError(f"calibration file {path} not found")
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    try:
        out = {}
        for key in keys:
            m = fs.getNode(key).mat()
            if m is None:
                raise ValueError(f"{path}: no matrix '{key}'")
            out[key] = np.asarray(m, dtype=float)
        return out
    finally:
        fs.release()


def _dist(values: dict) -> np.ndarray:
    d = values["distortionCoefficients"].ravel()
    return np.concatenate([d, np.zeros(max(0, 5 - d.size))])[:5]
