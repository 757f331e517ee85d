"""Glove segmentation and 3-D hand centres from one aligned RGB-D frame (pure: numpy and OpenCV).

For each glove: HSV thresholds (its own colour, so left and right can never swap), a morphological
opening, the largest connected blob; blobs that are too small, too far or without valid depth are
rejected with a reason. The hand centre is not the visible surface: the blob's depth pixels are
back-projected and a sphere of the glove's known radius is fitted to them (Gauss-Newton on
sum (|p_i - c| - r)^2), which also holds when the sheet hides part of the glove.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np


@dataclass(frozen=True)
class GloveColour:
    """OpenCV HSV bounds (H 0-179, S and V 0-255), inclusive. If ``hue_low > hue_high`` the hue wraps."""

    name: str
    hsv_low: tuple
    hsv_high: tuple


# the fake BOW's gloves: green (0.1, 0.75, 0.2) and purple (0.7, 0.1, 0.8), lit by TinyRenderer
DEFAULT_LEFT = GloveColour("left", (45, 120, 40), (85, 255, 255))
DEFAULT_RIGHT = GloveColour("right", (135, 120, 40), (160, 255, 255))


@dataclass(frozen=True)
class DetectorParams:
    left: GloveColour = DEFAULT_LEFT
    right: GloveColour = DEFAULT_RIGHT
    glove_radius: float = 0.045  # [m]
    min_pixels: int = 12  # blobs smaller than this are not a glove
    min_depth_pixels: int = 8  # depth pixels needed for a fit
    depth_min: float = 0.4  # [m] valid depth range
    depth_max: float = 4.0
    opening: int = 3  # [px] kernel of the morphological opening; 0 = none
    max_fit_rms: float = 0.01  # [m] a worse sphere fit is not a glove


@dataclass(frozen=True)
class HandObservation:
    """One glove in one frame. ``position`` (3,) [m] in the camera's optical frame when ``valid``."""

    valid: bool
    position: np.ndarray | None = None
    confidence: float = 0.0  # [0, 1]: share of the expected glove area seen, times fit quality
    pixels: int = 0
    centroid_px: tuple | None = None
    reason: str = ""
    extra: dict = field(default_factory=dict)


def _mask(hsv: np.ndarray, colour: GloveColour) -> np.ndarray:
    lo, hi = np.array(colour.hsv_low, np.uint8), np.array(colour.hsv_high, np.uint8)
    if lo[0] <= hi[0]:
        return cv2.inRange(hsv, lo, hi)
    a = cv2.inRange(hsv, np.array([0, lo[1], lo[2]], np.uint8), hi)
    b = cv2.inRange(hsv, lo, np.array([179, hi[1], hi[2]], np.uint8))
    return cv2.bitwise_or(a, b)


def fit_sphere(points: np.ndarray, radius: float, iterations: int = 10) -> tuple[np.ndarray, float]:
    """Centre (3,) of a sphere of known ``radius`` through surface points (n, 3) seen from the origin,
    and the fit's RMS residual [m]."""
    p = np.asarray(points, dtype=float)
    mean = p.mean(axis=0)
    c = mean + radius * mean / np.linalg.norm(mean)  # behind the visible surface, away from the camera
    for _ in range(iterations):
        d = p - c
        dist = np.linalg.norm(d, axis=1)
        dist = np.where(dist < 1e-9, 1e-9, dist)
        r = dist - radius
        J = -d / dist[:, None]  # d r / d c
        step = np.linalg.solve(J.T @ J + 1e-12 * np.eye(3), -J.T @ r)  # normal equations: 3 x 3
        c = c + step
        if np.linalg.norm(step) < 1e-7:
            break
    res = np.linalg.norm(p - c, axis=1) - radius
    return c, float(np.sqrt(np.mean(res ** 2)))


