"""Benchmarks of the simulated robot (``bow-cloth bench NAME``); each returns a dict of figures."""
from __future__ import annotations

import statistics
import time


def fake_bow(seconds: float = 4.0) -> dict:
    """Fake BOW without cloth: physics step time and real-time factors with and without the camera.

    ``physics_step_ms``: median wall time of one 240 Hz step of the world core (no ROS). ``rtf_*``: sim
    seconds per wall second of the whole node (physics, /clock, state at 120 Hz, images, diagnostics)
    running as fast as it can (``real_time_factor`` 0), the camera at 15 Hz of sim time.
    """
    import numpy as np
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from bow_cloth_control.resources import urdf_path
    from bow_sim_bridge.fake_bow_node import NEUTRAL_ARMS, FakeBow
    from bow_sim_bridge.world import BowWorld, new_client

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
        ctx = Context()
        rclpy.init(context=ctx)
        try:
            node = FakeBow(context=ctx, autostart=False, parameter_overrides=[
                Parameter("real_time_factor", value=0.0), Parameter("camera_rate", value=rate),
                Parameter("camera_width", value=width), Parameter("camera_height", value=height)])
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node)
            node.start()
            ex.spin_once(timeout_sec=0.5)  # warm-up
            sim0, wall0 = node.sim_time, time.monotonic()
            while time.monotonic() - wall0 < seconds:
                ex.spin_once(timeout_sec=0.05)
            figures[key] = round((node.sim_time - sim0) / (time.monotonic() - wall0), 2)
            ex.remove_node(node)
            node.destroy_node()
            ex.shutdown()
        finally:
            rclpy.try_shutdown(context=ctx)
        print(f"{key}: {figures[key]}", flush=True)
    figures["targets"] = {"rtf_no_camera": ">= 5", "rtf_camera_320x240": ">= 1.5"}
    return figures


BENCHMARKS = {"fake-bow": fake_bow}
