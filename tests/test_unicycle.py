"""Exact unicycle integration (eq. 2) against a numerical ODE solve."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bow_sim_bridge.unicycle import Pose2D, integrate


def _ode(pose, v, omega, T):
    sol = solve_ivp(lambda t, s: [v * math.cos(s[2]), v * math.sin(s[2]), omega], (0, T),
                    [pose.x, pose.y, pose.theta], rtol=1e-12, atol=1e-12)
    return sol.y[:, -1]


@pytest.mark.parametrize("v,omega", [(0.3, 0.0), (0.25, 0.196), (-0.4, 0.7), (0.0, -1.0), (0.6, 1e-12)])
def test_matches_ode(v, omega):
    start = Pose2D(0.4, -1.2, 2.9)
    pose = start
    for _ in range(1000):
        pose = integrate(pose, v, omega, 0.01)
    x, y, th = _ode(start, v, omega, 10.0)
    assert pose.x == pytest.approx(x, abs=1e-8) and pose.y == pytest.approx(y, abs=1e-8)
    assert math.remainder(pose.theta - th, 2 * math.pi) == pytest.approx(0, abs=1e-9)


def test_no_lateral_motion():
    rng = np.random.default_rng(3)
    for _ in range(100):
        p = Pose2D(*rng.normal(size=3))
        q = integrate(p, rng.normal(), 0.0, 0.1)
        lateral = -(q.x - p.x) * math.sin(p.theta) + (q.y - p.y) * math.cos(p.theta)
        assert abs(lateral) < 1e-12
