"""How close the robot's base comes to the person (pure): the horizontal gap between the person's torso, a vertical
cylinder, and the base's footprint, the rectangle around the collision shapes of the chair, its wheels and casters
and Baxter's torso in the URDF (a plan view: the heights are not compared).

Nothing in the simulation keeps the base off the person (the person's bodies are drawn, not collided with), so a
controller that follows by driving through the person would go unseen; a run is judged on this gap instead.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bow_cloth_control.resources import urdf_path


@dataclass(frozen=True)
class Footprint:
    """An axis-aligned rectangle in ``base_link`` [m]: the plan view of what of the robot is fixed to its base."""

    x_lo: float
    x_hi: float
    y_lo: float
    y_hi: float


def _vector(element, attribute: str) -> np.ndarray:
    text = None if element is None else element.get(attribute)
    return np.array([float(v) for v in (text or "0 0 0").split()])


def _transform(origin) -> np.ndarray:
    """The (4, 4) transform of a URDF ``<origin xyz rpy>`` (fixed axes x, y, z: R = Rz Ry Rx)."""
    (r, p, y), T = _vector(origin, "rpy"), np.eye(4)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    T[:3, :3] = [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                 [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], [-sp, cp * sr, cp * cr]]
    T[:3, 3] = _vector(origin, "xyz")
    return T


def _corners(geometry) -> np.ndarray | None:
    """The 8 corners (8, 3) of a box around a URDF collision geometry in its own frame (None: a mesh)."""
    if (box := geometry.find("box")) is not None:
        half = 0.5 * _vector(box, "size")
    elif (cyl := geometry.find("cylinder")) is not None:
        r, h = float(cyl.get("radius")), 0.5 * float(cyl.get("length"))
        half = np.array([r, r, h])
    elif (sphere := geometry.find("sphere")) is not None:
        half = np.full(3, float(sphere.get("radius")))
    else:
        return None
    return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half


def base_footprint(urdf_file: str | Path | None = None) -> Footprint:
    """The plan view of every collision shape on a link fixed to ``base_link`` (through fixed joints only: the
    chair, its wheels and casters, the torso; not the arms or the head, which turn), as the rectangle around them
    all. Raises ``ValueError`` when there is none, or for a mesh (no extent read here)."""
    where = urdf_file or urdf_path()
    root = ET.parse(str(where)).getroot()
    links = {lk.get("name"): lk for lk in root.iter("link")}
    children: dict = {}
    for j in root.iter("joint"):
        parent, child = j.find("parent"), j.find("child")
        if j.get("type") == "fixed" and parent is not None and child is not None:
            children.setdefault(parent.get("link"), []).append((child.get("link"), _transform(j.find("origin"))))
    points, todo = [], [("base_link", np.eye(4))]
    while todo:
        name, T = todo.pop()
        for collision in links[name].findall("collision") if name in links else []:
            corners = _corners(collision.find("geometry"))
            if corners is None:
                raise ValueError(f"{where}: link {name!r} has a collision shape without a box, cylinder or sphere")
            Tc = T @ _transform(collision.find("origin"))
            points.append(corners @ Tc[:3, :3].T + Tc[:3, 3])
        todo.extend((child, T @ Tj) for child, Tj in children.get(name, []))
    if not points:
        raise ValueError(f"{where}: no collision shape on a link fixed to base_link")
    xy = np.concatenate(points)[:, :2]
    return Footprint(*(float(v) for v in (xy[:, 0].min(), xy[:, 0].max(), xy[:, 1].min(), xy[:, 1].max())))


def person_clearance(base: np.ndarray, person: np.ndarray, footprint: Footprint, radius: float) -> np.ndarray:
    """The gap [m] (n,) between a torso of ``radius`` [m] centred at ``person`` (n, 2) (x, y in odom) and the
    footprint of the base at ``base`` (n, 3) (x, y, theta): the centre's signed distance from the rectangle
    (negative inside it) less the radius; negative: they overlap."""
    base, person = np.atleast_2d(base), np.atleast_2d(person)
    c, s = np.cos(base[:, 2]), np.sin(base[:, 2])
    dx, dy = person[:, 0] - base[:, 0], person[:, 1] - base[:, 1]
    lx, ly = c * dx + s * dy, -s * dx + c * dy  # the person's centre in base_link
    cx, cy = 0.5 * (footprint.x_lo + footprint.x_hi), 0.5 * (footprint.y_lo + footprint.y_hi)
    hx, hy = 0.5 * (footprint.x_hi - footprint.x_lo), 0.5 * (footprint.y_hi - footprint.y_lo)
    qx, qy = np.abs(lx - cx) - hx, np.abs(ly - cy) - hy
    outside = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
    inside = np.minimum(np.maximum(qx, qy), 0.0)
    return outside + inside - radius


def nearest_in_plan(points: np.ndarray, centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each segment of the polylines ``points`` (n, k, >= 2), in plan view: where its point nearest to the
    vertical axis through ``centre`` (2,) lies, t (n, k - 1) in [0, 1], and that point less the centre (n, k - 1, 2)."""
    P = np.asarray(points, dtype=float)[..., :2]
    a, ab = P[:, :-1], P[:, 1:] - P[:, :-1]
    t = np.clip(np.einsum("ijk,ijk->ij", centre - a, ab) / np.maximum(np.einsum("ijk,ijk->ij", ab, ab), 1e-12), 0, 1)
    return t, a + t[..., None] * ab - centre


def arm_clearance(points: np.ndarray, centre: np.ndarray, radius: float) -> float:
    """The gap [m] between a torso of ``radius`` [m] about the vertical axis through ``centre`` (2,) and the arms'
    skeletons ``points`` (arms, k, 3) (``BowKinematics.arm_skeletons_stacked``: the links' axes, shoulder to gripper
    tip), in plan view: the least horizontal distance of a segment from the axis, less the radius. Negative: an
    arm's axis passes through the torso."""
    _, d = nearest_in_plan(points, centre)
    return float(np.min(np.linalg.norm(d, axis=-1))) - radius
