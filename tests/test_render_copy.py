"""The camera's render copy (the process that draws the fake BOW's head camera) shows what the simulated
world shows: the robot, the person and the sheet where the sheet's solver put them, not where they started."""
import os

import numpy as np
import pytest

from bow_cloth_control.resources import urdf_path
from bow_sim_bridge.camera import PinholeCamera
from bow_sim_bridge.fake_bow_node import CARRY_ARMS
from bow_sim_bridge.render import AsyncRenderer, RenderCopy, SceneConfig, Snapshot, snapshot
from bow_sim_bridge.scene import CoTransportScene, SceneSpec
from bow_sim_bridge.unicycle import Pose2D
from bow_sim_bridge.world import BowWorld, new_client


@pytest.mark.slow  # pybullet or whole nodes: the quick set stays under 2 minutes
def test_render_copy_draws_the_moved_sheet_where_the_world_does():
    camera = PinholeCamera.from_vertical_fov(160, 120, 60.0)
    spec = SceneSpec(start_delay=0.0)
    world = BowWorld(new_client(), urdf_path(), 1.0 / 240.0, np.array(CARRY_ARMS), Pose2D(), 0.0)
    scene = CoTransportScene(world, spec, drawn=True)  # the world draws its own copy of the solver's sheet
    copy = RenderCopy(SceneConfig(str(urdf_path()), tuple(CARRY_ARMS), Pose2D(), 0.0, camera, spec))
    u = np.zeros(14)
    u[1] = u[8] = -0.4  # both shoulders lift: the grippers and the sheet's held edge rise
    for k in range(240):  # 1 s
        world.step(u, 0.0, 0.3)  # and the base turns
        if k % 60 == 59:  # drawn again and again as the sheet changes shape (pybullet takes its rest lengths at
            scene.draw()  # the first sync step: a later one must not pull the nodes towards them)
    np.testing.assert_allclose(scene.drawing.positions(), scene.sheet.positions(), atol=1e-6)  # drawn as simulated
    _, depth_world = world.render(camera)
    _, depth_start = copy.render(snapshot(world, None))  # the robot moved, the sheet and person not given
    _, depth_copy = copy.render(snapshot(world, scene))
    np.testing.assert_allclose(copy.scene.drawing.positions(), scene.sheet.positions(), atol=1e-6)
    def differ(a, b):
        return np.mean(~np.isclose(a, b, atol=0.01, equal_nan=True))
    assert differ(depth_start, depth_world) > 0.01  # the sheet moved in view: a stale one is visible
    assert differ(depth_copy, depth_world) < 0.002


@pytest.mark.slow
def test_closing_with_a_frame_in_flight_lets_the_render_process_exit_by_itself():
    """The in-flight frame (more than a socket buffer) is read before the goodbye, so the child is not left
    blocked on it until the parent kills it."""
    camera = PinholeCamera.from_vertical_fov(320, 240, 60.0)
    renderer = AsyncRenderer(SceneConfig(str(urdf_path()), tuple(CARRY_ARMS), Pose2D(), 0.0, camera, None))
    frame = Snapshot(0.0, np.array(CARRY_ARMS), Pose2D(), 0.0)
    renderer.submit(frame)
    t, rgb, depth = renderer.result(wait=True)
    assert t == 0.0 and rgb.shape == (240, 320, 3) and depth.shape == (240, 320)
    assert rgb.nbytes + depth.nbytes > 256 * 1024  # larger than the Unix socket's default buffer
    renderer.submit(frame)  # and closed before its result is taken
    renderer.close()
    assert renderer._proc.returncode == 0  # exited on the goodbye; a kill would be -9


@pytest.mark.slow  # pybullet or whole nodes: the quick set stays under 2 minutes
def test_the_render_process_runs_at_the_niceness_asked_for():
    """It yields the cores to the physics and the controllers (the fake BOW's camera_process_nice)."""
    camera = PinholeCamera.from_vertical_fov(32, 24, 60.0)
    ours = os.getpriority(os.PRIO_PROCESS, 0)
    for nice in (0, 7):
        renderer = AsyncRenderer(SceneConfig(str(urdf_path()), tuple(CARRY_ARMS), Pose2D(), 0.0, camera, None),
                                 nice=nice)
        try:  # "ready" came after the child set its niceness
            assert os.getpriority(os.PRIO_PROCESS, renderer._proc.pid) == min(19, ours + nice)
        finally:
            renderer.close()
