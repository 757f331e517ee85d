"""The run metrics that compare with the paper's claims, on synthetic series whose answers are known by
construction: joint-limit contacts (which joint, from when to when), the start transient (peak, settling time)
and the base's reversals (the zig-zag of a unicycle shifting sideways); what the base alone cannot give, against
least squares solved by hand."""
import math

import numpy as np
import pytest

from bow_cloth_bringup.metrics import (
    CONTACT_GAP,
    JOINT_MARGIN,
    REVERSAL_SPEED,
    TRAVEL_MIN,
    arms_from_path_start,
    base_alone,
    base_course,
    base_fit,
    base_reversals,
    first_arm_motion,
    initial_transient,
    joint_limit_contacts,
    motion_by_second,
    travel_deg,
)
from bow_cloth_control import interface as bow
from bow_cloth_planner.start_transient import SETTLED

T = np.arange(0.0, 10.0, 1.0 / 120.0)  # the joint states' 120 Hz


def test_joint_limit_contacts_name_the_joint_and_the_spell():
    margin = np.full((len(T), 14), 0.5)
    held = (T >= 2.0) & (T < 4.0)  # the barrier holds joint 3 at the margin
    margin[held, 3] = JOINT_MARGIN + 1e-4
    margin[(T >= 6.0) & (T < 6.5), 10] = JOINT_MARGIN + 0.005
    margin[(T >= 3.0) & (T < 3.5), 5] = JOINT_MARGIN + 0.02  # near, not at, its limit
    # a flicker shorter than CONTACT_GAP off the limit stays one contact
    flicker = (T >= 6.5) & (T < 6.5 + CONTACT_GAP / 2)
    margin[flicker, 10] = 0.2
    margin[(T >= 6.5 + CONTACT_GAP / 2) & (T < 7.0), 10] = JOINT_MARGIN
    contacts = joint_limit_contacts(T, margin)
    assert [c["joint"] for c in contacts] == [bow.ARM_JOINTS[3], bow.ARM_JOINTS[10]]
    first, second = contacts
    assert first["from_s"] == pytest.approx(2.0) and first["to_s"] == pytest.approx(4.0 - 1 / 120)
    assert first["min_margin_rad"] == pytest.approx(JOINT_MARGIN + 1e-4)
    assert second["from_s"] == pytest.approx(6.0) and second["to_s"] == pytest.approx(7.0 - 1 / 120)
    assert second["min_margin_rad"] == pytest.approx(JOINT_MARGIN)
    # a gap of CONTACT_GAP or more: two contacts
    margin[(T >= 6.5) & (T < 6.5 + 2 * CONTACT_GAP), 10] = 0.2
    assert [c["joint"] for c in joint_limit_contacts(T, margin)].count(bow.ARM_JOINTS[10]) == 2


def test_the_start_transient_peak_and_settling_time():
    """V rises to 0.3 at t = 0.5 s and decays exponentially (time constant 0.2 s) to 0.108: it is within SETTLED
    of 0.108 from 0.5 + 0.2 ln(0.192 / (SETTLED 0.108)) on."""
    t = np.arange(0.0, 3.0, 1.0 / 60.0)
    V = np.where(t < 0.5, 0.108 + 0.192 * t / 0.5, 0.108 + 0.192 * np.exp(-(t - 0.5) / 0.2))
    tr = initial_transient(t, V, start_delay=3.0)
    assert tr["peak_V"] == pytest.approx(0.3) and tr["peak_at_s"] == pytest.approx(0.5)
    assert tr["settled_V"] == pytest.approx(0.108, rel=1e-3)
    expected = 0.2 * np.log(0.192 / (SETTLED * tr["settled_V"]))
    assert tr["settling_time_s"] == pytest.approx(expected, abs=1.0 / 60.0)
    # still ringing at the end of the settle phase: not settled
    ringing = 0.108 + 0.05 * np.sin(2 * np.pi * t)
    assert initial_transient(t, ringing, start_delay=3.0)["settling_time_s"] is None
    assert initial_transient(t, V, start_delay=0.0)["peak_V"] is None  # no settle phase


