"""The sheet as a ``visualization_msgs/MarkerArray`` coloured by node cost (figs. 4 and 6), serialized directly.

Built as rclpy objects a marker of 1350 points took ~9 ms and its serialization ~6 ms more, on the fake BOW's
physics thread; written from the arrays it takes well under a millisecond. Publishers take the bytes as they are.
"""
from __future__ import annotations

import numpy as np
from visualization_msgs.msg import Marker

from bow_cloth_control.cdr import CdrWriter
from bow_sim_bridge.cloth import ClothMesh


def cost_colours(cost: np.ndarray, scale: float | None = None) -> np.ndarray:
    """RGB (n, 3) in [0, 1]: blue at zero cost to red at ``scale`` (default: the largest cost)."""
    top = float(scale if scale is not None else max(float(np.max(cost)), 1e-12))
    x = np.clip(np.asarray(cost) / top, 0.0, 1.0)[:, None]
    return (1.0 - x) * np.array([0.15, 0.3, 0.9]) + x * np.array([0.9, 0.1, 0.1])


def marker_triangles(mesh: ClothMesh, stride: int = 2) -> np.ndarray:
    """Node indices (T, 3) of two triangles per cell of every ``stride``-th grid node (stride 2 draws the same
    surface from a quarter of the nodes)."""
    g = mesh.grid[::stride, ::stride]
    a, b, c, d = g[:-1, :-1].ravel(), g[:-1, 1:].ravel(), g[1:, 1:].ravel(), g[1:, :-1].ravel()
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def cloth_markers(mesh: ClothMesh, positions: np.ndarray, cost: np.ndarray, stamp, frame_id: str,
                  stride: int = 2) -> bytes:
    """The serialized MarkerArray of one TRIANGLE_LIST marker (namespace "cloth", id 0, identity pose, scale 1)
    over :func:`marker_triangles`, with per-vertex colours from :func:`cost_colours`. ``positions`` (N, 3) [m] in
    ``frame_id``, ``cost`` (N,) [m^2], ``stamp`` a builtin_interfaces/Time."""
    corners = marker_triangles(mesh, stride).ravel()
    verts = np.asarray(positions, dtype=float)[corners]
    rgba = np.ones((len(corners), 4))
    rgba[:, :3] = cost_colours(cost)[corners]
    w = CdrWriter()
    w.u32(1)  # markers
    w.stamp(stamp.sec, stamp.nanosec)
    w.string(frame_id)
    w.string("cloth")  # ns
    for v in (0, Marker.TRIANGLE_LIST, Marker.ADD):  # id, type, action
        w.i32(v)
    w.f64s([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])  # pose: position, orientation (x, y, z, w)
    w.f64s([1.0, 1.0, 1.0])  # scale
    w.f32s([1.0, 1.0, 1.0, 1.0])  # color
    w.stamp(0, 0)  # lifetime: forever
    w.u8(False)  # frame_locked
    w.u32(len(verts))
    w.f64s(verts)  # points (x, y, z)
    w.u32(len(rgba))
    w.f32s(rgba)  # colors (r, g, b, a)
    w.string("")  # texture_resource
    w.stamp(0, 0)  # texture: header
    w.string("")
    w.string("")  # format
    w.u32(0)  # data
    w.u32(0)  # uv_coordinates
    w.string("")  # text
    w.string("")  # mesh_resource
    w.string("")  # mesh_file: filename
    w.u32(0)  # data
    w.u8(False)  # mesh_use_embedded_materials
    return bytes(w)
