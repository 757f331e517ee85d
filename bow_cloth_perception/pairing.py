"""A hidden glove placed from the one still seen: the two hands as a rigid pair that keeps turning at its rate.

The person holds the sheet with a steady grip, so while one glove is hidden (an arm in front of it) the hands keep
their offset up to a turn about the vertical. While both are measured, :class:`HandPair` records the offset
(right - left, in ``odom``) and fits its yaw rate over the last ``turn_window`` seconds; the hidden hand is then the
seen one plus the last offset turned by that rate times the time since (at most ``MAX_TURN``). A person turning in
place hides a glove because they turn, so a fixed offset (``turn_window`` 0) stops the hand line turning just then.
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

MAX_TURN_RATE = math.radians(90.0)  # [rad/s] a fitted rate beyond a person's brisk turn is clipped to this
# [rad] the most the offset is turned, however long the hide: a person who stops turning meanwhile costs at most
# this much of the hand line (at 22.5 deg/s it is 2.7 s of turning)
MAX_TURN = math.radians(60.0)
MIN_FIT_SPAN = 0.5  # share of the window the both-seen samples must span before a rate is fitted (else 0)


class HandPair:
    """The hands' last both-seen offset and its yaw rate.

    ``timeout`` [s]: a hidden hand is placed for this long after both were last measured (0: never);
    ``turn_window`` [s]: the yaw rate is fitted over the both-seen offsets this far back from the last one
    (0: the offset is kept fixed)."""

    def __init__(self, timeout: float, turn_window: float):
        self.timeout = float(timeout)
        self.turn_window = float(turn_window)
        self._seen = deque()  # (t [s], offset (3,) [m]) while both are measured, oldest first
        self.rate = 0.0  # [rad/s] the offset's yaw rate at the last both-seen sample

    def both_seen(self, t: float, p_left: np.ndarray, p_right: np.ndarray) -> None:
        """Record the hands measured together at ``t`` [s] (positions (3,) [m])."""
        if self._seen and t <= self._seen[-1][0]:
            if t < self._seen[-1][0]:
                self._seen.clear()  # time went backwards (the sim restarted)
            else:
                return
        self._seen.append((float(t), np.asarray(p_right, dtype=float) - np.asarray(p_left, dtype=float)))
        while self._seen and self._seen[0][0] < t - max(self.turn_window, 0.0):
            self._seen.popleft()
        self.rate = self._fit_rate()

    def _fit_rate(self) -> float:
        """The least-squares slope of the offset's unwrapped heading over the window [rad/s], clipped."""
        if self.turn_window <= 0 or len(self._seen) < 3:
            return 0.0
        t = np.array([s for s, _ in self._seen])
        if t[-1] - t[0] < MIN_FIT_SPAN * self.turn_window:
            return 0.0
        d = np.array([o[:2] for _, o in self._seen])
        yaw = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        tc = t - t.mean()
        slope = float(tc @ (yaw - yaw.mean()) / (tc @ tc))
        return float(np.clip(slope, -MAX_TURN_RATE, MAX_TURN_RATE))

    def place(self, t: float, p_left: np.ndarray | None, p_right: np.ndarray | None):
        """(left, right) with a hidden hand placed from the seen one at ``t`` [s], or None if it cannot be (both
        or neither seen, nothing recorded, or the last both-seen offset older than ``timeout``)."""
        if (p_left is None) == (p_right is None) or not self._seen:
            return None
        t_last, offset = self._seen[-1]
        dt = t - t_last
        if self.timeout <= 0 or dt < 0 or dt > self.timeout:
            return None
        turn = float(np.clip(self.rate * dt, -MAX_TURN, MAX_TURN))
        c, s = math.cos(turn), math.sin(turn)
        turned = np.array([c * offset[0] - s * offset[1], s * offset[0] + c * offset[1], offset[2]])
        if p_left is None:
            return np.asarray(p_right, dtype=float) - turned, np.asarray(p_right, dtype=float)
        return np.asarray(p_left, dtype=float), np.asarray(p_left, dtype=float) + turned
