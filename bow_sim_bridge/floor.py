"""The floor, drawn into a rendered frame by ray casting instead of by TinyRenderer.

TinyRenderer spent about a third of each head-camera frame (31-33 ms at 320x240 with it, 20-22 ms without) on
pybullet_data's textured ``plane100.obj``, which covers most pixels. A flat floor is one ray-plane intersection
per pixel: the world is rendered without it and every pixel that hit nothing, looking down, gets the floor's
depth along the optical axis and the colour of its checker tile. Tile size and colours are those TinyRenderer
gives ``plane.urdf``'s texture (1 m tiles; (239, 239, 239) and (162, 186, 224) in every lit pixel, measured), so
the frames look as before (the views compared matched pixel for pixel; a pixel on a tile's edge may fall on the
other tile). The pass is one compiled loop over the pixels: in numpy its masks, gathers and scatters took 3-13 ms
of a 320x240 frame, as long as TinyRenderer's own work, where the loop takes well under a millisecond.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numba
import numpy as np

from bow_sim_bridge.camera import PinholeCamera


@dataclass(frozen=True)
class CheckerFloor:
    """The plane z = ``height`` [m] with square tiles of side ``tile`` [m], ``light`` where floor(x) + floor(y)
    is even, else ``dark`` (RGB, 0-255)."""

    height: float = 0.0
    tile: float = 1.0
    light: tuple = (239, 239, 239)
    dark: tuple = (162, 186, 224)

    def draw(self, camera: PinholeCamera, p_world_cam: np.ndarray, R_world_cam: np.ndarray, rgb: np.ndarray,
             depth: np.ndarray) -> None:
        """Fill, in place, the pixels of ``rgb`` (H, W, 3) uint8 and ``depth`` (H, W) float32 [m] where nothing
        was drawn (depth NaN) and the pixel's ray meets the floor within the camera's far plane; depth follows
        :meth:`PinholeCamera.depth_from_zbuffer`'s conventions (-inf nearer than depth_min, +inf beyond
        depth_max). ``p_world_cam`` (3,) [m] and ``R_world_cam`` (3, 3): the optical frame in the world."""
        R = np.ascontiguousarray(R_world_cam, dtype=np.float64)
        p = np.ascontiguousarray(p_world_cam, dtype=np.float64)
        # every scalar a float: one compiled version, the one warm_up() loaded
        _draw(rgb, depth, R, p, *(float(x) for x in (camera.fx, camera.fy, camera.cx, camera.cy, camera.far,
                                                     camera.depth_min, camera.depth_max, self.height, self.tile)),
              np.array(self.light, np.uint8), np.array(self.dark, np.uint8))


@numba.njit(cache=True, nogil=True)
def _draw(rgb, depth, R, p, fx, fy, cx, cy, far, depth_min, depth_max, height, tile, light, dark):
    """:meth:`CheckerFloor.draw`'s loop: each empty pixel's ray, in the optical frame scaled to z = 1, meets the
    plane at the depth t along the axis (the pixel's depth itself)."""
    rows, cols = depth.shape
    for v in range(rows):
        ry = (v - cy) / fy
        for u in range(cols):
            if not math.isnan(depth[v, u]):
                continue
            rx = (u - cx) / fx
            down = rx * R[2, 0] + ry * R[2, 1] + R[2, 2]
            if not down < 0.0:
                continue
            t = (height - p[2]) / down
            if not (t > 0.0 and t <= far):
                continue
            x = p[0] + t * (rx * R[0, 0] + ry * R[0, 1] + R[0, 2])
            y = p[1] + t * (rx * R[1, 0] + ry * R[1, 1] + R[1, 2])
            odd = (int(math.floor(x / tile)) + int(math.floor(y / tile))) & 1  # (& 1 is % 2 for negatives too)
            colour = dark if odd else light
            rgb[v, u, 0], rgb[v, u, 1], rgb[v, u, 2] = colour[0], colour[1], colour[2]
            depth[v, u] = -np.inf if t < depth_min else np.inf if t > depth_max else t


def warm_up() -> float:
    """Compile (or load from numba's cache) the floor pass before the first frame needs it; returns the seconds
    it took (~2 s the first time after a change of this file, milliseconds after)."""
    t0 = time.perf_counter()
    camera = PinholeCamera.from_vertical_fov(4, 3, 60.0, depth_min=0.1, depth_max=10.0)
    CheckerFloor().draw(camera, np.array([0.0, 0.0, 1.0]), np.diag([1.0, -1.0, -1.0]), np.zeros((3, 4, 3), np.uint8),
                        np.full((3, 4), np.nan, np.float32))
    return time.perf_counter() - t0
