"""An ideal pinhole RGB-D camera and the OpenGL matrices pybullet renders it with.

Conventions: the camera frame is REP-103's optical frame (x right, y down, z forward); pixel
coordinates are those of ``sensor_msgs/CameraInfo`` (the centre of pixel (0, 0) is at (0, 0)). The
projection matrix is built from the intrinsics themselves, so ``K`` is exactly what pybullet renders.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PinholeCamera:
    """Image size [px], intrinsics [px], clipping planes and valid depth range [m]."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    near: float = 0.05  # OpenGL clipping planes
    far: float = 10.0
    depth_min: float = 0.4  # Kinect v2 range: nearer is -inf, farther +inf (REP-118)
    depth_max: float = 4.5

    @classmethod
    def from_vertical_fov(cls, width: int, height: int, fov_y_deg: float, **kw) -> "PinholeCamera":
        """Square pixels, principal point at the image centre, vertical field of view in degrees."""
        f = 0.5 * height / math.tan(math.radians(fov_y_deg) / 2.0)
        return cls(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0, **kw)

    @property
    def K(self) -> np.ndarray:
        """Intrinsic matrix (3, 3)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def project(self, p_cam: np.ndarray) -> np.ndarray:
        """Pixel coordinates (n, 2) of points (n, 3) in the optical frame."""
        p = np.atleast_2d(p_cam)
        return np.stack([self.fx * p[:, 0] / p[:, 2] + self.cx, self.fy * p[:, 1] / p[:, 2] + self.cy], axis=1)

    def projection_matrix_gl(self) -> list[float]:
        """OpenGL projection (column-major 16) whose image is exactly this camera's."""
        W, H, n, f = self.width, self.height, self.near, self.far
        # pybullet's TinyRenderer samples column i at x = i from the left image edge and (rows stored
        # bottom-up, then flipped) row j at y = j + 1 from the top edge, in NDC-scaled pixels; these
        # offsets put a point at exactly K's pixel (measured in tests/test_camera.py)
        cx_edge, cy_edge = self.cx, self.cy + 1.0
        P = np.array([
            [2.0 * self.fx / W, 0.0, 1.0 - 2.0 * cx_edge / W, 0.0],
            [0.0, 2.0 * self.fy / H, 2.0 * cy_edge / H - 1.0, 0.0],
            [0.0, 0.0, -(f + n) / (f - n), -2.0 * f * n / (f - n)],
            [0.0, 0.0, -1.0, 0.0],
        ])
        return P.T.reshape(16).tolist()

    def depth_from_zbuffer(self, zbuf: np.ndarray) -> np.ndarray:
        """Metric depth along the optical axis (H, W) float32 from pybullet's [0, 1] depth buffer.

        No surface (the far plane) is NaN; nearer than ``depth_min`` -inf; farther than ``depth_max`` +inf.
        """
        zbuf = np.asarray(zbuf, dtype=np.float64)
        n, f = self.near, self.far
        z = f * n / (f - (f - n) * zbuf)
        z[zbuf >= 1.0 - 1e-7] = np.nan
        z[z < self.depth_min] = -np.inf
        z[z > self.depth_max] = np.inf
        return z.astype(np.float32)


def view_matrix_gl(p_world_cam: np.ndarray, R_world_cam: np.ndarray) -> list[float]:
    """OpenGL view matrix (column-major 16) of an optical frame at ``p_world_cam`` with axes ``R_world_cam``."""
    # OpenGL eye axes: x right = x_opt, y up = -y_opt, looking along -z = +z_opt
    R_world_eye = R_world_cam @ np.diag([1.0, -1.0, -1.0])
    T = np.eye(4)
    T[:3, :3] = R_world_eye.T
    T[:3, 3] = -R_world_eye.T @ np.asarray(p_world_cam, dtype=float)
    return T.T.reshape(16).tolist()
