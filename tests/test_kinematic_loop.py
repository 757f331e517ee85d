"""The controllers alone on the kinematic model (`bow-cloth kinematic`): the person's turn and start against the
fake BOW's own scene, the loop against the give-up rule and the chair-to-person gap, and against a run on the
fake BOW itself (ground-truth hands) as ground truth."""
import json
import math

import domain_coordinator
import numpy as np
import pytest

from bow_cloth_bringup import cli
from bow_cloth_bringup.cotransport import RunConfig, run
from bow_cloth_bringup.kinematic_loop import (
    TurningPerson,
    WalkingPerson,
    parameters,
    phase_motion,
    run_loop,
    sideways_by_source,
    start_layout,
)
from bow_cloth_bringup.shipped import shipped_parameters
from bow_cloth_control.kinematics import BowKinematics
from bow_cloth_control.predictive import rollout
from bow_cloth_control.resources import pose_table_path, urdf_path
from bow_cloth_control.task_frame import task_frame
from bow_cloth_planner.table import PoseTable, desired_robot_frame
from bow_sim_bridge.cloth import ClothSpec
from bow_sim_bridge.fake_bow_node import CARRY_ARMS
from bow_sim_bridge.person import PersonPath, hand_positions, parse_path
from bow_sim_bridge.scene import SceneSpec, initial_layout
from bow_sim_bridge.unicycle import Pose2D
from bow_sim_bridge.world import BowWorld, new_client

NO_PERSON_ROWS = {"person_keep_out": 0.0, "person_clearance": 0.0}
# eq. 7 an equality, no person rows, the base on the plan: the give-up rule stops the turn
EQUALITY = {"wholebody_qp": {"weight_gripper_orientation": 0.0, "weight_base_plan": 1.0, **NO_PERSON_ROWS}}
SOFT = {"wholebody_qp": {"weight_gripper_orientation": 0.03, **NO_PERSON_ROWS}}  # eq. 7 a cost: into the person


def test_the_start_is_the_fake_bow_s():
    kin = BowKinematics()
    layout = start_layout(np.array(CARRY_ARMS), kin)
    client = new_client()  # pybullet's own forward kinematics of the robot, as the fake BOW places the sheet
    try:
        world = BowWorld(client, urdf_path(), 1 / 240, np.array(CARRY_ARMS))
        spec = SceneSpec(ClothSpec(held_edge=shipped_parameters("fake_bow")["held_edge"]))
        truth = initial_layout(world, spec)
    finally:
        client.disconnect()
    assert (layout.person.x, layout.person.y) == pytest.approx((truth.person_start.x, truth.person_start.y), abs=1e-6)
    assert math.cos(layout.person.theta - truth.person_start.theta) == pytest.approx(1.0)
    assert (layout.hands.forward, layout.hands.separation) == (truth.hands.forward, truth.hands.separation)
    assert layout.hands.height == pytest.approx(truth.hands.height, abs=1e-6)  # pybullet's poses are float32


def test_the_person_turns_on_the_spot_and_the_desired_frame_turns_rigidly_with_them():
    person = TurningPerson(math.radians(10.0), math.radians(90.0), settle=1.0)
    start = Pose2D(2.0, 0.5, math.pi)
    layout = start_layout(np.array(CARRY_ARMS), BowKinematics())
    table = PoseTable.load(pose_table_path())
    rel = []
    for t in (0.0, 1.0, 2.5, 5.0, 10.0, 12.0):
        body = person.body(t, start)
        assert (body.x, body.y) == (2.0, 0.5)
        assert body.theta - math.pi == pytest.approx(math.radians(10.0) * min(max(t - 1.0, 0.0), 9.0))
        frame, _ = desired_robot_frame(task_frame(*hand_positions(body, layout.hands)), table)
        c, s = math.cos(body.theta), math.sin(body.theta)
        d = frame.p[:2] - (body.x, body.y)
        yaw = math.atan2(frame.R[1, 0], frame.R[0, 0]) - body.theta
        rel.append((c * d[0] + s * d[1], -s * d[0] + c * d[1], math.cos(yaw), math.sin(yaw)))
    assert np.ptp(np.array(rel), axis=0) == pytest.approx(np.zeros(4), abs=1e-9)  # the same pose in the body frame
    assert person.duration == pytest.approx(10.0)


