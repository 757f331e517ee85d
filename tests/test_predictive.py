"""The predictive layer: the person's twist model and the base plan, against exact motion and another solver."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import minimize

from bow_cloth_control.predictive import (
    BasePlanner,
    PlanError,
    PlannerSettings,
    PredictiveLayer,
    Reach,
    Twist,
    TwistModel,
    arc_integral,
    compose,
    in_base,
    planar,
    rollout,
    wrap,
)
from bow_cloth_control.reach import read_reach
from bow_cloth_control.resources import config_file
from bow_cloth_control.task_frame import TaskFrame


def box_reach(x=(0.45, 1.1), y=(-0.5, 0.5), yaw_max=1.5, carry=(0.8, 0.0, 0.0)) -> Reach:
    """The same box of x, y at every yaw up to yaw_max."""
    slices = [[a, *x, *y] for a in np.linspace(0.0, yaw_max, 7)]
    return Reach(np.array(slices), np.asarray(carry, dtype=float))


def euler(pose, body_v, omega, t, steps=20000):
    """The pose after t [s] of a constant twist (body velocity (2,), omega), by small explicit steps."""
    x, y, th = pose
    h = t / steps
    for _ in range(steps):
        c, s = math.cos(th), math.sin(th)
        x, y, th = x + h * (c * body_v[0] - s * body_v[1]), y + h * (s * body_v[0] + c * body_v[1]), th + h * omega
    return np.array([x, y, th])


@pytest.mark.parametrize("omega", [0.0, 0.4, -1.3])
def test_arc_integral_is_the_integral_of_the_rotation(omega):
    for tau in (0.7, -0.5):
        got = arc_integral(0.3, omega, np.array([tau]))[0]
        for i in range(2):
            for j in range(2):
                def f(s, i=i, j=j):
                    a = 0.3 + omega * s
                    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])[i, j]
                assert got[i, j] == pytest.approx(quad(f, 0.0, tau)[0], abs=1e-10)


def test_twist_predicts_the_constant_twist_motion():
    tw = Twist(1.0, np.array([0.2, -0.1, 0.5]), np.array([0.3, -0.1]), 0.6)
    got = tw.at([1.0, 2.5])
    assert got[0] == pytest.approx(tw.pose)
    assert got[1] == pytest.approx(euler(tw.pose, tw.velocity, tw.omega, 1.5), abs=1e-4)


def test_rollout_matches_small_steps():
    inputs = np.array([[0.5, 0.3], [-0.2, 0.0], [0.8, -1.0]])
    got = rollout(np.array([0.1, 0.2, -0.4]), inputs, 0.3)
    pose = np.array([0.1, 0.2, -0.4])
    for k, (v, w) in enumerate(inputs):
        pose = euler(pose, (v, 0.0), w, 0.3, steps=5000)
        assert got[k + 1] == pytest.approx(pose, abs=1e-4)


def samples_of(tw: Twist, times):
    return [(t, p) for t, p in zip(times, tw.at(times))]


def test_the_model_recovers_a_person_turning_in_place():
    """A frame 0.65 m from a turning axis (the rotate-in-place path): body velocity sideways, constant turn."""
    truth = Twist(0.0, np.array([1.1, 0.0, 0.0]), np.array([0.0, -0.65 * 0.196]), 0.196)
    model = TwistModel(window=1.0)
    for t, p in samples_of(truth, np.arange(-1.0, 0.001, 1 / 15)):
        p = p.copy()
        p[2] = wrap(p[2])
        model.add(t, p)
    fit = model.fit()
    assert fit is not None, model.why
    assert fit.omega == pytest.approx(0.196, abs=1e-6)
    assert fit.velocity == pytest.approx(truth.velocity, abs=1e-6)
    ahead = fit.at([2.0])[0]
    assert ahead == pytest.approx(truth.at([2.0])[0], abs=1e-6)


def test_the_model_refuses_what_it_cannot_explain():
    model = TwistModel(window=1.0)
    assert model.fit() is None  # nothing yet
    still = Twist(0.0, np.zeros(3), np.zeros(2), 0.0)
    for t, p in samples_of(still, np.arange(0.0, 1.0, 0.1)):
        model.add(t, p)
    assert model.fit() is not None
    model.add(1.0, np.array([0.4, 0.0, 0.0]))  # the frame jumps 0.4 m in one sample
    assert model.fit() is None and "jumped" in model.why
    model = TwistModel(window=1.0)
    for t in np.arange(0.0, 1.0, 0.05):  # walks out and back: no constant twist
        model.add(t, np.array([0.3 - abs(t - 0.5) * 0.6 * 1.5, 0.0, 0.0]))
    assert model.fit() is None and "does not explain" in model.why
    model.add(0.2, np.zeros(3))  # time went back: the history restarts
    assert len(model.t) == 1


def test_a_straight_walk_is_followed_by_the_base_alone():
    """The desired frame moves straight ahead at 0.2 m/s: the plan drives the base at 0.2 m/s and leaves the edge
    at its carry pose; base (+) edge then lies on the desired frame all along the horizon."""
    reach = box_reach()
    planner = BasePlanner(reach)
    base0 = np.zeros(3)
    desired = Twist(0.0, compose(base0, reach.carry), np.array([0.2, 0.0]), 0.0)
    plan = None
    for k in range(6):  # a few solves: each pass iterates from the last plan
        t = 0.2 * k
        base = base0 + np.array([0.2 * t, 0, 0])
        plan = planner.plan(t, base, reach.carry, desired)
    assert plan.inputs[:, 0] == pytest.approx(0.2, abs=0.01)
    assert plan.inputs[:, 1] == pytest.approx(0.0, abs=0.01)
    T = compose(plan.base, plan.edge)
    assert np.max(np.linalg.norm(T[:, :2] - plan.desired[:, :2], axis=1)) < 0.01


def test_the_plan_keeps_its_limits_on_the_real_unicycle():
    """A person turning in place: every planned input within its limits, every edge inside the arms' reach and the
    base out of the keep-out (checked on the exact arcs, not the linearisation)."""
    reach = read_reach(config_file("edge_reach.json"))
    s = PlannerSettings()
    planner = BasePlanner(reach, s)
    desired = Twist(0.0, np.array([1.1, 0.0, 0.0]), np.array([0.0, -0.65 * 0.196]), 0.196)
    base, edge = np.zeros(3), reach.carry.copy()
    for k in range(30):
        t = 0.1 * k
        plan = planner.plan(t, base, edge, desired)
        assert np.all(np.abs(plan.inputs[:, 0]) <= s.max_linear + 1e-6)
        assert np.all(np.abs(plan.inputs[:, 1]) <= s.max_angular + 1e-6)
        for e in plan.edge[1:]:
            assert reach.contains(e, tol=1e-3) or not reach.contains(edge)  # an edge outside comes back first
        assert np.all(np.abs(np.diff(plan.edge, axis=0)) <= s.edge_rate * s.dt + 1e-3)
        hands = plan.desired[:, :2] + 0.3 * np.column_stack([np.cos(plan.desired[:, 2]), np.sin(plan.desired[:, 2])])
        dist = np.linalg.norm(plan.base[1:, :2] - hands[1:], axis=1)
        assert np.min(dist) > s.keep_out - 0.05  # the keep-out is linearised and soft
        base = rollout(base, plan.inputs[:1], 0.1)[1]
        edge = plan.edge[1] * 0.5 + edge * 0.5


def test_one_pass_is_the_optimum_of_its_qp():
    """The plan's QP solved by proxsuite against scipy's SLSQP on the same quadratic and constraints."""
    reach = box_reach()
    planner = BasePlanner(reach, PlannerSettings(steps=5, dt=0.2))
    desired = Twist(0.0, np.array([1.0, 0.1, 0.2]), np.array([0.1, -0.08]), 0.15)
    N = 5
    D = desired.at(0.2 * np.arange(N + 1))
    u_bar, e_bar = np.tile([0.1, 0.05], (N, 1)), np.tile(reach.carry, (N, 1))
    base0, edge0 = np.zeros(3), reach.carry
    H, g, C, lo, hi, lb, ub = planner.problem(base0, edge0, D, u_bar, e_bar, 0.3)
    z, _ = planner._solve_once(base0, edge0, D, u_bar, e_bar, 0.3)
    finite = lambda a: np.abs(a) < 1e19  # noqa: E731
    cons = [{"type": "ineq", "fun": lambda x, i=i: C[i] @ x - lo[i]} for i in range(len(lo)) if finite(lo[i])]
    cons += [{"type": "ineq", "fun": lambda x, i=i: hi[i] - C[i] @ x} for i in range(len(hi)) if finite(hi[i])]
    bounds = [(a if finite(a) else None, b if finite(b) else None) for a, b in zip(lb, ub)]
    ref = minimize(lambda x: 0.5 * x @ H @ x + g @ x, np.zeros(len(g)), jac=lambda x: H @ x + g, bounds=bounds,
                   constraints=cons, method="SLSQP",
                   options={"maxiter": 500, "ftol": 1e-12})
    assert ref.success, ref.message
    obj = lambda x: 0.5 * x @ H @ x + g @ x  # noqa: E731
    assert obj(z) == pytest.approx(obj(ref.x), rel=1e-4, abs=1e-5)
    assert z[:2 * N] == pytest.approx(ref.x[:2 * N], abs=2e-3)


def test_planar_and_in_base():
    th = 0.7
    R = np.array([[math.cos(th), -math.sin(th), 0], [math.sin(th), math.cos(th), 0], [0, 0, 1]])
    p = planar(np.array([1.0, 2.0, 0.8]), R)
    assert p == pytest.approx([1.0, 2.0, th])
    base = np.array([0.5, -0.2, -0.4])
    e = in_base(base, p)
    assert compose(base, e) == pytest.approx(p)


def frame(pose) -> TaskFrame:
    """A level task frame at the planar pose (x, y, yaw), at the carry height."""
    q = np.array([math.cos(pose[2] / 2), 0.0, 0.0, math.sin(pose[2] / 2)])
    return TaskFrame(np.array([pose[0], pose[1], 0.85]), q, 0.2)


def test_the_layer_plans_only_from_a_good_fit_and_never_uses_a_stale_plan():
    layer = PredictiveLayer(box_reach(), PlannerSettings(), rate=10.0, model=TwistModel(window=0.5))
    truth = Twist(0.0, np.array([0.8, 0.0, 0.0]), np.array([0.1, 0.0]), 0.0)
    layer.update(0.0, np.zeros(3), np.array([0.8, 0.0, 0.0]))
    assert layer.base_command(0.0) is None and layer.counts["plan_refused"] == 1
    for t, p in samples_of(truth, np.arange(0.0, 0.6, 1 / 15)):
        layer.add(t, frame(p))
    layer.update(0.6, np.array([0.06, 0.0, 0.0]), np.array([0.8, 0.0, 0.0]))
    assert layer.counts["plans"] == 1
    u = layer.base_command(0.65)
    assert u is not None and u[0] > 0.0
    assert layer.base_command(0.6 + layer.planner.s.horizon + 0.01) is None  # past its horizon
    layer.drop("holding")
    assert layer.base_command(0.65) is None


def test_a_plan_that_does_not_solve_falls_back(monkeypatch):
    layer = PredictiveLayer(box_reach(), PlannerSettings(), rate=10.0, model=TwistModel(window=0.5))
    for t, p in samples_of(Twist(0.0, np.array([0.8, 0.0, 0.0]), np.zeros(2), 0.0), np.arange(0.0, 0.6, 0.1)):
        layer.add(t, frame(p))

    def fail(*args, **kwargs):
        raise PlanError("plan QP: test")
    monkeypatch.setattr(layer.planner, "_solve_once", fail)
    layer.update(0.6, np.zeros(3), np.array([0.8, 0.0, 0.0]))
    assert layer.plan is None and layer.counts["plan_failures"] == 1 and "plan failed" in layer.reason
    assert layer.base_command(0.6) is None
    with pytest.raises(PlanError):
        layer.planner.plan(0.6, np.array([np.nan, 0, 0]), np.zeros(3), Twist(0, np.zeros(3), np.zeros(2), 0.0))


def test_bad_settings_are_refused():
    with pytest.raises(ValueError):
        PlannerSettings(steps=1)
    with pytest.raises(ValueError):
        PlannerSettings(dt=0.0)
    with pytest.raises(ValueError):
        TwistModel(window=-1.0)
    with pytest.raises(ValueError):
        PredictiveLayer(box_reach(), rate=0.0)


def test_the_reach_boxes_interpolate_and_mirror():
    slices = np.array([[0.0, 0.4, 1.0, -0.5, 0.5], [0.5, 0.5, 0.9, -0.2, 0.6], [1.0, 0.5, 0.7, 0.1, 0.7]])
    reach = Reach(slices, np.array([0.8, 0.0, 0.0]))
    assert reach.box(0.5) == pytest.approx([0.5, 0.9, -0.2, 0.6])
    assert reach.box(-0.5) == pytest.approx([0.5, 0.9, -0.6, 0.2])  # mirrored
    assert reach.box(0.75) == pytest.approx([0.5, 0.7, 0.1, 0.6])  # between slices: both, intersected
    assert reach.box(0.5, spread=0.3) == pytest.approx([0.5, 0.7, 0.1, 0.5])
    assert reach.contains([0.8, 0.0, 0.0]) and not reach.contains([0.8, 0.0, 1.2])
    assert not reach.contains([0.6, 0.0, 1.0]) and reach.contains([0.6, -0.3, -1.0])
