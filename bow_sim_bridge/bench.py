"""Benchmarks of the simulated robot (``bow-cloth bench NAME``); each returns a dict of figures."""
from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np


def _node_rtf(seconds: float, **params) -> float:
    """Sim seconds per wall second of a fake BOW node running as fast as it can with ``params``."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from bow_sim_bridge.fake_bow_node import FakeBow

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
    import dataclasses

    from bow_sim_bridge.cloth import BulletCloth, ClothMesh
    from bow_sim_bridge.world import new_client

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
    import numpy as np

    from bow_cloth_control.resources import urdf_path
    from bow_sim_bridge.camera import PinholeCamera
    from bow_sim_bridge.fake_bow_node import CARRY_ARMS
    from bow_sim_bridge.person import PATHS
    from bow_sim_bridge.scene import CoTransportScene, SceneSpec
    from bow_sim_bridge.world import BowWorld, new_client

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
    ms = lambda xs: round(statistics.median(xs) * 1e3, 3)
    figures = {"robot_step_ms": ms(robot), "cloth_grasp_update_ms": ms(grasp), "cloth_physics_ms": ms(physics),
               "cloth_step_ms": round(ms(grasp) + ms(physics), 3), "render_320x240_ms": ms(renders),
               "grasp_error_mm_max": round(max(errors) * 1e3, 6)}
    # what the mesh costs, same process: the shipped sheet (both diagonals) and the authors' (one alternating
    # diagonal), each alone in an empty world; pybullet adds its bending links to either
    from bow_sim_bridge.cloth import ClothMesh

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
    import numpy as np

    from bow_cloth_control.resources import urdf_path
    from bow_sim_bridge.fake_bow_node import NEUTRAL_ARMS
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
        figures[key] = _node_rtf(seconds, cloth=False, camera_rate=rate, camera_width=width, camera_height=height)
        print(f"{key}: {figures[key]}", flush=True)
    figures["targets"] = {"rtf_no_camera": ">= 5", "rtf_camera_320x240": ">= 1.5"}
    return figures


def perception(seconds: float = 4.0) -> dict:
    """Hand extraction on fake-BOW frames against the simulator's ground truth.

    The person backs up along ``backwards_turn``; the robot follows from t = 2 s (hands 1.2-1.6 m from the camera);
    frames are rendered at 320x240 (the fake BOW's default) and 640x480. Errors are of the detector
    (no filter), hands in odom from the exact camera pose; ``frame_ms_median`` is detect_hands on a
    640x480 pair. Keys: hand_error_mm_rms, task_frame_position_mm, task_frame_orientation_deg, width_mm
    (maxima over frames, at 640x480), the same at 320x240 with suffix ``_320``.
    """
    import numpy as np

    from bow_cloth_control.resources import urdf_path
    from bow_cloth_control.task_frame import task_frame
    from bow_cloth_perception.hands import detect_hands
    from bow_sim_bridge.camera import PinholeCamera
    from bow_sim_bridge.fake_bow_node import CARRY_ARMS
    from bow_sim_bridge.person import PATHS
    from bow_sim_bridge.scene import CoTransportScene, SceneSpec
    from bow_sim_bridge.world import BowWorld, new_client

    world = BowWorld(new_client(), urdf_path(), 1 / 240, np.array(CARRY_ARMS), physics_every=2)
    scene = CoTransportScene(world, SceneSpec(path=PATHS["backwards_turn"], start_delay=0.5))
    cameras = {"": PinholeCamera.from_vertical_fov(640, 480, 60.0), "_320": PinholeCamera.from_vertical_fov(320, 240, 60.0)}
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


def controller(seconds: float = 4.0) -> dict:
    """One control step (FK + Jacobians + task law + line-of-sight rows + QP build + proxsuite solve), as the
    two controller nodes run it, on a 60 s closed loop at 100 Hz over the kinematic model (a target walking
    away and turning, the person's hands 0.6 m beyond it; the scenario's inputs are made outside the timed step),
    against a reference step in the same process: general-robotics-toolbox's own fwdkin/robotjacobian, the task
    law's readable Python version and an exact KKT solve of the same QP on proxsuite's active set.
    ``reference_ratio`` = our median step / the reference's."""
    import general_robotics_toolbox as rox
    import numpy as np

    from bow_cloth_control.controller import WholeBodyController
    from bow_cloth_control.task_frame import TaskFrame, task_frame
    from bow_cloth_control.wholebody_qp import QpSolver, build_qp
    from bow_sim_bridge.fake_bow_node import CARRY_ARMS
    from bow_sim_bridge.unicycle import Pose2D, integrate

    c = WholeBodyController()
    q, base = np.array(CARRY_ARMS), Pose2D()
    c.capture(q, (0.0, 0.0, 0.0))
    f0 = task_frame(*[g[1] for g in c.kin.grippers(q, (0.0, 0.0, 0.0))])
    dt = 0.01

    def target(t):
        yaw = 0.1 * np.sin(0.3 * t)
        return TaskFrame(f0.p + [0.2 * t, 0.3 * np.sin(0.2 * t), 0.0], rox.R2q(rox.rot([0, 0, 1], yaw)), f0.w)

    def kkt(p, z, tol=1e-7):
        rows = np.flatnonzero(np.abs(z) > tol)
        A = np.vstack([p.A, p.C[rows]])
        b = np.concatenate([p.b, np.where(z[rows] < 0, p.l[rows], p.u[rows])])
        m = len(b)
        K = np.block([[p.H, A.T], [A, np.zeros((m, m))]])
        return np.linalg.solve(K, np.concatenate([-p.g, b]))[:16]

    def hands(t):  # the person's hands 0.6 m ahead of the target frame, as the nodes see them
        f = target(t)
        return np.array(f.hands()) + f.R[:, 0] * 0.6

    steps, solves, adapter, refs, errors, overruns, problems = [], [], [], [], [], 0, []
    for k in range(6000):
        b = (base.x, base.y, base.theta)
        person, desired = hands(k * dt), target(k * dt)  # the scenario's inputs, not part of the step
        t0 = time.perf_counter()
        grippers, cmd = c.tick_task(q, b, desired)
        sight = c.sight(q, b, person)  # the line-of-sight rows, as in the QP node
        problem = build_qp(grippers, q, c.q_nominal, c.T_odom_torso(b), cmd, c.limits, c.weights, sight)
        result = c.solver.solve(problem)
        step = time.perf_counter() - t0
        steps.append(step)
        problems.append(problem)
        solves.append(result.solve_time_us * 1e-6)
        adapter.append(result.wall_time_us * 1e-6)
        overruns += step > dt
        if k % 20 == 0:  # the reference step, on the same state
            t1 = time.perf_counter()
            for chain, qq in ((c.kin.left, q[:7]), (c.kin.right, q[7:])):
                rox.fwdkin(chain.robot, np.clip(qq, chain.lower, chain.upper))
                rox.robotjacobian(chain.robot, qq)
            c.task.command_reference(*[x for g in grippers for x in g[:2]], desired)
            ref_problem = build_qp(grippers, q, c.q_nominal, c.T_odom_torso(b), cmd, c.limits, c.weights,
                                   c.sight(q, b, person))
            if result.z is not None:
                x = kkt(ref_problem, result.z)
                refs.append(time.perf_counter() - t1)
                errors.append(float(np.max(np.abs(x - result.u))))
        u = result.u
        q = np.clip(q + u[:14] * dt, c.kin.lower, c.kin.upper)
        base = integrate(base, u[14], u[15], dt)
    med = lambda xs: statistics.median(xs)
    # the same problems again, back to back through a fresh solver: proxsuite with its data in cache (in the
    # loop, the Python step between two solves evicts it)
    replay = QpSolver(c.solver.n_eq, c.solver.n_in)
    hot = [replay.solve(p).solve_time_us * 1e-6 for p in problems]
    return {"step_us_median": round(med(steps) * 1e6, 1), "qp_us_median": round(med(solves) * 1e6, 1),
            "qp_us_median_back_to_back": round(med(hot) * 1e6, 1),
            "qp_call_us_median": round(med(adapter) * 1e6, 1),
            "step_us_p99": round(float(np.percentile(steps, 99)) * 1e6, 1),
            "overruns_100hz_60s": int(overruns), "reference_step_us_median": round(med(refs) * 1e6, 1),
            "reference_ratio": round(med(steps) / med(refs), 3),
            "qp_max_error_vs_reference": float(f"{max(errors):.3g}"), "qp_relaxed": c.solver.relaxations,
            "qp_failures": c.solver.failures,
            "targets": {"step_us_median": "<= 300", "qp_us_median": "<= 60", "overruns_100hz_60s": "0"}}


def planner(seconds: float = 4.0) -> dict:
    """Eq. 4: one V evaluation (move + settle from a warm start), one full cell optimisation, one table lookup,
    and V at the optimum for the paper's grip (hands 0.4 m apart, level) from the shipped table."""
    import math

    import numpy as np

    from bow_cloth_control.resources import config_dir
    from bow_cloth_planner.optimal_pose import RobotPose, SheetEvaluator, optimise_cell
    from bow_cloth_planner.table import PoseTable

    ev = SheetEvaluator()
    t = []
    for k in range(5):
        t0 = time.perf_counter()
        ev.evaluate(0.4, 0.0, RobotPose(0.58 + 0.002 * k, 0.0, 0.39))
        t.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    cell = optimise_cell(0.35, math.radians(10), ev)
    cell_s = time.perf_counter() - t0
    table = PoseTable.load(config_dir() / "pose_lookup.json")
    rng = np.random.default_rng(0)
    queries = [(rng.uniform(0.2, 0.55), rng.uniform(-0.5, 0.5)) for _ in range(2000)]
    t0 = time.perf_counter()
    for w, a in queries:
        table.lookup(w, a)
    lookup_us = (time.perf_counter() - t0) / len(queries) * 1e6
    i = int(np.argmin(np.abs(table.w - 0.4)))
    j = int(np.argmin(np.abs(table.alpha)))
    return {"v_eval_s": round(statistics.median(t), 3), "cell_opt_s": round(cell_s, 2),
            "cell_opt_evaluations": cell.evaluations, "lookup_us": round(lookup_us, 2),
            "v_opt_paper_grip": float(f"{table.V[i, j]:.4g}"), "v_paper": 0.108,
            "table_build_s": table.metadata.get("build_time_s"), "table_cells": int(table.V.size),
            "targets": {"table_build_s": "<= 900", "lookup_us": "<= 50"}}


def cotransport(seconds: float = 4.0) -> dict:
    """The whole graph on the backwards corner turn (26 s of path): real-time factor in one process and as
    separate processes, with each process's CPU share. ``seconds`` is unused: the run is the path.

    Target: less wall time than sim time (real-time factor > 1) with every node running.
    """
    import tempfile

    from bow_sim_bridge.cotransport import RunConfig, run

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for mode, processes in (("one_process", False), ("processes", True)):
            s = run(RunConfig(path="backwards_turn", out=f"{tmp}/{mode}", processes=processes, quiet=True,
                              real_time_factor=2.0))
            out[f"{mode}_real_time_factor"] = s["real_time_factor"]
            out[f"{mode}_wall_time_s"] = s["wall_time_s"]
            out[f"{mode}_sim_time_s"] = s["sim_time_s"]
            out[f"{mode}_completed"] = s["completed"]
            out[f"{mode}_cpu_share"] = s["cpu_share"]
            print(f"{mode}: RTF {s['real_time_factor']}, {s['sim_time_s']} s sim in {s['wall_time_s']} s wall, "
                  f"CPU share {s['cpu_share']}", flush=True)
    return out


def soak(seconds: float = 1800.0) -> dict:
    """The whole graph for ``seconds`` of sim time (default 30 min) with the person shuttling back and forth,
    every node its own process, camera images not recorded: each process's resident memory after warm-up
    (first fifth) and the image -> desired-frame latency in the first and the last fifth of the run.

    Targets: memory flat within a few percent after warm-up; no growth in latency.
    """
    import tempfile

    import yaml

    from bow_sim_bridge.cotransport import RunConfig, run
    from bow_sim_bridge.metrics import trace_from_recording
    from bow_sim_bridge.person import shuttle_path

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "shuttle.yaml"
        path.write_text(yaml.safe_dump(shuttle_path(seconds), sort_keys=False))
        s = run(RunConfig(path=str(path), out=f"{tmp}/soak", processes=True, quiet=True, keyframes=(),
                          record_images=False, real_time_factor=2.0, memory_period=max(2.0, seconds / 100)))
        trace, _, _ = trace_from_recording(Path(tmp) / "soak" / "recording.mcap")
    return soak_figures(s, trace.arrays()["desired"])


def soak_figures(summary: dict, desired: np.ndarray) -> dict:
    """Memory growth after warm-up per process [%] and latency medians early vs late, from a run."""
    out = {"sim_time_s": summary["sim_time_s"], "wall_time_s": summary["wall_time_s"],
           "completed": summary["completed"], "reason": summary["reason"]}
    for name, samples in summary["memory_mb"].items():
        mb = np.array([m for _, m in samples])
        if len(mb) < 5:
            continue
        warm = mb[len(mb) // 5:]
        out[f"memory_{name}_mb"] = float(warm[-1])
        out[f"memory_{name}_growth_pct"] = float(100.0 * (warm[-1] - warm[0]) / warm[0])
    if len(desired) >= 10:
        lat = desired[:, 1] - desired[:, 0]
        k = len(lat) // 5
        out["latency_first_fifth_median_s"] = float(np.median(lat[:k]))
        out["latency_last_fifth_median_s"] = float(np.median(lat[-k:]))
    return out


BENCHMARKS = {"fake-bow": fake_bow, "cloth": cloth, "perception": perception, "controller": controller,
              "planner": planner, "cotransport": cotransport, "soak": soak}
