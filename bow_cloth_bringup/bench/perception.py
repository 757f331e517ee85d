"""Benchmark of hand extraction on fake-BOW frames against the simulator's ground truth."""
from __future__ import annotations

import statistics
import time

import numpy as np

from bow_cloth_control.resources import urdf_path
from bow_cloth_control.task_frame import task_frame
from bow_cloth_perception.hands import detect_hands
from bow_sim_bridge.camera import PinholeCamera
from bow_sim_bridge.fake_bow_node import CARRY_ARMS
from bow_sim_bridge.person import PATHS
from bow_sim_bridge.scene import CoTransportScene, SceneSpec
from bow_sim_bridge.world import BowWorld, new_client


def perception(seconds: float = 4.0) -> dict:
    """Hand extraction on fake-BOW frames against the simulator's ground truth.

    The person backs up along ``backwards_turn``; the robot follows from t = 2 s (hands 1.2-1.6 m from the camera);
    frames are rendered at 320x240 (the fake BOW's default) and 640x480. Errors are of the detector
    (no filter), hands in odom from the exact camera pose; ``frame_ms_median`` is detect_hands on a
    640x480 pair. Keys: hand_error_mm_rms, task_frame_position_mm, task_frame_orientation_deg, width_mm
    (maxima over frames, at 640x480), the same at 320x240 with suffix ``_320``.
    """

    world = BowWorld(new_client(), urdf_path(), 1 / 240, np.array(CARRY_ARMS))
    scene = CoTransportScene(world, SceneSpec(path=PATHS["backwards_turn"], start_delay=0.5))
    cameras = {"": PinholeCamera.from_vertical_fov(640, 480, 60.0),
               "_320": PinholeCamera.from_vertical_fov(320, 240, 60.0)}
    results = {k: {"hand": [], "pos": [], "ang": [], "w": []} for k in cameras}
    times, distances = [], []
    wall0 = time.monotonic()
    while world.time < 8.0 and time.monotonic() - wall0 < 10 * seconds:
        for _ in range(16):  # 15 Hz
            world.step(np.zeros(14), 0.25 if world.time > 2.0 else 0.0, 0.0)
        p_cam, R_cam = world.link_pose("head_camera_optical_frame")
        truth = scene.hands
        distances += [float(np.linalg.norm(h - p_cam)) for h in truth]
        f_gt = task_frame(*truth)
        for key, cam in cameras.items():
            rgb, depth = world.render(cam)
            t0 = time.perf_counter()
            obs = detect_hands(rgb, depth, cam.K)
            if key == "":
                times.append(time.perf_counter() - t0)
            if not all(o.valid for o in obs):
                continue
            est = [R_cam @ o.position + p_cam for o in obs]
            r = results[key]
            r["hand"] += [np.linalg.norm(e - g) for e, g in zip(est, truth)]
            f = task_frame(*est)
            r["pos"].append(np.linalg.norm(f.p - f_gt.p))
            r["ang"].append(np.degrees(np.arccos(np.clip((np.trace(f_gt.R.T @ f.R) - 1) / 2, -1, 1))))
            r["w"].append(abs(f.w - f_gt.w))
    figures = {"frames": len(times), "hand_camera_distance_m": [round(min(distances), 2), round(max(distances), 2)],
               "frame_ms_median": round(statistics.median(times) * 1e3, 3)}
    for key, r in results.items():
        figures[f"hand_error_mm_rms{key}"] = round(float(np.sqrt(np.mean(np.square(r["hand"])))) * 1e3, 2)
        figures[f"task_frame_position_mm{key}"] = round(max(r["pos"]) * 1e3, 2)
        figures[f"task_frame_orientation_deg{key}"] = round(max(r["ang"]), 3)
        figures[f"width_mm{key}"] = round(max(r["w"]) * 1e3, 2)
        figures[f"detected_frames{key}"] = len(r["pos"])
    figures["targets"] = {"hand_error_mm_rms": "<= 10", "task_frame_position_mm": "<= 10",
                          "task_frame_orientation_deg": "<= 2", "width_mm": "<= 10", "frame_ms_median": "<= 5"}
    return figures
