"""The floor, drawn into a rendered frame by ray casting instead of by TinyRenderer.

TinyRenderer spent about a third of each head-camera frame (31-33 ms at 320x240 with it, 20-22 ms without) on
pybullet_data's textured ``plane100.obj``, which covers most pixels. A flat floor is one ray-plane intersection
per pixel: the world is rendered without it and every pixel that hit nothing, looking down, gets the floor's
depth along the optical axis and the colour of its checker tile. Tile size and colours are those TinyRenderer
gives ``plane.urdf``'s texture (1 m tiles; (239, 239, 239) and (162, 186, 224) in every lit pixel, measured), so
the frames look as before (the views compared matched pixel for pixel; a pixel on a tile's edge may fall on the
other tile).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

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
        empty = np.isnan(depth)
        if not empty.any():
            return
        rays = _rays(camera)[empty]  # (n, 3) in the optical frame, z = 1: t below is the depth itself
        R = np.asarray(R_world_cam, dtype=float)
        p = np.asarray(p_world_cam, dtype=float)
        down = rays @ R[2]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (self.height - p[2]) / down
        hit = (down < 0.0) & (t > 0.0) & (t <= camera.far)
        if not hit.any():
            return
        t = t[hit]
        x = p[0] + t * (rays[hit] @ R[0])
        y = p[1] + t * (rays[hit] @ R[1])
        odd = (np.floor(x / self.tile) + np.floor(y / self.tile)).astype(np.int64) % 2 == 1
        rows, cols = np.nonzero(empty)
        rows, cols = rows[hit], cols[hit]
        rgb[rows, cols] = np.where(odd[:, None], np.array(self.dark, np.uint8), np.array(self.light, np.uint8))
        z = t.astype(np.float32)
        z[t < camera.depth_min] = -np.inf
        z[t > camera.depth_max] = np.inf
        depth[rows, cols] = z


@lru_cache(maxsize=8)
def _rays(camera: PinholeCamera) -> np.ndarray:
    """(H, W, 3) direction of each pixel centre in the optical frame, scaled to z = 1."""
    v, u = np.mgrid[0:camera.height, 0:camera.width]
    rays = np.stack([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, np.ones(u.shape)], axis=-1)
    rays.setflags(write=False)
    return rays