def _detect(hsv, depth, K, colour: GloveColour, params: DetectorParams, kernel) -> HandObservation:
    """The glove of ``colour``: the largest blob of that colour whose size and depth make a glove (a bigger
    thing of the same colour, say a green box, is passed over for the next blob)."""
    mask = _mask(hsv, colour)
    if kernel is not None:
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel)
    x0, y0, w, h = cv2.boundingRect(mask)  # label only where the colour is: a glove is small in the image
    if w == 0 or h == 0:
        return HandObservation(False, reason=f"{colour.name} glove not seen")
    n, labels, stats, centroids = cv2.connectedComponentsWithStats(mask[y0:y0 + h, x0:x0 + w], connectivity=8)
    first = None
    for best in 1 + np.argsort(-stats[1:, cv2.CC_STAT_AREA])[:MAX_CANDIDATES]:
        obs = _blob(depth, K, colour, params, labels, stats, centroids, int(best), x0, y0)
        if obs.valid:
            return obs
        if first is None:
            first = obs
        if obs.pixels < params.min_pixels:
            break  # the rest are smaller still
    return first


MAX_CANDIDATES = 5  # blobs of the glove's colour tried, largest first
MAX_AREA_RATIO = 3.0  # a blob this many times the area a glove would have at its depth is something else


def _blob(depth, K, colour, params, labels, stats, centroids, best, x0, y0) -> HandObservation:
    area = int(stats[best, cv2.CC_STAT_AREA])
    centroid = (float(centroids[best][0]) + x0, float(centroids[best][1]) + y0)
    if area < params.min_pixels:
        return HandObservation(False, pixels=area, centroid_px=centroid,
                               reason=f"{colour.name} glove blob too small ({area} < {params.min_pixels} px)")
    bx, by, bw, bh = stats[best, :4]
    v, u = np.nonzero(labels[by:by + bh, bx:bx + bw] == best)
    u, v = u + bx + x0, v + by + y0
    z = depth[v, u].astype(float)
    ok = np.isfinite(z) & (z >= params.depth_min) & (z <= params.depth_max)
    if np.count_nonzero(ok) < params.min_depth_pixels:
        far = np.count_nonzero(np.isposinf(z) | (np.isfinite(z) & (z > params.depth_max)))
        why = "too far" if far > ok.sum() else "no valid depth"
        return HandObservation(False, pixels=area, centroid_px=centroid,
                               reason=f"{colour.name} glove: {why} ({int(ok.sum())} depth pixels)")
    u, v, z = u[ok], v[ok], z[ok]
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    z_med = float(np.median(z))
    glove_area = np.pi * (fx * params.glove_radius / z_med) ** 2
    if area > MAX_AREA_RATIO * glove_area:
        return HandObservation(False, pixels=area, centroid_px=centroid,
                               reason=f"{colour.name} blob of {area} px at {z_med:.2f} m is too big for a glove "
                                      f"({glove_area:.0f} px)")
    # mixed pixels at the blob's border (a real sensor's) lie far off: keep what is near the median
    near = np.abs(z - z_med) <= 2.0 * params.glove_radius
    u, v, z = u[near], v[near], z[near]
    if len(z) < params.min_depth_pixels:
        return HandObservation(False, pixels=area, centroid_px=centroid,
                               reason=f"{colour.name} glove: depth inconsistent over the blob")
    points = np.stack([(u - cx) * z / fx, (v - cy) * z / fy, z], axis=1)
    centre, rms = fit_sphere(points, params.glove_radius)
    if not np.all(np.isfinite(centre)) or rms > params.max_fit_rms:
        return HandObservation(False, pixels=area, centroid_px=centroid,
                               reason=f"{colour.name} glove: sphere fit off by {rms * 1e3:.1f} mm RMS")
    expected = np.pi * (fx * params.glove_radius / centre[2]) ** 2
    confidence = float(min(1.0, area / expected) * max(0.0, 1.0 - rms / params.max_fit_rms))
    return HandObservation(True, centre, confidence, area, centroid, extra={"fit_rms_m": rms})


def detect_hands(rgb: np.ndarray, depth: np.ndarray, K: np.ndarray,
                 params: DetectorParams = DetectorParams()) -> tuple[HandObservation, HandObservation]:
    """(left, right) from an RGB image (H, W, 3) uint8, metric depth (H, W) aligned to it and K (3, 3)."""
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    if depth.shape != rgb.shape[:2]:
        raise ValueError(f"depth {depth.shape} and colour {rgb.shape[:2]} sizes differ")
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (params.opening,) * 2) if params.opening > 1 else None
    return (_detect(hsv, depth, K, params.left, params, kernel),
            _detect(hsv, depth, K, params.right, params, kernel))
