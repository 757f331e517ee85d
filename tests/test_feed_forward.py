"""Feed-forward of the desired frame's velocity: the estimate against the motion that made the samples, and
the steady lag of eq. 5 (v / K_t without, none with) in a closed loop integrated exactly."""
import math

import general_robotics_toolbox as rox
import numpy as np
import pytest

from bow_cloth_control.task_controller import TargetPredictor, TaskController, TaskGains, rotation_quat, rotation_vector
from bow_cloth_control.task_frame import TaskFrame

OMEGA = np.array([0.05, -0.1, 0.2])  # [rad/s] about a fixed axis in odom
V = np.array([-0.25, 0.1, 0.02])  # [m/s]
W_DOT = 0.01  # [m/s]
Q0 = rox.R2q(rox.rot(np.array([0, 0, 1.0]), 0.7))


def moving_frame(t: float) -> TaskFrame:
    R = rox.rot(OMEGA / np.linalg.norm(OMEGA), np.linalg.norm(OMEGA) * t) @ rox.q2R(Q0)
    return TaskFrame(np.array([1.0, 0.5, 0.9]) + V * t, rox.R2q(R), 0.4 + W_DOT * t)


def test_rotation_vector_round_trip():
    rng = np.random.default_rng(3)
    for r in [np.zeros(3), np.array([1e-9, 0, 0])] + [rng.normal(size=3) for _ in range(50)]:
        r = r if np.linalg.norm(r) < math.pi else r * (3.0 / np.linalg.norm(r))
        np.testing.assert_allclose(rotation_vector(rotation_quat(r)), r, atol=1e-12)
        R = rox.q2R(rotation_quat(r))
        k, theta = rox.R2rot(R) if np.linalg.norm(r) > 1e-6 else (np.zeros(3), 0.0)
        np.testing.assert_allclose(np.asarray(k).ravel() * theta, r, atol=1e-6)


def test_velocity_of_a_uniform_motion_sampled_at_the_camera_rate():
    pred = TargetPredictor(window=0.3, max_horizon=0.3)
    for k in range(20):
        pred.add(k / 15.0, moving_frame(k / 15.0))
    assert len(pred.samples) == 5  # the 0.3 s window at 15 Hz
    np.testing.assert_allclose(pred.velocity(), np.concatenate([OMEGA, V, [W_DOT]]), atol=1e-9)
    now = 19 / 15.0 + 0.1
    frame, _ = pred.predict(now)
    truth = moving_frame(now)
    np.testing.assert_allclose(frame.p, truth.p, atol=1e-9)
    assert abs(frame.w - truth.w) < 1e-9
    assert abs(abs(frame.quat_wxyz @ truth.quat_wxyz) - 1.0) < 1e-12


def test_no_feed_forward_without_enough_or_fresh_samples():
    pred = TargetPredictor(window=0.3, max_horizon=0.2)
    assert pred.predict(0.0) is None
    pred.add(0.0, moving_frame(0.0))
    pred.add(0.05, moving_frame(0.05))
    assert pred.velocity() is None  # two samples: no line fit
    pred.add(0.1, moving_frame(0.1))
    assert pred.predict(0.1) is not None
    assert pred.predict(0.1 + 0.3 + 0.2 + 1e-6) is None  # the newest sample is too old
    frame, _ = pred.predict(0.1 + 0.45)  # extrapolation is capped at max_horizon
    np.testing.assert_allclose(frame.p, moving_frame(0.1 + 0.2).p, atol=1e-9)
    pred.add(0.05, moving_frame(0.05))  # time went back (a restarted clock): history restarts
    assert len(pred.samples) == 1
    with pytest.raises(ValueError):
        TargetPredictor(window=0.0)


def _closed_loop_lag(feed_forward: bool, seconds: float = 6.0, dt: float = 0.01) -> float:
    """Grippers that move exactly as commanded, chasing the moving frame's 15 Hz samples; the final
    distance between the current and the true desired frame."""
    gains = TaskGains(1.0, 1.0, 1.0, 2.0)
    ctrl = TaskController(gains)
    start = moving_frame(0.0)
    p_l, p_r = start.hands()
    R = rox.q2R(start.quat_wxyz)
    ctrl.capture(R, R, p_l, p_r)
    pred = TargetPredictor(0.3, 0.3)
    R_l = R_r = R
    t = 0.0
    for k in range(int(seconds / dt)):
        t = k * dt
        if k % round(1 / (15 * dt)) == 0:
            pred.add(t, moving_frame(t))
        predicted = pred.predict(t)
        if feed_forward and predicted is not None:
            desired, ff = predicted
        else:
            desired, ff = pred.samples[-1][1], None
        cmd = ctrl.command(R_l, p_l, R_r, p_r, desired, ff)
        p_l, p_r = p_l + cmd.v_left * dt, p_r + cmd.v_right * dt
        R_l = rox.rot(*_axis_angle(cmd.omega_left * dt)) @ R_l
        R_r = rox.rot(*_axis_angle(cmd.omega_right * dt)) @ R_r
    return float(np.linalg.norm((p_l + p_r) / 2 - moving_frame(t).p))


def _axis_angle(r):
    n = float(np.linalg.norm(r))
    return (r / n, n) if n > 0 else (np.array([0, 0, 1.0]), 0.0)


def test_feed_forward_removes_the_steady_lag_of_eq5():
    lag_p = _closed_loop_lag(False)
    lag_ff = _closed_loop_lag(True)
    speed = float(np.linalg.norm(V))
    assert lag_p > 0.8 * speed / 1.0  # eq. 5 alone: about |v| / K_t behind (plus the sample age)
    assert lag_ff < 0.05 * lag_p
