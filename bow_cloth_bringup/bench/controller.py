"""Benchmark of one control step (both controller nodes' arithmetic) against a reference step."""
from __future__ import annotations

import math
import statistics
import time
from types import SimpleNamespace

import general_robotics_toolbox as rox
import numpy as np

from bow_cloth_bringup.shipped import shipped_parameters
from bow_cloth_control import reference
from bow_cloth_control.predictive import PlannerSettings, PredictiveLayer, TwistModel, in_base, rollout
from bow_cloth_control.reach import read_reach
from bow_cloth_control.resources import config_file
from bow_cloth_control.task_frame import TaskFrame, task_frame
from bow_cloth_control.wholebody_qp import QpSolver, build_qp
from bow_cloth_control.wholebody_qp_node import build_controller
from bow_sim_bridge.fake_bow_node import CARRY_ARMS
from bow_sim_bridge.unicycle import Pose2D, integrate


def controller(seconds: float = 4.0) -> dict:
    """One control step (FK + Jacobians + task law + line-of-sight and person rows + QP build + proxsuite solve),
    as the two controller nodes run it with their shipped parameters, on a 60 s closed loop at 100 Hz over the
    kinematic model (a target walking away and turning, the person's hands 0.6 m beyond it; the scenario's inputs
    are made outside the timed step),
    against a reference step in the same process: general-robotics-toolbox's own fwdkin/robotjacobian, the task
    law's readable Python version and an exact KKT solve of the same QP on proxsuite's active set.
    ``reference_ratio`` = our median step / the reference's."""

    c = build_controller(SimpleNamespace(**shipped_parameters("wholebody_qp")))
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
            reference.task_command(c.task, *[x for g in grippers for x in g[:2]], desired)
            ref_problem = build_qp(grippers, q, c.q_nominal, c.T_odom_torso(b), cmd, c.limits, c.weights,
                                   c.sight(q, b, person))
            if result.z is not None:
                x = kkt(ref_problem, result.z)
                refs.append(time.perf_counter() - t1)
                errors.append(float(np.max(np.abs(x - result.u))))
        u = result.u
        q = np.clip(q + u[:14] * dt, c.kin.lower, c.kin.upper)
        base = integrate(base, u[14], u[15], dt)
    def med(xs):
        return statistics.median(xs)
    # the same problems again, back to back through a fresh solver: proxsuite with its data in cache (in the
    # loop, the Python step between two solves evicts it)
    replay = QpSolver(c.solver.n_eq, c.solver.n_in)
    hot = [replay.solve(p).solve_time_us * 1e-6 for p in problems]
    return {**predictive(), "step_us_median": round(med(steps) * 1e6, 1), "qp_us_median": round(med(solves) * 1e6, 1),
            "qp_us_median_back_to_back": round(med(hot) * 1e6, 1),
            "qp_call_us_median": round(med(adapter) * 1e6, 1),
            "step_us_p99": round(float(np.percentile(steps, 99)) * 1e6, 1),
            "overruns_100hz_60s": int(overruns), "reference_step_us_median": round(med(refs) * 1e6, 1),
            "reference_ratio": round(med(steps) / med(refs), 3),
            "qp_max_error_vs_reference": float(f"{max(errors):.3g}"), "qp_relaxed": c.solver.relaxations,
            "qp_failures": c.solver.failures,
            "targets": {"step_us_median": "<= 300", "qp_us_median": "<= 60", "overruns_100hz_60s": "0",
                        "predict_solve_ms_median": "<= 5", "predict_overruns": "0"}}


def predictive(seconds: float = 20.0) -> dict:
    """The predictive layer at its shipped rate on two scenarios of the kinematic model, the plan's base command
    driving the base and the edge chasing the desired frame inside the reach boxes: a person turning in place
    at 11.25 deg/s (the rotate-in-place path) and a frame walking away and turning (as in the step benchmark).
    Counted per solve: its time, and an overrun when it takes longer than its period."""
    reach = read_reach(config_file("edge_reach.json"))
    rate, dt = 10.0, 0.01
    solve_ms, overruns, failures = [], 0, 0
    axis, omega, r = np.array([1.755, 0.0]), math.radians(11.25), 0.65

    def turning(t):
        f = math.pi + omega * t
        return np.array([axis[0] + r * math.cos(f), axis[1] + r * math.sin(f), f + math.pi])

    def walking(t):
        return np.array([0.805 + 0.2 * t, 0.3 * math.sin(0.2 * t), 0.1 * math.sin(0.3 * t)])

    for desired in (turning, walking):
        layer = PredictiveLayer(reach, PlannerSettings(), rate, TwistModel())
        base, edge = np.zeros(3), reach.carry.copy()
        for k in range(int(seconds / dt)):
            t = k * dt
            if k % 7 == 0:  # the camera's ~15 Hz desired frames
                d = desired(t)
                layer.model.add(t, d)
            before = layer.counts["plans"]
            layer.update(t, base, edge)
            if layer.counts["plans"] > before:
                solve_ms.append(layer.plan.solve_ms)
            u = layer.base_command(t)
            base = rollout(base, np.array([u if u is not None else (0.0, 0.0)]), dt)[1]
            target = in_base(base, desired(t))
            edge = edge + np.clip(target - edge, -0.01, 0.01) if reach.contains(target) else edge
        overruns += layer.counts["plan_overruns"]
        failures += layer.counts["plan_failures"]
    return {"predict_solve_ms_median": round(statistics.median(solve_ms), 3),
            "predict_solve_ms_p99": round(float(np.percentile(solve_ms, 99)), 3), "predict_solves": len(solve_ms),
            "predict_rate_hz": rate, "predict_overruns": int(overruns), "predict_failures": int(failures)}
