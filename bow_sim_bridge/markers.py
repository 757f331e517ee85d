"""The sheet as a ``visualization_msgs/MarkerArray`` coloured by node cost (figs. 4 and 6)."""
from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from bow_sim_bridge.cloth import ClothMesh


def cost_colours(cost: np.ndarray, scale: float | None = None) -> np.ndarray:
    """RGB (n, 3) in [0, 1]: blue at zero cost to red at ``scale`` (default: the largest cost)."""
    top = float(scale if scale is not None else max(float(np.max(cost)), 1e-12))
    x = np.clip(np.asarray(cost) / top, 0.0, 1.0)[:, None]
    return (1.0 - x) * np.array([0.15, 0.3, 0.9]) + x * np.array([0.9, 0.1, 0.1])


def cloth_markers(mesh: ClothMesh, positions: np.ndarray, cost: np.ndarray, stamp, frame_id: str,
                  stride: int = 2) -> MarkerArray:
    """One TRIANGLE_LIST marker over every ``stride``-th grid node, with per-vertex colours.

    Building message points is slow in Python (~7 us a point): the full mesh would take 40 ms; stride 2
    draws the same surface from a quarter of the nodes.
    """
    g = mesh.grid[::stride, ::stride]
    a, b, c, d = g[:-1, :-1].ravel(), g[:-1, 1:].ravel(), g[1:, 1:].ravel(), g[1:, :-1].ravel()
    tri = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    verts = positions[tri.ravel()]
    colours = cost_colours(cost)[tri.ravel()]
    m = Marker()
    m.header.stamp, m.header.frame_id = stamp, frame_id
    m.ns, m.id, m.type, m.action = "cloth", 0, Marker.TRIANGLE_LIST, Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = 1.0
    m.color.a = 1.0
    m.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in verts]
    m.colors = [ColorRGBA(r=float(r), g=float(g), b=float(b), a=1.0) for r, g, b in colours]
    return MarkerArray(markers=[m])
