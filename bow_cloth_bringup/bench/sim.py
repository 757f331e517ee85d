"""Benchmarks of the simulated robot alone: the fake BOW with and without the sheet."""
from __future__ import annotations

import dataclasses
import statistics
import time

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from bow_cloth_control.resources import urdf_path
from bow_sim_bridge.camera import PinholeCamera
from bow_sim_bridge.cloth import BulletCloth, ClothMesh
from bow_sim_bridge.fake_bow_node import CARRY_ARMS, NEUTRAL_ARMS, FakeBow
from bow_sim_bridge.person import PATHS
from bow_sim_bridge.scene import CoTransportScene, SceneSpec
from bow_sim_bridge.world import BowWorld, new_client


def _node_rtf(seconds: float, **params) -> float:
    """Sim seconds per wall second of a fake BOW node running as fast as it can with ``params``."""

    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = FakeBow(context=ctx, autostart=False, parameter_overrides=[
            Parameter(k, value=v) for k, v in dict(real_time_factor=0.0, **params).items()])
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        node.start()
        ex.spin_once(timeout_sec=0.5)  # warm-up
        sim0, wall0 = node.sim_time, time.monotonic()
        while time.monotonic() - wall0 < seconds:
            ex.spin_once(timeout_sec=0.05)
        rtf = (node.sim_time - sim0) / (time.monotonic() - wall0)
        ex.remove_node(node)
        node.destroy_node()
        ex.shutdown()
    finally:
        rclpy.try_shutdown(context=ctx)
    return round(rtf, 2)


