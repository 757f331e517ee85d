"""The task controller of section III-A: eqs. 5, 6 and 7 (pure).

From the measured gripper poses and the desired robot task frame psi_R^d = (p^d, q^d, w^d):

- eq. 5: [omega; v; w_dot]^d = -K_t [e_q0 e_qv; p - p^d; w - w^d], with e_q = q (x) conj(q^d)
  (the rotation from the desired to the current frame, in odom);
- eq. 6: the grippers' linear velocities v_Rl^d, v_Rr^d from that task velocity;
- eq. 7: the grippers' angular velocities that keep q_ORl = q_ORt (x) q_RtRl (and right), with the
  offsets q_RtRl, q_RtRr captured at start-up: omega_Rl^d = -K_E e_ql0 e_qlv, e_ql = q_ORl (x)
  conj(q_RtRl) (x) conj(q^d).

Beyond the paper (its "future work"): a feed-forward of the desired frame's own velocity,
[omega; v; w_dot]^d = psi_dot^d_ff - K_t e, with psi_dot^d_ff estimated by :class:`TargetPredictor` from the
recent stamped desired frames (a least-squares line over a short window), which also extrapolates the
desired frame from its camera stamp to the control time.

Quaternions are scalar-first (w, x, y, z), as in general-robotics-toolbox (the tests check ours against it).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bow_cloth_control import compiled
from bow_cloth_control.quaternions import R2q, quat_conj, quat_multiply
from bow_cloth_control.task_frame import MIN_HORIZONTAL, TaskFrame, task_frame


@dataclass(frozen=True)
class TaskGains:
    """K_t = diag(orientation (3), position (3), width (1)) [1/s]; K_E (6) for eq. 7 [1/s]."""

    orientation: float = 1.0
    position: float = 1.0
    width: float = 1.0
    keep_orientation: float = 2.0

    def __post_init__(self):
        if min(self.orientation, self.position, self.width, self.keep_orientation) <= 0:
            raise ValueError(f"gains must be positive: {self}")


@dataclass(frozen=True)
class TaskCommand:
    """What the whole-body QP is asked for, in odom: linear (v_T^d: left (3), right (3)) [m/s] and angular
    (omega_E^d: left (3), right (3)) [rad/s] gripper velocities, plus the errors that produced them."""

    v_left: np.ndarray
    v_right: np.ndarray
    omega_left: np.ndarray
    omega_right: np.ndarray
    task_velocity: np.ndarray  # (7,) [omega; v; w_dot] of eq. 5
    position_error: float  # [m]
    orientation_error: float  # [rad]
    width_error: float  # [m]


def rotation_vector(q: np.ndarray) -> np.ndarray:
    """The rotation vector (axis times angle, short way) of a unit quaternion (w, x, y, z)."""
    q = q if q[0] >= 0 else -q
    s = float(np.sqrt(q[1] ** 2 + q[2] ** 2 + q[3] ** 2))
    if s < 1e-12:
        return 2.0 * q[1:]
    return (2.0 * np.arctan2(s, q[0]) / s) * q[1:]


def rotation_quat(r: np.ndarray) -> np.ndarray:
    """The unit quaternion of a rotation vector."""
    angle = float(np.sqrt(r @ r))
    if angle < 1e-12:
        return np.array([1.0, 0.5 * r[0], 0.5 * r[1], 0.5 * r[2]]) / np.sqrt(1.0 + 0.25 * angle ** 2)
    return np.concatenate([[np.cos(0.5 * angle)], np.sin(0.5 * angle) / angle * r])


class TargetPredictor:
    """The desired frame's velocity from its recent stamped samples, and the frame extrapolated to now.

    Keeps the samples of the last ``window`` seconds; the velocity is the least-squares slope of position,
    width and rotation vector (relative to the newest sample, in odom) over them. Fewer than 3 samples, or a
    sample older than ``window`` when asked, give no feed-forward. A sample whose stamp does not advance
    replaces the newest one; one that goes back in time restarts the history.
    """

    def __init__(self, window: float = 0.3, max_horizon: float = 0.3):
        if window <= 0 or max_horizon < 0:
            raise ValueError("window must be positive and max_horizon non-negative")
        self.window, self.max_horizon = window, max_horizon
        self.samples: list[tuple[float, TaskFrame]] = []

    def reset(self) -> None:
        self.samples.clear()

    def add(self, t: float, frame: TaskFrame) -> None:
        if self.samples and t < self.samples[-1][0]:
            self.samples.clear()
        if self.samples and t == self.samples[-1][0]:
            self.samples[-1] = (t, frame)
        else:
            self.samples.append((t, frame))
        while self.samples[0][0] < t - self.window:
            self.samples.pop(0)

    def velocity(self) -> np.ndarray | None:
        """(7,) [omega (3), v (3), w_dot] of the desired frame in odom, or None without enough samples."""
        if len(self.samples) < 3:
            return None
        t = np.array([s[0] for s in self.samples])
        t = t - t.mean()
        den = float(t @ t)
        if den <= 0.0:
            return None
        newest = self.samples[-1][1]
        q_inv = quat_conj(newest.quat_wxyz)
        y = np.array([np.concatenate([rotation_vector(quat_multiply(f.quat_wxyz, q_inv)), f.p, [f.w]])
                      for _, f in self.samples])
        return t @ (y - y.mean(axis=0)) / den

    def predict(self, now: float) -> tuple[TaskFrame, np.ndarray] | None:
        """(the newest desired frame moved to ``now`` at the estimated velocity, that velocity), or None."""
        if not self.samples:
            return None
        t_new, newest = self.samples[-1]
        v = self.velocity()
        if v is None or now - t_new > self.window + self.max_horizon:
            return None
        dt = min(max(now - t_new, 0.0), self.max_horizon)
        q = quat_multiply(rotation_quat(v[:3] * dt), newest.quat_wxyz)
        return TaskFrame(newest.p + v[3:6] * dt, q / np.linalg.norm(q), newest.w + v[6] * dt), v


@dataclass
class GiveUpRule:
    """The give-up latch (beyond the paper): an error beyond either limit (``position`` [m], ``orientation``
    [deg]) for ``hold`` [s] latches a stop, until the error falls below half of its limits. :meth:`update` each tick
    says whether the robot is stopped; ``reason`` says why while latched, ``released`` that it was let go."""

    position: float
    orientation: float
    hold: float
    reason: str = ""
    since: float | None = None  # [s] when the error first went beyond a limit
    released: bool = False

    def update(self, now: float, position_error: float, orientation_error: float) -> bool:
        """``position_error`` [m], ``orientation_error`` [rad] at time ``now`` [s]: True while stopped."""
        ratio = max(position_error / self.position, np.degrees(orientation_error) / self.orientation)
        self.released = False
        if self.reason:
            if ratio < 0.5:
                self.reason, self.since, self.released = "", None, True
                return False
            return True
        if ratio <= 1.0:
            self.since = None
            return False
        if self.since is None:
            self.since = now
        if now - self.since < self.hold:
            return False
        self.reason = (f"cannot follow: task frame {position_error:.3f} m / {np.degrees(orientation_error):.1f} deg "
                       f"from the desired one for {now - self.since:.2f} s (limits {self.position} m, "
                       f"{self.orientation} deg)")
        return True


class TaskController:
    """Eqs. 5-7 with the orientation offsets of the grippers captured by :meth:`capture`."""

    def __init__(self, gains: TaskGains = TaskGains()):
        self.gains = gains
        self._gains = np.array([gains.orientation, gains.position, gains.width, gains.keep_orientation], dtype=float)
        self.q_t_left = None  # q_RtRl
        self.q_t_right = None

    @property
    def ready(self) -> bool:
        return self.q_t_left is not None

    def capture(self, R_left: np.ndarray, R_right: np.ndarray, p_left: np.ndarray, p_right: np.ndarray) -> None:
        """Record q_RtRl = conj(q_ORt) (x) q_ORl (and right) from the current gripper poses."""
        frame = task_frame(p_left, p_right)
        q_inv = quat_conj(frame.quat_wxyz)
        self.q_t_left = quat_multiply(q_inv, R2q(R_left))
        self.q_t_right = quat_multiply(q_inv, R2q(R_right))

    def command(self, R_left, p_left, R_right, p_right, desired: TaskFrame,
                feed_forward: np.ndarray | None = None) -> TaskCommand:
        """Eqs. 5-7; ``feed_forward`` (7,) is the desired frame's own velocity [omega; v; w_dot] (or None)."""
        if not self.ready:
            raise RuntimeError("capture() the gripper orientation offsets first")
        f = np.ascontiguousarray
        out, status = compiled.task_command(
            f(p_left, dtype=float), f(R_left, dtype=float), f(p_right, dtype=float), f(R_right, dtype=float),
            f(desired.p, dtype=float), f(desired.quat_wxyz, dtype=float), float(desired.w), self.q_t_left,
            self.q_t_right, self._gains, _NO_FEED_FORWARD if feed_forward is None else f(feed_forward, dtype=float),
            MIN_HORIZONTAL)
        if status:
            task_frame(p_left, p_right)  # raises TaskFrameError saying why
        return TaskCommand(out[0:3], out[3:6], out[6:9], out[9:12], out[12:19], float(out[19]), float(out[20]),
                           float(out[21]))


_NO_FEED_FORWARD = np.zeros(7)
