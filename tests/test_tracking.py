"""The per-hand constant-velocity filter."""
import numpy as np
import pytest

from bow_cloth_perception.tracking import HandTrack, TrackerParams


def test_constant_velocity_matches_a_least_squares_line():
    """With little process noise the filter is the least-squares line through the measurements."""
    rng = np.random.default_rng(0)
    track = HandTrack(TrackerParams(measurement_noise=0.003, accel_noise=1e-3, initial_velocity_std=10.0))
    v = np.array([0.25, -0.1, 0.0])
    t = np.arange(60) / 15  # 4 s at 15 Hz
    z = np.array([1.0, 0.2, 0.85]) + v * t[:, None] + rng.normal(scale=0.003, size=(60, 3))
    for tk, zk in zip(t, z):
        track.update(tk, zk)
    est = track.estimate()
    slope, intercept = np.polyfit(t, z, 1)
    np.testing.assert_allclose(est.velocity, slope, atol=2e-3)
    np.testing.assert_allclose(est.position, intercept + slope * t[-1], atol=1e-3)
    np.testing.assert_allclose(est.velocity, v, atol=0.01)


def test_default_noise_follows_a_hand():
    rng = np.random.default_rng(1)
    track = HandTrack()
    v = np.array([0.25, -0.1, 0.0])
    errors, raw = [], []
    for k in range(60):
        t = k / 15
        truth = np.array([1.0, 0.2, 0.85]) + v * t
        z = truth + rng.normal(scale=0.003, size=3)
        track.update(t, z)
        errors.append(np.linalg.norm(track.estimate().position - truth))
        raw.append(np.linalg.norm(z - truth))
    def rms(e):
        return np.sqrt(np.mean(np.square(e[10:])))
    assert rms(errors) < rms(raw)  # it smooths (little at 15 Hz with a hand's 2 m/s^2 of acceleration)
    np.testing.assert_allclose(track.estimate().velocity, v, atol=0.1)


def test_dropouts_are_bridged_then_the_hand_is_lost():
    track = HandTrack(TrackerParams(max_dropout=0.5))
    v = np.array([0.3, 0.0, 0.0])
    for k in range(30):
        track.update(k / 15, v * k / 15)
    t_last = 29 / 15
    fresh = track.estimate()
    assert not fresh.bridged  # just measured
    assert fresh.since_measurement == 0.0
    track.predict(t_last + 0.3)  # bridged: coasting on the velocity
    est = track.estimate()
    assert est.bridged
    assert est.since_measurement == pytest.approx(0.3, abs=1e-12)
    np.testing.assert_allclose(est.position, v * (t_last + 0.3), atol=0.01)
    track.predict(t_last + 0.6)  # past max_dropout
    assert not track.tracking and track.estimate() is None and track.losses == 1
    track.update(t_last + 1.0, np.array([5.0, 5.0, 1.0]))  # found again anywhere: a new track
    assert track.tracking
    np.testing.assert_allclose(track.estimate().position, [5.0, 5.0, 1.0])
    assert not track.estimate().bridged and track.losses == 1


def test_outliers_are_gated():
    track = HandTrack(TrackerParams(gate=0.3))
    for k in range(10):
        track.update(k / 15, np.zeros(3))
    assert not track.update(10 / 15, np.array([1.0, 0.0, 0.0]))
    assert track.outliers == 1 and np.linalg.norm(track.estimate().position) < 0.01