@pytest.mark.parametrize("bad", [dict(rate=0.0), dict(rate=math.nan), dict(rate=0.1, angle=-1.0),
                                 dict(rate=0.1, settle=-1.0)])
def test_a_turn_without_a_positive_rate_or_angle_is_refused(bad):
    with pytest.raises(ValueError):
        TurningPerson(**bad)


def test_bad_overrides_and_a_short_tail_are_refused():
    with pytest.raises(ValueError, match="fake_bow"):
        parameters(overrides={"fake_bow": {"cloth_rate": 60.0}})
    with pytest.raises(ValueError, match="no parameters"):
        parameters(overrides={"wholebody_qp": {"weight_nothing": 1.0}})
    with pytest.raises(ValueError, match="tail"):
        run_loop(TurningPerson(0.1, 0.1), tail=0.5)


def test_a_slow_short_turn_is_followed_clear_of_the_person():
    r = run_loop(TurningPerson(math.radians(2.0), math.radians(6.0)))
    assert r.completed and r.stopped_at is None and r.turned_deg == pytest.approx(6.0)
    assert r.position_error_max < 0.05 and r.orientation_error_max_deg < 5.0 and r.person_clearance_min > 0.3
    assert r.samples[-1]["t"] == pytest.approx(3.0 + 3.0 + 1.0)  # settle, turn, tail (sampled each second)
    assert r.predict and r.plans > 0 and r.qp_relaxed == 0 and r.qp_failures == 0


def test_the_rule_stops_ours_with_eq_7_an_equality_and_only_watches_the_paper_s():
    ours = run_loop(TurningPerson(math.radians(11.25)), overrides=EQUALITY)
    paper = run_loop(TurningPerson(math.radians(11.25)), profile="paper")
    assert ours.give_up and not ours.completed and 45.0 < ours.turned_deg < 90.0
    assert ours.samples[-1]["t"] > ours.stopped_at - 1.0  # the loop ended there, not at the path's end
    assert not paper.give_up and not paper.predict and paper.plans == 0
    assert paper.stopped_at is not None and paper.samples[-1]["t"] == pytest.approx(3.0 + 16.0 + 1.0)


def test_a_run_through_the_person_has_not_completed():
    r = run_loop(TurningPerson(math.radians(11.25)), predict=False, overrides=SOFT)
    assert r.stopped_at is None and r.turned_deg == pytest.approx(180.0)  # the rule never stopped it
    assert r.person_clearance_min < 0.0 and not r.completed


@pytest.mark.parametrize("predict", [True, False])
def test_with_the_person_rows_the_turn_is_followed_clear_of_the_person(predict):
    """The shipped settings, with the plan and without: the arms' rows keep their axes 0.4 m from the body axis the
    QP puts 0.35 m behind the hands (here the true one), so the arms keep 0.4 - 0.17 m from the torso's surface;
    the base keeps clear too."""
    qp = shipped_parameters("wholebody_qp")
    assert (qp["person_clearance"], qp["person_behind_hands"]) == (0.4, 0.35)
    r = run_loop(TurningPerson(math.radians(11.25)), predict=predict)
    assert r.completed and r.stopped_at is None and r.turned_deg == pytest.approx(180.0)
    assert r.person_arm_clearance_min >= 0.4 - 0.17 - 0.005 and r.person_clearance_min > 0.1
    assert r.qp_failures == 0 and (r.plans > 0) == predict


def test_a_path_of_one_turn_is_walked_as_the_turning_person_turns():
    """The same turn given as a path of one segment (the fake BOW's form) and as a turn on the spot: one loop."""
    rate = math.radians(11.25)
    walk = WalkingPerson(parse_path({"name": "turn", "segments": [{"until": 4.0, "turn_deg_s": 11.25}]}))
    turn = TurningPerson(rate, 4.0 * rate)
    assert walk.duration == pytest.approx(turn.duration)
    for t in (0.0, 2.0, 4.5, 7.0, 9.0):
        assert walk.turned(t) == pytest.approx(turn.turned(t))
    a, b = run_loop(walk), run_loop(turn)
    assert a.samples == b.samples and a.first_at_limit == b.first_at_limit and a.stopped_at == b.stopped_at
    assert a.phases[0]["base_yaw_deg"] == b.phases[0]["base_yaw_deg"]