def test_the_arms_first_move_when_a_joint_velocity_leaves_zero():
    t = np.arange(0.0, 1.0, 1.0 / 120.0)
    qd = np.zeros((len(t), 14))
    assert first_arm_motion(t, qd) is None
    qd[t >= 0.25, 9] = 0.02  # one joint of the right arm from 0.25 s
    qd[t >= 0.5, 2] = -0.5
    assert first_arm_motion(t, qd) == pytest.approx(0.25, abs=0.5 / 120.0)
    qd[t < 0.25, 4] = 0.005  # below ARM_MOVING: noise, not motion
    assert first_arm_motion(t, qd) == pytest.approx(0.25, abs=0.5 / 120.0)
    assert first_arm_motion(t[:0], qd[:0]) is None


def test_base_reversals_count_the_sign_changes_of_driving():
    t = np.arange(0.0, 4.0, 0.01)
    zigzag = 0.1 * np.sign(np.sin(2 * np.pi * t))  # forward, back, ... : 8 half-periods, 7 changes
    assert base_reversals(zigzag) == 7
    creep = 0.5 * REVERSAL_SPEED * np.sin(2 * np.pi * t)  # never above REVERSAL_SPEED: standing
    assert base_reversals(creep) == 0
    assert base_reversals(np.full(100, -0.2)) == 0


def test_the_contact_threshold_is_the_qps_joint_margin_in_both_profiles():
    import yaml

    from bow_cloth_control.resources import CONTROLLER_PROFILES, node_config

    for profile in CONTROLLER_PROFILES:
        p = yaml.safe_load(node_config("wholebody_qp", profile).read_text())["wholebody_qp"]["ros__parameters"]
        assert p["joint_margin"] == JOINT_MARGIN, profile


def test_base_fit_recovers_a_unicycle_twist_and_nothing_is_left():
    base = np.array([0.3, -0.2, 0.7])
    points = np.array([[1.0, 0.4], [1.2, -0.1]])
    v, w = 0.4, -0.3
    heading = np.array([np.cos(base[2]), np.sin(base[2])])
    velocities = np.array([v * heading + w * np.array([-(p[1] - base[1]), p[0] - base[0]]) for p in points])
    u, residual = base_fit(base, points, velocities)
    np.testing.assert_allclose(u, [v, w], atol=1e-12)
    assert residual == pytest.approx(0.0, abs=1e-12)


def test_base_fit_leaves_a_frame_spinning_about_its_centre_to_the_arms():
    # grippers d ahead of the axle, h either side; the frame turns at Omega about its centre: by hand, the least
    # squares leaves |r|^2 = 2 Omega^2 h^2 d^2 / (h^2 + d^2), with omega = Omega h^2 / (h^2 + d^2) and v = 0
    d, h, Omega = 0.8, 0.2, 0.5
    points = np.array([[d, h], [d, -h]])
    velocities = np.array([[-Omega * h, 0.0], [Omega * h, 0.0]])
    u, residual = base_fit(np.zeros(3), points, velocities)
    np.testing.assert_allclose(u, [0.0, Omega * h**2 / (h**2 + d**2)], atol=1e-12)
    assert residual == pytest.approx(math.sqrt(2 * Omega**2 * h**2 * d**2 / (h**2 + d**2)), rel=1e-12)


def test_base_alone_on_points_carried_by_the_base_and_on_the_axle():
    t = np.arange(0.0, 2.0, 0.01)
    # a base driving an arc, two points fixed ahead of it: all of their motion is the base's
    v, w = 0.5, 0.4
    th = w * t
    base = np.column_stack([v / w * np.sin(th), v / w * (1 - np.cos(th)), th])
    def carried(dx, dy):
        return np.column_stack([base[:, 0] + dx * np.cos(th) - dy * np.sin(th),
                                base[:, 1] + dx * np.sin(th) + dy * np.cos(th)])
    points = np.hstack([carried(0.8, 0.2), carried(0.8, -0.2)])
    rows = base_alone(t, points, base)
    ok = np.isfinite(rows[:, 0])
    assert ok.sum() >= len(t) - 11  # the last 0.1 s has no difference ahead
    assert np.max(rows[ok, 0] / rows[ok, 1]) < 0.02  # a chord over 0.1 s, not the tangent: small, not zero
    # points on the axle sliding sideways, the base still: none of it is the base's
    still = np.zeros((len(t), 3))
    side = np.column_stack([np.zeros_like(t), 0.2 + 0.3 * t, np.zeros_like(t), -0.2 + 0.3 * t])
    rows = base_alone(t, side, still)
    ok = np.isfinite(rows[:, 0])
    np.testing.assert_allclose(rows[ok, 0], rows[ok, 1], rtol=1e-9)
    np.testing.assert_allclose(rows[ok, 1], 0.3 * math.sqrt(2), rtol=1e-9)


