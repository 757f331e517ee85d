"""The controllers alone on the kinematic model (`bow-cloth kinematic`): the person's path against its geometry,
the loop against the give-up rule's limits and a path it must follow."""
import math

import numpy as np
import pytest

from bow_cloth_bringup.kinematic_loop import TurningPerson, run_loop
from bow_cloth_bringup.shipped import shipped_parameters
from bow_cloth_control.quaternions import R2q, quat_conj, quat_multiply
from bow_cloth_control.task_frame import TaskFrame


def test_the_desired_frame_circles_the_axis_facing_it():
    person = TurningPerson(math.radians(10.0), math.radians(90.0), radius=0.65, settle=1.0)
    start = TaskFrame(np.array([0.8, 0.1, 0.85]), R2q(np.eye(3)), 0.2)
    axis = start.p + 0.65 * np.array([1.0, 0.0, 0.0])
    for t in (0.0, 1.0, 2.5, 5.0, 10.0, 12.0):
        f = person.desired(t, start)
        turned = math.radians(10.0) * min(max(t - 1.0, 0.0), 9.0)
        assert f.p + 0.65 * f.R[:, 0] == pytest.approx(axis, abs=1e-12)  # faces the fixed axis at the radius
        rel = quat_multiply(f.quat_wxyz, quat_conj(start.quat_wxyz))
        assert 2 * math.atan2(rel[3], rel[0]) == pytest.approx(turned, abs=1e-12)  # about z, by the turn so far
        assert f.w == start.w
    assert person.duration == pytest.approx(10.0)
    hands = person.hands(start)
    assert hands[:, 0] == pytest.approx([0.8 + 0.3] * 2)
    assert hands[0, 1] - hands[1, 1] == pytest.approx(0.2)  # left hand on +y


@pytest.mark.parametrize("bad", [dict(rate=0.0), dict(rate=0.1, angle=-1.0), dict(rate=0.1, radius=0.0),
                                 dict(rate=0.1, settle=-1.0)])
def test_a_turn_without_a_positive_rate_angle_or_radius_is_refused(bad):
    with pytest.raises(ValueError):
        TurningPerson(**bad)


def test_a_slow_short_turn_is_followed_within_the_give_up_limits():
    r = run_loop(TurningPerson(math.radians(2.0), math.radians(6.0)))
    limits = shipped_parameters("task_controller")
    assert r.completed and r.stopped_at is None and r.turned_deg == pytest.approx(6.0)
    assert r.position_error_max < 0.05 and r.orientation_error_max_deg < 5.0
    assert r.position_error_max < limits["give_up_position_error"]
    assert r.samples[-1]["t"] == pytest.approx(5.0)  # 1 s settle, 3 s turning, 1 s after (sampled each second)
    assert r.plans > 0 and r.qp_relaxed == 0


def test_the_rule_stops_the_loop_only_with_the_profile_s_give_up():
    """At the paper's rate both profiles exceed the limits; ours stops there, the paper's (no latch) runs on."""
    ours = run_loop(TurningPerson(math.radians(11.25)))
    paper = run_loop(TurningPerson(math.radians(11.25)), profile="paper")
    assert not ours.completed and not paper.completed
    assert ours.samples[-1]["t"] <= ours.stopped_at < 1.0 + 16.0
    assert paper.samples[-1]["t"] == pytest.approx(1.0 + 16.0 + 1.0)
    p = shipped_parameters("task_controller")
    assert ours.orientation_error_max_deg > p["give_up_orientation_error"] \
        or ours.position_error_max > p["give_up_position_error"]
    assert ours.first_at_limit  # a joint at its limit before the stop
    assert all(t <= ours.stopped_at for t in ours.first_at_limit.values())
