"""The head camera renders what its CameraInfo says: known 3-D points land on the expected pixels."""
import numpy as np
import pybullet
import pybullet_data
import pytest

from bow_cloth_control import interface as bow
from bow_cloth_control.resources import urdf_path
from bow_sim_bridge.camera import PinholeCamera
from bow_sim_bridge.unicycle import Pose2D
from bow_sim_bridge.world import BowWorld, new_client

NEUTRAL = [0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0] * 2
# sphere centres in the optical frame [m]: centre, off-axis in all four quadrants
POINTS = [(0.0, 0.0, 1.5), (0.35, -0.2, 2.0), (-0.4, 0.25, 1.6), (0.5, 0.3, 2.5), (-0.3, -0.3, 1.2)]
RADIUS = 0.03


@pytest.fixture(scope="module")
def world():
    w = BowWorld(new_client(), urdf_path(), 1 / 240, np.array(NEUTRAL))
    w.floor = None  # empty background
    return w


def _sphere(world, p_world):
    c = world.client
    vs = c.createVisualShape(pybullet.GEOM_SPHERE, radius=RADIUS, rgbaColor=[1, 0, 0, 1])
    return c.createMultiBody(baseMass=0, baseVisualShapeIndex=vs, basePosition=list(p_world))


@pytest.mark.parametrize("camera", [
    PinholeCamera.from_vertical_fov(320, 240, 60.0),
    PinholeCamera.from_vertical_fov(640, 480, 60.0),
    PinholeCamera(200, 150, fx=150.0, fy=170.0, cx=90.3, cy=80.7),  # asymmetric: checks every matrix entry
], ids=["320x240", "640x480", "asymmetric"])
def test_points_project_to_expected_pixels(world, camera):
    p_cam0, R_cam = world.link_pose(bow.FRAME_CAMERA_OPTICAL)
    for p_c in POINTS:
        expected = camera.project(np.array(p_c))[0]
        if not (0 <= expected[0] < camera.width and 0 <= expected[1] < camera.height):
            continue
        body = _sphere(world, p_cam0 + R_cam @ np.array(p_c))
        try:
            _, depth = world.render(camera)
        finally:
            world.client.removeBody(body)
        v, u = np.nonzero(np.isfinite(depth))
        assert u.size > 10, f"sphere at {p_c} not rendered"
        centroid = np.array([u.mean(), v.mean()])
        np.testing.assert_allclose(centroid, expected, atol=0.35)
        # the nearest surface point is about r in front of the centre (tessellated sphere: 3 mm)
        assert depth[np.isfinite(depth)].min() == pytest.approx(p_c[2] - RADIUS, abs=3e-3)


def test_depth_conventions(world):
    camera = PinholeCamera.from_vertical_fov(64, 48, 60.0, depth_min=1.3, depth_max=4.5)
    p_cam0, R_cam = world.link_pose(bow.FRAME_CAMERA_OPTICAL)
    body = _sphere(world, p_cam0 + R_cam @ np.array([0.0, 0.0, 1.0]))  # nearer than depth_min
    try:
        rgb, depth = world.render(camera)
    finally:
        world.client.removeBody(body)
    assert rgb.shape == (48, 64, 3) and rgb.dtype == np.uint8 and depth.dtype == np.float32
    assert np.isneginf(depth[24, 32]) and np.isnan(depth[0, 0])  # too near; no return


def test_depth_from_zbuffer_inverts_the_projection():
    camera = PinholeCamera.from_vertical_fov(4, 4, 60.0, near=0.05, far=10.0, depth_min=0.0, depth_max=100.0)
    z = np.array([0.06, 0.5, 1.0, 3.3, 9.9])
    n, f = camera.near, camera.far
    P = np.array(camera.projection_matrix_gl()).reshape(4, 4).T
    z_ndc = (P[2, 2] * -z + P[2, 3]) / z  # OpenGL: clip z / clip w, w = z
    zbuf = 0.5 * (z_ndc + 1.0)
    np.testing.assert_allclose(camera.depth_from_zbuffer(zbuf), z, rtol=1e-6)
    assert f > n


def test_the_drawn_floor_is_pybullets_own_plane():
    """The ray-cast floor against TinyRenderer drawing pybullet_data's plane.urdf (the floor it replaces), the
    robot hidden, from a turned base and head, with both depth limits inside the view."""
    camera = PinholeCamera.from_vertical_fov(160, 120, 60.0, depth_min=1.8, depth_max=3.0)
    w = BowWorld(new_client(), urdf_path(), 1 / 240, np.array(NEUTRAL), Pose2D(0.3, -0.7, 0.4), head_pan=0.5)
    for link in range(-1, w.client.getNumJoints(w.robot)):
        w.client.changeVisualShape(w.robot, link, rgbaColor=[0, 0, 0, 0])
    drawn_rgb, drawn_depth = w.render(camera)
    w.floor = None
    w.client.setAdditionalSearchPath(pybullet_data.getDataPath())
    w.client.loadURDF("plane.urdf")
    rgb, depth = w.render(camera)
    for z in (depth, drawn_depth):  # the view holds the floor too near, in range, too far, and beyond the far plane
        assert np.isneginf(z).any() and np.isfinite(z).any() and np.isposinf(z).any() and np.isnan(z).any()
    # the texture is sampled at the tiles' edges differently from the exact tile of a pixel's centre
    differ = np.any(rgb != drawn_rgb, axis=2)
    assert differ.mean() < 0.01, differ.mean()
    same_kind = (np.isnan(depth) == np.isnan(drawn_depth)) & (np.isneginf(depth) == np.isneginf(drawn_depth)) \
        & (np.isposinf(depth) == np.isposinf(drawn_depth))
    assert same_kind.mean() > 0.995, same_kind.mean()  # pixels on a limit's edge: the z-buffer's rounding
    both = np.isfinite(depth) & np.isfinite(drawn_depth)
    np.testing.assert_allclose(drawn_depth[both], depth[both], atol=1e-3)
