"""Benchmarks of the simulated robot: the fake BOW with and without the sheet, and the sheet's solver."""
from __future__ import annotations

import math
import statistics
import time

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter

from bow_cloth_control.executor import LeanExecutor
from bow_cloth_control.resources import urdf_path
from bow_sim_bridge.camera import PinholeCamera
from bow_sim_bridge.cloth import BulletCloth, ClothMesh, SheetSettings
from bow_sim_bridge.fake_bow_node import CARRY_ARMS, NEUTRAL_ARMS, FakeBow
from bow_sim_bridge.person import PATHS
from bow_sim_bridge.scene import CoTransportScene, SceneSpec
from bow_sim_bridge.sheet_solver import SheetSolver
from bow_sim_bridge.world import BowWorld, new_client


def _node_rtf(seconds: float, **params) -> float:
    """Sim seconds per wall second of a fake BOW node running as fast as it can with ``params``."""

    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = FakeBow(context=ctx, autostart=False, parameter_overrides=[
            Parameter(k, value=v) for k, v in dict(real_time_factor=0.0, **params).items()])
        ex = LeanExecutor(context=ctx)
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


def _carried(mesh: ClothMesh, z: float = 1.0) -> dict:
    """corner -> T_world_carrier (4, 4) of carriers at the flat sheet's corners, ``z`` [m] up."""
    out = {}
    for corner, k in mesh.corners.items():
        T = np.eye(4)
        T[:3, 3] = mesh.rest[k] + [0.0, 0.0, z]
        out[corner] = T
    return out


def _grip(start: dict, apart: float, mesh: ClothMesh) -> dict:
    """The carriers with the person's pair moved towards the robot's until the parties are ``apart`` [m]."""
    out = {c: T.copy() for c, T in start.items()}
    for c in ("human_left", "human_right"):
        out[c][0, 3] -= mesh.spec.span - apart
    return out


def _drive(sheets, start: dict, goal: dict, steps: int, ramp: int) -> None:
    """Move the carriers from ``start`` to ``goal`` over ``ramp`` steps, stepping each of ``sheets`` (callables
    taking the carrier poses) ``steps`` times."""
    for k in range(1, steps + 1):
        a = min(1.0, k / ramp)
        poses = {c: (1 - a) * start[c] + a * goal[c] for c in start}  # translations only: stays rigid
        for step in sheets:
            step(poses)


def pybullet_match(seconds: float = 10.0) -> dict:
    """Our solver with pybullet's hard-coded legacy settings against pybullet's own soft body (``BulletCloth``),
    held alike (hands and grippers level and 0.4 m apart, the parties 0.45 m apart), after ``seconds`` of sim
    time at 1/240 s: the largest node distance [mm] and V of each."""
    mesh = ClothMesh.build()
    T = np.eye(4)
    T[2, 3] = 1.0
    client = new_client()
    client.setGravity(0.0, 0.0, -9.81)
    client.setTimeStep(1.0 / 240.0)
    bullet = BulletCloth(client, mesh, T)
    ours = SheetSolver(mesh, SheetSettings.pybullet_legacy(floor_height=-math.inf), T)
    start = _carried(mesh)
    for c, Tc in start.items():
        bullet.attach(c, Tc)
        ours.attach(c, Tc)
    bullet.before_step()  # Bullet takes its rest lengths at its first step: the flat sheet's, as ours
    client.stepSimulation()
    ours.step()

    def step_bullet(poses):
        for c, Tc in poses.items():
            bullet.move(c, Tc)
        bullet.before_step()
        client.stepSimulation()

    def step_ours(poses):
        for c, Tc in poses.items():
            ours.move(c, Tc)
        ours.step()

    _drive([step_bullet, step_ours], start, _grip(start, 0.45, mesh), int(seconds * 240), ramp=120)
    p_bullet, p_ours = bullet.positions(), ours.positions()
    client.disconnect()
    return {"equilibrium_match_mm": float(f"{np.max(np.linalg.norm(p_bullet - p_ours, axis=1)) * 1e3:.3g}"),
            "v_pybullet": float(f"{ours.strain_all_links(p_bullet).V:.6g}"),
            "v_ours_pybullet_settings": float(f"{ours.strain_all_links(p_ours).V:.6g}")}