def _bare_sheet_ms(triangles, steps: int = 480) -> float:
    """Median wall time [ms] of one 240 Hz Bullet step of the 31 x 31 sheet written with ``triangles``, alone in
    an empty world, its four corners anchored (no robot, no grasp update): what the mesh itself costs."""

    mesh = ClothMesh.build()
    mesh = dataclasses.replace(mesh, triangles=np.asarray(triangles),
                               patches={c: np.array([k]) for c, k in mesh.corners.items()})
    client = new_client()
    try:
        client.setGravity(0, 0, -9.81)
        client.setTimeStep(1.0 / 240.0)
        T = np.eye(4)
        T[2, 3] = 1.0
        BulletCloth(client, mesh, T)
        samples = []
        for _ in range(steps):
            t0 = time.perf_counter()
            client.stepSimulation()
            samples.append(time.perf_counter() - t0)
    finally:
        client.disconnect()
    return round(statistics.median(samples[steps // 5:]) * 1e3, 3)


def _authors_triangles(grid: np.ndarray) -> np.ndarray:
    """The authors' triangulation (Bullet's CreatePatch with generated diagonals): two triangles per grid quad,
    one diagonal alternating from quad to quad; pybullet then adds its bending links two links apart."""
    a, b = grid[:-1, :-1].ravel(), grid[:-1, 1:].ravel()
    c, d = grid[1:, 1:].ravel(), grid[1:, :-1].ravel()
    jj, ii = np.meshgrid(np.arange(grid.shape[0] - 1), np.arange(grid.shape[1] - 1), indexing="ij")
    odd = ((ii + jj) & 1).ravel().astype(bool)[:, None]
    first = np.where(odd, np.stack([a, b, c], 1), np.stack([d, a, b], 1))
    second = np.where(odd, np.stack([a, c, d], 1), np.stack([d, b, c], 1))
    return np.concatenate([first, second])


def cloth(seconds: float = 4.0) -> dict:
    """Fake BOW with the sheet and the person: step time split into robot, sheet and rendering, grasp error,
    and the real-time factor of the whole node (robot, sheet, person, 320x240 RGB-D camera at 15 Hz).

    ``cloth_step_ms``: one Bullet step of the 31 x 31 sheet (2-neighbourhood) with its grasp update;
    ``grasp_error_mm_max``: largest distance of a grasped node from its gripper or glove over 4 s of the
    backwards turn with the base following; ``rtf_full`` at the default sheet rate (240 Hz) and
    ``rtf_full_cloth_120hz`` at the authors' 120 Hz; ``bare_sheet_ms`` and ``bare_sheet_authors_mesh_ms``: one
    Bullet step of the sheet alone in an empty world as shipped (both diagonals) and as the authors' CreatePatch
    wrote it (one alternating diagonal), in the same process.
    """

    world = BowWorld(new_client(), urdf_path(), 1 / 240, np.array(CARRY_ARMS))
    scene = CoTransportScene(world, SceneSpec(path=PATHS["backwards_turn"], start_delay=0.5))
    hooks = list(world.before_physics)
    world.before_physics.clear()  # time the parts one by one: the robot alone, then the sheet's grasp update
    world.physics_every = 10**9  # and its Bullet step, called here
    robot, grasp, physics, errors = [], [], [], []
    for k in range(4 * 240):
        t0 = time.perf_counter()
        world.step(np.zeros(14), 0.25 if world.time > 0.5 else 0.0, 0.0)  # robot + an empty Bullet step
        t1 = time.perf_counter()
        for hook in hooks:
            hook(world.time)
        t2 = time.perf_counter()
        world.client.stepSimulation()
        t3 = time.perf_counter()
        robot.append(t1 - t0)
        grasp.append(t2 - t1)
        physics.append(t3 - t2)
        if k % 8 == 0:
            errors.append(scene.grasp_error())
    camera = PinholeCamera.from_vertical_fov(320, 240, 60.0)
    renders = []
    for _ in range(10):
        t0 = time.perf_counter()
        world.render(camera)
        renders.append(time.perf_counter() - t0)
    def ms(xs):
        return round(statistics.median(xs) * 1e3, 3)
    figures = {"robot_step_ms": ms(robot), "cloth_grasp_update_ms": ms(grasp), "cloth_physics_ms": ms(physics),
               "cloth_step_ms": round(ms(grasp) + ms(physics), 3), "render_320x240_ms": ms(renders),
               "grasp_error_mm_max": round(max(errors) * 1e3, 6)}
    # what the mesh costs, same process: the shipped sheet (both diagonals) and the authors' (one alternating
    # diagonal), each alone in an empty world; pybullet adds its bending links to either

    shipped = ClothMesh.build()
    figures["bare_sheet_ms"] = _bare_sheet_ms(shipped.triangles)
    figures["bare_sheet_authors_mesh_ms"] = _bare_sheet_ms(_authors_triangles(shipped.grid))
    print({k: v for k, v in figures.items()}, flush=True)
    common = dict(person_path="backwards_turn", camera_rate=15.0, camera_width=320, camera_height=240)
    figures["rtf_full"] = _node_rtf(seconds, **common)
    print(f"rtf_full: {figures['rtf_full']}", flush=True)
    figures["rtf_full_cloth_120hz"] = _node_rtf(seconds, cloth_rate=120.0, **common)
    print(f"rtf_full_cloth_120hz: {figures['rtf_full_cloth_120hz']}", flush=True)
    figures["targets"] = {"rtf_full": ">= 1.5", "cloth_step_ms": "< 1.5", "grasp_error_mm_max": "< 5"}
    return figures


def fake_bow(seconds: float = 4.0) -> dict:
    """Fake BOW without the sheet: physics step time and real-time factors with and without the camera.

    ``physics_step_ms``: median wall time of one 240 Hz step of the world core (no ROS). ``rtf_*``: sim
    seconds per wall second of the whole node (physics, /clock, state at 120 Hz, images, diagnostics)
    running as fast as it can (``real_time_factor`` 0), the camera at 15 Hz of sim time.
    """

    world = BowWorld(new_client(), urdf_path(), 1 / 240, np.array(NEUTRAL_ARMS))
    u = np.full(14, 0.1)
    samples = []
    for _ in range(2000):
        t0 = time.perf_counter()
        world.step(u * np.sign(np.sin(world.time)), 0.3, 0.1)
        samples.append(time.perf_counter() - t0)
    figures = {"physics_step_ms": round(statistics.median(samples) * 1e3, 4)}

    cases = {"rtf_no_camera": (0.0, 320, 240), "rtf_camera_320x240": (15.0, 320, 240),
             "rtf_camera_640x480": (15.0, 640, 480)}
    for key, (rate, width, height) in cases.items():
        figures[key] = _node_rtf(seconds, cloth=False, camera_rate=rate, camera_width=width, camera_height=height)
        print(f"{key}: {figures[key]}", flush=True)
    figures["targets"] = {"rtf_no_camera": ">= 5", "rtf_camera_320x240": ">= 1.5"}
    return figures
