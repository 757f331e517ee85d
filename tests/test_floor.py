"""The compiled floor pass against the array version it replaces (kept here as the reference): the same depth in
every pixel and the same colour but for pixels on a tile's edge, from poses all round, with pixels already drawn
left alone."""
from __future__ import annotations

import numpy as np
import pytest

from bow_sim_bridge.camera import PinholeCamera
from bow_sim_bridge.floor import CheckerFloor


def reference_draw(floor: CheckerFloor, camera, p, R, rgb, depth) -> None:
    """The floor as numpy arrays: every empty pixel's ray at once."""
    empty = np.isnan(depth)
    v, u = np.mgrid[0:camera.height, 0:camera.width]
    rays = np.stack([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, np.ones(u.shape)], axis=-1)[empty]
    down = rays @ R[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (floor.height - p[2]) / down
    hit = (down < 0.0) & (t > 0.0) & (t <= camera.far)
    t = t[hit]
    x = p[0] + t * (rays[hit] @ R[0])
    y = p[1] + t * (rays[hit] @ R[1])
    odd = (np.floor(x / floor.tile) + np.floor(y / floor.tile)).astype(np.int64) % 2 == 1
    rows, cols = np.nonzero(empty)
    rows, cols = rows[hit], cols[hit]
    rgb[rows, cols] = np.where(odd[:, None], np.array(floor.dark, np.uint8), np.array(floor.light, np.uint8))
    z = t.astype(np.float32)
    z[t < camera.depth_min] = -np.inf
    z[t > camera.depth_max] = np.inf
    depth[rows, cols] = z


def _look(yaw: float, pitch: float) -> np.ndarray:
    """The optical frame (x right, y down, z forward) of a camera turned ``yaw`` and pitched ``pitch`` down."""
    level = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # z forward along world x
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    return Rz @ Ry @ level


def _compare(floor, camera, p, R, rng):
    """Both on the same frame; returns the reference's depth where the floor pass worked (0 elsewhere)."""
    depth = np.full((camera.height, camera.width), np.nan, np.float32)
    drawn = rng.random(depth.shape) < 0.3  # pixels the renderer drew: left as they are
    depth[drawn] = rng.uniform(0.6, 3.0, drawn.sum())
    rgb = rng.integers(0, 255, (camera.height, camera.width, 3), dtype=np.uint8)
    want_rgb, want_depth = rgb.copy(), depth.copy()
    reference_draw(floor, camera, p, R, want_rgb, want_depth)
    floor.draw(camera, p, R, rgb, depth)
    np.testing.assert_array_equal(depth, want_depth)  # NaN where neither hit, +-inf past the limits, as before
    differ = np.any(rgb != want_rgb, axis=-1)
    assert differ.sum() <= 0.001 * differ.size, differ.sum()  # a tile's edge may round either way
    assert np.all(rgb[drawn] == want_rgb[drawn]) and np.all(depth[drawn] == want_depth[drawn])
    return np.where(drawn, 0.0, want_depth)  # what the floor pass gave (0 where the renderer drew)


CAMERA = PinholeCamera.from_vertical_fov(320, 240, 60.0, depth_min=0.5, depth_max=4.0)


@pytest.mark.parametrize("seed", range(6))
def test_the_compiled_floor_matches_the_array_version(seed):
    rng = np.random.default_rng(seed)
    floor = CheckerFloor(height=rng.uniform(-0.1, 0.1), tile=rng.choice([0.5, 1.0]))
    p = np.array([rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0), rng.uniform(0.8, 1.8)])  # negative tiles too
    floor_depth = _compare(floor, CAMERA, p, _look(rng.uniform(-np.pi, np.pi), rng.uniform(0.3, 1.2)), rng)
    assert (np.isfinite(floor_depth) & (floor_depth > 0)).sum() > 1000  # the case has floor in view


def test_the_compiled_floor_keeps_the_limits_and_the_sky():
    rng = np.random.default_rng(7)
    # near the horizon: nothing above it, the far floor past depth_max
    far = _compare(CheckerFloor(), CAMERA, np.array([0.2, -0.4, 1.5]), _look(0.3, 0.1), rng)
    assert np.isnan(far).sum() > 1000 and np.isposinf(far).sum() > 1000
    # close above the floor, looking down: nearer than depth_min
    near = _compare(CheckerFloor(), CAMERA, np.array([-1.3, 2.1, 0.3]), _look(-2.0, 1.3), rng)
    assert np.isneginf(near).sum() > 1000