def _sheet_step_ms(steps: int = 2000) -> tuple[float, float]:
    """Median wall time [ms] of one step of the authors' sheet (our solver) and of pybullet's legacy sheet, each
    held by four carriers that move every step (the grasp update included), in the same process."""
    mesh = ClothMesh.build()
    T = np.eye(4)
    T[2, 3] = 1.0
    start = _carried(mesh)
    goal = _grip(start, 0.45, mesh)
    ours = SheetSolver(mesh, None, T)
    client = new_client()
    client.setGravity(0.0, 0.0, -9.81)
    client.setTimeStep(1.0 / 240.0)
    bullet = BulletCloth(client, mesh, T)
    for c, Tc in start.items():
        ours.attach(c, Tc)
        bullet.attach(c, Tc)
    samples = {"ours": [], "pybullet": []}
    for k in range(steps):
        a = 0.5 * (1.0 - math.cos(k * 0.01))  # the person's side swings slowly in and out
        poses = {c: (1 - a) * start[c] + a * goal[c] for c in start}
        t0 = time.perf_counter()
        for c, Tc in poses.items():
            ours.move(c, Tc)
        ours.step()
        t1 = time.perf_counter()
        for c, Tc in poses.items():
            bullet.move(c, Tc)
        bullet.before_step()
        client.stepSimulation()
        t2 = time.perf_counter()
        samples["ours"].append(t1 - t0)
        samples["pybullet"].append(t2 - t1)
    client.disconnect()
    return tuple(round(statistics.median(samples[k][steps // 5:]) * 1e3, 4) for k in ("ours", "pybullet"))


def cloth(seconds: float = 4.0) -> dict:
    """The sheet: our solver against pybullet's, and the fake BOW with the sheet and the person.

    ``sheet_step_ms``: one step of the authors' sheet (kLST 0.1, kDP 0.1, 5 iterations, 9778 links) with its
    grasp update, four carriers moving; ``sheet_step_pybullet_ms``: pybullet's legacy sheet held the same way,
    same process (``sheet_step_ratio`` = ours / pybullet's); ``equilibrium_match_mm``: our solver with
    pybullet's settings against pybullet's sheet at rest (:func:`pybullet_match`); ``grasp_error_mm_max``:
    largest distance of a grasped node from its gripper or glove over 4 s of the backwards turn with the base
    following; ``rtf_no_camera`` and ``rtf_full`` (camera 320x240 at 15 Hz): the whole node, as fast as it goes,
    the person standing and holding the sheet (nothing follows a walk here: the sheet tore ~7.7 s into the walk and
    was no longer stepped, most of a case's sim time).
    """
    mine, theirs = _sheet_step_ms()
    figures = {"sheet_step_ms": mine, "sheet_step_pybullet_ms": theirs, "sheet_step_ratio": round(mine / theirs, 3)}
    print(figures, flush=True)
    figures.update(pybullet_match())
    print(figures, flush=True)
    world = BowWorld(new_client(), urdf_path(), 1 / 240, np.array(CARRY_ARMS))
    scene = CoTransportScene(world, SceneSpec(path=PATHS["backwards_turn"], start_delay=0.5), drawn=True)
    robot, errors = [], []
    for k in range(4 * 240):
        t0 = time.perf_counter()
        world.step(np.zeros(14), 0.25 if world.time > 0.5 else 0.0, 0.0)  # robot, person and (every 2nd) sheet
        robot.append(time.perf_counter() - t0)
        if k % 8 == 0:
            errors.append(scene.grasp_error())
    camera = PinholeCamera.from_vertical_fov(320, 240, 60.0)
    renders = []
    for _ in range(10):
        t0 = time.perf_counter()
        scene.draw()
        world.render(camera)
        renders.append(time.perf_counter() - t0)

    def ms(xs):
        return round(statistics.median(xs) * 1e3, 3)

    figures.update(world_step_ms=ms(robot), render_320x240_ms=ms(renders),
                   grasp_error_mm_max=round(max(errors) * 1e3, 6))
    common = dict(person_path="backwards_turn", person_start_delay=600.0, camera_width=320, camera_height=240)
    figures["rtf_no_camera"] = _node_rtf(seconds, camera_rate=0.0, **common)
    print(f"rtf_no_camera: {figures['rtf_no_camera']}", flush=True)
    figures["rtf_full"] = _node_rtf(seconds, camera_rate=15.0, **common)
    print(f"rtf_full: {figures['rtf_full']}", flush=True)
    figures["targets"] = {"sheet_step_ms": "<= 0.3", "equilibrium_match_mm": "<= 2", "rtf_no_camera": ">= 8",
                          "grasp_error_mm_max": "< 5"}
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
