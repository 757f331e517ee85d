"""A scene for the Kinect stand-in: the co-transport's start (the person holding the sheet with the robot) as a
Kinect v2 on the BOW's head sees it, rendered by the fake BOW's world.

The colour camera is the URDF's ``head_camera_optical_frame`` (so the robot's model places it right); the depth
camera sits beside it as :func:`~bow_robot_bridge.registration.nominal_calibration` says (52 mm along x, turned
0.3 deg), both ideal pinholes (the files say zero distortion). The scene is one instant: the stand-in serves it
again and again with fresh depth noise, so the controllers see a person standing still.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pybullet

from bow_cloth_control.interface import FRAME_CAMERA_OPTICAL, N_ARM_JOINTS
from bow_cloth_control.resources import urdf_path
from bow_robot_bridge.registration import KinectCalibration, nominal_calibration
from bow_sim_bridge.camera import PinholeCamera, view_matrix_gl
from bow_sim_bridge.fake_bow_node import CARRY_ARMS
from bow_sim_bridge.scene import CoTransportScene, SceneSpec
from bow_sim_bridge.unicycle import Pose2D
from bow_sim_bridge.world import BowWorld, new_client

PHYSICS_RATE = 240.0  # [Hz] as the fake BOW steps


def scene_calibration() -> KinectCalibration:
    """The nominal Kinect v2 without lens distortion: what the rendered images are."""
    c = nominal_calibration()
    return replace(c, color=replace(c.color, dist=np.zeros(5)), depth=replace(c.depth, dist=np.zeros(5)))


def _camera(intr, depth_max: float = 4.5) -> PinholeCamera:
    K = intr.K
    return PinholeCamera(intr.size[0], intr.size[1], K[0, 0], K[1, 1], K[0, 2], K[1, 2], depth_min=0.0,
                         depth_max=depth_max)


def _render(world: BowWorld, camera: PinholeCamera, p, R) -> tuple[np.ndarray, np.ndarray]:
    _, _, rgba, zbuf, _ = world.client.getCameraImage(
        camera.width, camera.height, viewMatrix=view_matrix_gl(p, R), projectionMatrix=camera.projection_matrix_gl(),
        renderer=pybullet.ER_TINY_RENDERER, flags=pybullet.ER_NO_SEGMENTATION_MASK)
    rgba = np.asarray(rgba, dtype=np.uint8).reshape(camera.height, camera.width, 4)
    depth = camera.depth_from_zbuffer(np.asarray(zbuf).reshape(camera.height, camera.width))
    return rgba, depth


def record_scene(out_dir: str | Path, settle: float = 2.0) -> tuple[Path, Path]:
    """Render the scene after ``settle`` [s] of the sheet hanging between the robot and the person; write
    ``kinect_scene.npz`` (``color_bgra`` (1080, 1920, 4) uint8, ``depth_mm`` (424, 512) uint16, 0: no return) and
    the calibration's iai_kinect2 files in ``kinect_calibration/``. Returns (scene file, calibration folder)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    calib = scene_calibration()
    world = BowWorld(new_client(), str(urdf_path()), 1.0 / PHYSICS_RATE, np.array(CARRY_ARMS), Pose2D(0.0, 0.0, 0.0),
                     0.0)
    scene = CoTransportScene(world, SceneSpec(), drawn=True)
    zero = np.zeros(N_ARM_JOINTS)
    for _ in range(int(round(settle * PHYSICS_RATE))):
        world.step(zero, 0.0, 0.0, None)
        scene.after_robot_step(world.time)
    scene.draw()
    p_c, R_c = world.link_pose(FRAME_CAMERA_OPTICAL)
    rgba, _ = _render(world, _camera(calib.color), p_c, R_c)
    # the depth camera in the colour camera's frame: p_c = R p_d + t, so its origin is t and its axes R
    _, depth = _render(world, _camera(calib.depth), p_c + R_c @ calib.t, R_c @ calib.R)
    world.client.disconnect()
    depth_mm = np.where(np.isfinite(depth) & (depth > 0), np.rint(depth * 1000.0), 0).astype(np.uint16)
    bgra = np.ascontiguousarray(rgba[:, :, [2, 1, 0, 3]])
    scene_file = out / "kinect_scene.npz"
    np.savez_compressed(scene_file, color_bgra=bgra, depth_mm=depth_mm)
    calib.save(out / "kinect_calibration")
    return scene_file, out / "kinect_calibration"