def test_a_walk_reports_each_phase_and_refuses_what_it_cannot_walk(capsys):
    """`bow-cloth kinematic --path`: a line per phase of the path and the loop's summary as the last line."""
    walk = WalkingPerson.named("forward_park")
    assert cli.main(["kinematic", "--path", "forward_park"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    phases = json.loads(lines[-1])["result"]["phases"]
    assert [p["phase"] for p in phases] == [s.phase for s in walk.path.segments]
    assert len([line for line in lines if line.startswith("  ")]) == len(phases)
    drive = next(p for p in phases if p["phase"] == "forward")
    start = start_layout(np.array(CARRY_ARMS), BowKinematics()).person
    a, b = walk.body(drive["t_s"][0], start), walk.body(drive["t_s"][1], start)
    assert drive["person_travel_deg"] == pytest.approx(math.degrees(math.atan2(b.y - a.y, b.x - a.x)), abs=0.1)
    for argv in (["--path", "forward_park", "--turn", "90"], ["--path", "nowhere"]):
        assert cli.main(["kinematic", *argv]) == 2
        assert capsys.readouterr().err.startswith("bow-cloth kinematic: ")
    with pytest.raises(SystemExit):
        cli.main(["kinematic", "--path", "forward_park", "--rate", "5"])
    for path, settle in ((PersonPath("still", ()), 3.0), (walk.path, -1.0)):
        with pytest.raises(ValueError, match="segments and a settle"):
            WalkingPerson(path, settle)


def test_the_grippers_sideways_speed_splits_into_the_base_s_rotation_and_the_arms():
    """Against finite differences of the kinematics: the two parts sum to the midpoint's sideways speed, and with
    the arms still it is the rotation's alone."""
    kin, rng = BowKinematics(), np.random.default_rng(3)
    q = np.array(CARRY_ARMS) + rng.uniform(-0.2, 0.2, 14)
    base, dt = (0.4, -0.2, 0.6), 1e-6

    def midpoint(q, base):
        (_, p_l, _), (_, p_r, _) = kin.grippers(q, base)
        return 0.5 * (p_l + p_r)

    left = np.array([-math.sin(base[2]), math.cos(base[2]), 0.0])
    for u in (rng.uniform(-0.3, 0.3, 16), np.r_[np.zeros(14), 0.5, 0.4], np.r_[rng.uniform(-0.3, 0.3, 14), 0.5, 0.0]):
        rotation, arms = sideways_by_source(kin.grippers(q, base), base, u)
        moved = rollout(np.array(base), u[None, 14:], dt)[1]
        fd = left @ (midpoint(q + u[:14] * dt, tuple(moved)) - midpoint(q, base)) / dt
        assert rotation + arms == pytest.approx(fd, abs=1e-5)
        if not u[:14].any():  # the base alone: all of it is the rotation's (the forward speed gives none)
            assert rotation == pytest.approx(fd, abs=1e-5) and abs(fd) > 0.1


def test_phase_motion_measures_each_phase_on_its_own_rows():
    t = np.arange(0.0, 4.0, 0.01)
    q = np.zeros((len(t), 14))
    q[:, 3] = np.where(t < 1.0, 0.0, t - 1.0)  # one joint moves from the path's start at 1 s
    rows = np.column_stack([t, -0.1 * t, 0.1 * t, 0.05 * t, 0.2 * t, np.zeros_like(t), np.where(t < 2, 0.01, 0.03),
                            np.full_like(t, -0.02), q])
    first, second = phase_motion(rows, [("a", 0.0, 2.0), ("b", 2.0, 3.99), ("never", 5.0, 6.0)], 1.0)
    assert first["base_travel_deg"] == pytest.approx(135.0) and first["person_travel_deg"] == pytest.approx(0.0)
    assert first["base_yaw_deg"] == [0.0, pytest.approx(math.degrees(0.1), abs=0.05)]
    assert second["sideways_from_base_rotation_m_s"] == pytest.approx(0.03)
    assert second["sideways_from_arms_m_s"] == -0.02
    # as a run's figure: from the joints at the path's start, at a phase's first and last stamp before its end
    assert first["arms_from_path_start_rad"] == pytest.approx([0.0, 0.99])
    assert second["arms_from_path_start_rad"] == pytest.approx([1.0, 2.98])
    assert phase_motion(rows[:1], [("a", 0.0, 2.0)], 1.0) == []  # a phase the loop did not reach


@pytest.mark.slow
def test_the_loop_stops_when_the_fake_bow_does(tmp_path):
    """The controllers with eq. 7 an equality on the fake BOW (ground-truth hands, pybullet's robot, the sheet) and
    in the loop: the give-up rule stops both at the same time, after the same joint met its limit first."""
    loop = run_loop(TurningPerson(math.radians(11.25)), overrides=EQUALITY)
    with domain_coordinator.domain_id() as domain:
        run(RunConfig(path="rotate_in_place", out=str(tmp_path), domain_id=domain, quiet=True,
                      perception="ground_truth", duration=7.0, keyframes=(), overrides=EQUALITY))
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["task_controller_stopped"]["t_s"] == pytest.approx(loop.stopped_at, abs=0.3)
    first_sim = min(s["joint_limit_contacts"], key=lambda c: c["from_s"])
    first_loop = min(loop.first_at_limit, key=loop.first_at_limit.get)
    assert first_sim["joint"] == first_loop
    assert first_sim["from_s"] == pytest.approx(loop.first_at_limit[first_loop], abs=0.3)
    assert s["person_clearance_min_m"] == pytest.approx(loop.person_clearance_min, abs=0.02)


@pytest.mark.slow
def test_the_loop_moves_as_the_fake_bow_does(tmp_path):
    """The same controllers on the fake BOW (ground-truth hands, pybullet's robot, the sheet): the joints meet
    their limits at the same times and the chair comes as close to the person; the run, through the person, has
    not completed either."""
    loop = run_loop(TurningPerson(math.radians(11.25)), predict=False, overrides=SOFT)
    with domain_coordinator.domain_id() as domain:
        run(RunConfig(path="rotate_in_place", out=str(tmp_path), domain_id=domain, quiet=True,
                      perception="ground_truth", predict=False, overrides=SOFT, keyframes=()))
    s = json.loads((tmp_path / "summary.json").read_text())
    assert not s["completed"] and "the person overlapped" in s["reason"]
    assert s["person_clearance_min_m"] == pytest.approx(loop.person_clearance_min, abs=0.02)
    sim_first = {}
    for contact in s["joint_limit_contacts"]:
        sim_first.setdefault(contact["joint"], contact["from_s"])
    assert set(sim_first) == set(loop.first_at_limit)
    for joint, t in loop.first_at_limit.items():
        assert sim_first[joint] == pytest.approx(t, abs=0.3), joint


@pytest.mark.slow
def test_the_shipped_controllers_follow_the_rotation_in_place_on_the_fake_bow(tmp_path):
    """The paper's antagonistic path with the shipped settings (ground-truth hands): the fake BOW's run completes
    within the sheet's bounds (V/V* at most 10, mean at most 3), no joint past its limit, the base and the arms
    clear of the person, as the loop does; the arms' gap agrees with the loop's."""
    loop = run_loop(TurningPerson(math.radians(11.25)))
    with domain_coordinator.domain_id() as domain:
        run(RunConfig(path="rotate_in_place", out=str(tmp_path), domain_id=domain, quiet=True,
                      perception="ground_truth", keyframes=()))
    s = json.loads((tmp_path / "summary.json").read_text())
    assert loop.completed and s["completed"] and s["task_controller_stopped"] is None, s["reason"]
    assert s["strain"]["ratio_to_optimum_mean"] <= 3.0 and s["strain"]["ratio_to_optimum_max"] <= 10.0
    assert s["joint_limit_margin_min_rad"] > 0.0
    assert min(s["person_clearance_min_m"], s["person_arm_clearance_min_m"]) > 0.1
    assert s["person_arm_clearance_min_m"] == pytest.approx(loop.person_arm_clearance_min, abs=0.03)