def test_motion_by_second_sums_each_whole_second_from_the_phase_start():
    """Each row is the sum of the samples in its 1-s slice from t0, so the rows add up to the phase's totals and
    their base share is the slice's (a sample exactly on a slice's start belongs to it)."""
    t = np.arange(3.0, 6.5, 0.25)  # 14 samples: 3.0 ... 6.25
    base_arm = np.stack([t - 3.0, np.ones_like(t)], axis=1)
    rows = np.array(motion_by_second(t, base_arm, 3.0))
    assert rows.shape == (4, 2)
    assert np.allclose(rows.sum(axis=0), base_arm.sum(axis=0))
    assert np.allclose(rows[0], [0.0 + 0.25 + 0.5 + 0.75, 4.0]) and np.allclose(rows[3], [3.0 + 3.25, 2.0])
    assert motion_by_second(np.zeros(0), np.zeros((0, 2)), 0.0) == []


def test_the_arms_offset_from_their_path_start_at_a_phases_ends():
    t = np.arange(0.0, 10.0, 0.01)
    q = np.zeros((len(t), 14))
    q[:, 3] = np.where(t < 5.0, 0.1 * np.maximum(t - 2.0, 0.0), 0.3 - 0.05 * (t - 5.0))  # out from 2 s, back from 5
    q[:, 10] = 0.2  # a joint that stays where it started
    away = arms_from_path_start(t, q, 2.0, 3.0, 5.0)
    back = arms_from_path_start(t, q, 2.0, 5.0, 9.0)
    assert away == pytest.approx([0.1, 0.299], abs=1e-9) and back == pytest.approx([0.3, 0.1005], abs=1e-9)
    assert arms_from_path_start(t, q, 2.0, 20.0, 30.0) is None


def test_the_base_course_against_the_persons_travel_over_a_phase():
    t = np.arange(0.0, 10.0, 1.0 / 120.0)
    back = math.radians(-148.9)  # the base backs along -148.9 deg, turning from 33.3 to 22.4 deg
    speed = 0.3 * np.clip(t - 2.0, 0.0, None)  # [m] travelled, from 2 s
    odom = np.column_stack([t, 1.0 + speed * math.cos(back), -2.0 + speed * math.sin(back),
                            np.radians(np.interp(t, [2.0, 9.0], [33.3, 22.4])), np.zeros_like(t), np.zeros_like(t)])
    tp = np.arange(0.0, 10.0, 1.0 / 60.0)  # the person at its own rate, along -135 deg
    walk = math.radians(-135.0)
    person = np.column_stack([tp, 2.0 + 0.3 * tp * math.cos(walk), -1.0 + 0.3 * tp * math.sin(walk), np.zeros_like(tp)])
    c = base_course(odom, person, 2.0, 9.0 + 1e-6)
    assert c["heading_deg"] == pytest.approx([33.3, 22.4], abs=0.05)
    assert c["travel_deg"] == pytest.approx(-148.9, abs=0.05)
    assert c["person_travel_deg"] == pytest.approx(-135.0, abs=0.05)
    # standing still (shorter than TRAVEL_MIN) has no direction; with no person (the physical robot) nor one
    # recorded over the whole window, the person's travel is not known
    assert base_course(odom, person, 0.0, 2.0)["travel_deg"] is None
    assert base_course(odom, person[:0], 2.0, 9.0)["person_travel_deg"] is None
    assert base_course(odom, person[tp > 3.0], 2.0, 9.0)["person_travel_deg"] is None
    assert base_course(odom, person, 20.0, 30.0) is None and base_course(odom[:0], person, 2.0, 9.0) is None
    # a dead-reckoned heading two turns on is said within +-180 deg
    odom[:, 3] += 4.0 * math.pi
    assert base_course(odom, person, 2.0, 9.0 + 1e-6)["heading_deg"] == pytest.approx([33.3, 22.4], abs=0.05)
    # a direction from TRAVEL_MIN on
    d = np.array([0.6, 0.8])
    assert travel_deg(0.999 * TRAVEL_MIN * d) is None
    assert travel_deg(1.001 * TRAVEL_MIN * d) == pytest.approx(math.degrees(math.atan2(0.8, 0.6)), abs=0.05)
