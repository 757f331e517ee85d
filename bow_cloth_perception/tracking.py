"""A constant-velocity Kalman filter per hand: smooths, estimates velocity, bridges short dropouts.

State x = [p (3), v (3)] in ``odom`` [m, m/s]; white-acceleration process noise of density
``accel_noise`` [m/s^2]; measurement noise ``measurement_noise`` [m] (divided by the observation's
confidence). A hand that has no accepted measurement for ``max_dropout`` [s] of (sim) time is lost:
the track stops reporting until a measurement starts it again. A measurement farther than ``gate`` [m]
from the prediction is rejected as an outlier (a glove seen where it cannot have gone).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TrackerParams:
    accel_noise: float = 2.0  # [m/s^2]
    measurement_noise: float = 0.005  # [m]
    max_dropout: float = 0.5  # [s]
    gate: float = 0.3  # [m]
    initial_velocity_std: float = 0.5  # [m/s]


@dataclass(frozen=True)
class HandEstimate:
    position: np.ndarray  # (3,) [m]
    velocity: np.ndarray  # (3,) [m/s]
    stamp: float  # [s] of the last update or prediction
    since_measurement: float  # [s]
    bridged: bool  # True while coasting on the prediction


class HandTrack:
    """One hand's filter. ``update(t, z, confidence)`` with a measurement, ``predict(t)`` without."""

    def __init__(self, params: TrackerParams = TrackerParams()):
        self.params = params
        self.x = None  # (6,)
        self.P = None  # (6, 6)
        self.t = None  # time of x
        self.t_measured = None
        self.outliers = 0
        self.losses = 0

    @property
    def tracking(self) -> bool:
        return self.x is not None

    def _predict(self, t: float) -> None:
        dt = t - self.t
        if dt < 0:
            return  # out-of-order: keep the newer state
        F = np.eye(6)
        F[:3, 3:] = dt * np.eye(3)
        q = self.params.accel_noise ** 2
        Q = np.zeros((6, 6))
        Q[:3, :3] = q * dt ** 3 / 3 * np.eye(3)
        Q[:3, 3:] = Q[3:, :3] = q * dt ** 2 / 2 * np.eye(3)
        Q[3:, 3:] = q * dt * np.eye(3)
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + Q
        self.t = t

    def update(self, t: float, z: np.ndarray, confidence: float = 1.0) -> bool:
        """Fuse a measured position (3,) [m] at time ``t``; False if it was rejected as an outlier."""
        z = np.asarray(z, dtype=float)
        sigma = self.params.measurement_noise / max(confidence, 0.05)
        if self.x is None:
            self.x = np.concatenate([z, np.zeros(3)])
            self.P = np.diag([sigma ** 2] * 3 + [self.params.initial_velocity_std ** 2] * 3)
            self.t = self.t_measured = t
            return True
        self.predict(t)
        if self.x is None:  # the prediction declared it lost: start again here
            return self.update(t, z, confidence)
        innovation = z - self.x[:3]
        if np.linalg.norm(innovation) > self.params.gate:
            self.outliers += 1
            return False
        S = self.P[:3, :3] + sigma ** 2 * np.eye(3)
        K = self.P[:, :3] @ np.linalg.inv(S)
        self.x = self.x + K @ innovation
        self.P = (np.eye(6) - K[:, :3] @ np.eye(3, 6)) @ self.P
        self.t_measured = t
        return True

    def predict(self, t: float) -> None:
        """Advance to ``t`` without a measurement; the track is lost after ``max_dropout``."""
        if self.x is None:
            return
        if t - self.t_measured > self.params.max_dropout:
            self.x = self.P = self.t = self.t_measured = None
            self.losses += 1
            return
        self._predict(t)

    def estimate(self) -> HandEstimate | None:
        if self.x is None:
            return None
        since = self.t - self.t_measured
        return HandEstimate(self.x[:3].copy(), self.x[3:].copy(), self.t, since, since > 0)
