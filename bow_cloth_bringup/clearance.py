"""How close the robot's base comes to the person (pure): the horizontal gap between the person's torso, a vertical
cylinder, and the chair's footprint, the chair's collision box in the URDF.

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
    """An axis-aligned rectangle in ``base_link`` [m]: what of the robot stands on the floor."""

    x_lo: float
    x_hi: float
    y_lo: float
    y_hi: float


def _xyz(element, attribute: str = "xyz") -> np.ndarray:
    return np.array([float(v) for v in (element.get(attribute) or "0 0 0").split()])


def chair_footprint(urdf_file: str | Path | None = None) -> Footprint:
    """The chair link's collision box, placed by its joint on ``base_link`` (no rotation: the URDF's), as a
    footprint; raises ``ValueError`` when the URDF has no such box."""
    root = ET.parse(str(urdf_file or urdf_path())).getroot()
    joint = next((j for j in root.iter("joint") if j.find("child") is not None
                  and j.find("child").get("link") == "chair" and j.find("parent").get("link") == "base_link"), None)
    link = next((lk for lk in root.iter("link") if lk.get("name") == "chair"), None)
    box = None if link is None else link.find("collision/geometry/box")
    if joint is None or box is None:
        raise ValueError(f"{urdf_file or urdf_path()}: no chair link with a collision box on base_link")
    centre = (_xyz(joint.find("origin")) if joint.find("origin") is not None else np.zeros(3))
    origin = link.find("collision/origin")
    centre = centre + (_xyz(origin) if origin is not None else np.zeros(3))
    half = 0.5 * _xyz(box, "size")
    return Footprint(float(centre[0] - half[0]), float(centre[0] + half[0]), float(centre[1] - half[1]),
                     float(centre[1] + half[1]))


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
