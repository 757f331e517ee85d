"""The paper's claims judged on a run's summary: each verdict follows the run's own figures across its criterion
(synthetic summaries that sit on either side of it), and a run that ended early leaves the rest not reached."""
import copy
import json

import pytest

from bow_cloth_bringup import paper_claims as pc
from bow_cloth_bringup import results_doc
from bow_cloth_bringup.shipped import shipped_parameters


def _phase(name, t0, t1, share, V=0.15, reversals=0):
    return {"name": name, "start_s": t0, "end_s": t1, "base_share_of_gripper_motion": share,
            "base_arm_motion_by_second": [[share, 1.0 - share]] * int(t1 - t0),
            "base_reversals": reversals, "strain": {"mean": V}, "tracking_error": {"position_m": {"max": 0.05}},
            "base_speed_max": {"v_m_s": 0.6, "omega_rad_s": 0.2}}


def _summary(phases, contacts=(), completed=True, stretch=1.8, peak=0.3, settled=0.108, settling=0.05):
    return {"completed": completed, "reason": "path completed" if completed else "stopped", "phases": phases,
            "strain": {"max_stretch": stretch}, "joint_limit_contacts": list(contacts),
            "initial_transient": {"peak_V": peak, "peak_at_s": 0.4, "settled_V": settled, "settling_time_s": settling}}


BT = _summary([_phase("settle", 0, 3, 0.5), _phase("back up", 3, 11, 0.95, 0.15), _phase("turn", 11, 19, 0.85, 0.2),
               _phase("back up", 19, 27, 0.93, 0.16)],
              contacts=[{"joint": "left_e0", "from_s": 14.0, "to_s": 15.5, "min_margin_rad": 0.05}])


def _verdicts(path, s):
    return {c.paper: c.verdict for c in pc.judge(path, s)}


def test_a_backwards_turn_like_the_papers_reproduces_every_claim():
    assert all(_verdicts("backwards_turn", BT).values()), pc.judge("backwards_turn", BT)


@pytest.mark.parametrize("change,claim", [
    (lambda s: s["phases"][2].update(base_share_of_gripper_motion=0.95 - pc.ARMS_ENGAGE / 2), "arms become more"),
    (lambda s: (s["phases"][1].update(base_share_of_gripper_motion=pc.BASE_LEADS - 0.01),  # the turn still lower
                s["phases"][2].update(base_share_of_gripper_motion=pc.BASE_LEADS - 0.1)), "arms stay static"),
    (lambda s: s["joint_limit_contacts"][0].update(joint="right_e0"), "left gripper"),
    (lambda s: s["joint_limit_contacts"][0].update(from_s=20.0, to_s=21.0), "left gripper"),
    (lambda s: s["initial_transient"].update(peak_V=pc.SPIKE_RATIO * 0.108 - 0.001), "start spike"),
    (lambda s: s["phases"][3]["strain"].update(mean=0.25), "falls back"),
    (lambda s: s["strain"].update(max_stretch=pc.TORN_STRETCH), "completes"),
])
def test_each_backwards_turn_claim_fails_across_its_criterion(change, claim):
    s = copy.deepcopy(BT)
    change(s)
    failed = [text for text, v in _verdicts("backwards_turn", s).items() if v is False]
    assert len(failed) == 1 and claim in failed[0], failed


def test_a_run_that_ended_before_the_turn_leaves_its_claims_not_reached():
    s = _summary(BT["phases"][:2], completed=False)
    v = _verdicts("backwards_turn", s)
    assert v["the path completes with the sheet held"] is False
    assert v["in the turn the left gripper is out of position at a joint limit"] is None
    assert v["in the turn the arms become more engaged (the base cannot slide)"] is None


def test_rotate_in_place_fails_after_arms_then_zig_zag():
    s = _summary([_phase("settle", 0, 3, 0.5), _phase("rotate", 3, 10, 0.3, reversals=pc.ZIGZAG_REVERSALS)],
                 completed=False)
    assert all(_verdicts("rotate_in_place", s).values())
    s["phases"][1].update(base_reversals=pc.ZIGZAG_REVERSALS - 1, base_share_of_gripper_motion=0.6,
                          base_arm_motion_by_second=[[0.6, 0.4]] * 7)
    s.update(completed=True)
    v = _verdicts("rotate_in_place", s)
    assert not any(v.values()), v


def test_the_arms_first_claim_reads_the_rotations_first_seconds():
    """The arms try first: the base share of the rotation's first ARMS_FIRST_S seconds decides, summed over those
    whole seconds, whatever the base does later; a run without the per-second figures is not judged."""
    n = int(pc.ARMS_FIRST_S)
    later = [[0.9, 0.1]] * 6
    rotate = _phase("rotate", 3, 3 + n + 6, 0.7)
    s = _summary([_phase("settle", 0, 3, 0.5), rotate], completed=False)
    # base 0 then 0.8 of 2 units of motion: 0.4 over the first two seconds, though the whole rotation's is higher
    rotate["base_arm_motion_by_second"] = [[0.0, 1.0]] + [[1.6, 0.4]] * (n - 1) + later
    first = sum(r[0] for r in rotate["base_arm_motion_by_second"][:n]) / \
        sum(sum(r) for r in rotate["base_arm_motion_by_second"][:n])
    (claim,) = [c for c in pc.judge("rotate_in_place", s) if c.paper == pc.ARMS_FIRST]
    assert claim.verdict is (first < 0.5) and f"base share {first:.3f} over the rotation's first" in claim.measured
    assert "0.700 over the whole rotation" in claim.measured
    rotate["base_arm_motion_by_second"] = [[0.6, 0.4]] * n + [[0.0, 1.0]] * 6  # the base first, the arms later
    (claim,) = [c for c in pc.judge("rotate_in_place", s) if c.paper == pc.ARMS_FIRST]
    assert claim.verdict is False
    del rotate["base_arm_motion_by_second"]
    (claim,) = [c for c in pc.judge("rotate_in_place", s) if c.paper == pc.ARMS_FIRST]
    assert claim.verdict is None


def test_forward_park_names_the_right_shoulder():
    phases = [_phase("settle", 0, 3, 0.5), _phase("rotate", 3, 13, 0.6), _phase("pause", 13, 15, 0.5),
              _phase("forward", 15, 29, 0.95), _phase("pause", 29, 31, 0.5), _phase("rotate back", 31, 41, 0.6)]
    contacts = [{"joint": "left_s0", "from_s": 8.0, "to_s": 12.0, "min_margin_rad": 0.05},
                {"joint": "right_s1", "from_s": 36.0, "to_s": 40.0, "min_margin_rad": 0.05}]
    assert all(_verdicts("forward_park", _summary(phases, contacts)).values())
    contacts[1]["joint"] = "right_w1"  # a wrist, not the shoulder
    v = _verdicts("forward_park", _summary(phases, contacts))
    assert [k for k, x in v.items() if x is False] == [
        "in the final rotation the arms turn until the right shoulder's joint limit"]


def test_the_drive_says_whether_the_arms_came_back_towards_their_start():
    phases = [_phase("settle", 0, 3, 0.5), _phase("rotate", 3, 13, 0.6), _phase("forward", 15, 29, 0.82)]
    measured = {}
    for offsets, went in (([1.03, 1.85], "further from it"), ([1.03, 0.4], "towards it"), (None, None)):
        phases[2]["arms_from_path_start_rad"] = offsets
        (drive,) = [c for c in pc.judge("forward_park", _summary(phases)) if c.paper == pc.DRIVING]
        assert drive.verdict is False  # the base share alone decides the verdict
        measured[went] = drive.measured
        if went:
            assert f"{offsets[0]:.2f} -> {offsets[1]:.2f} rad" in drive.measured and f"({went})" in drive.measured
    assert "rad from where they started" not in measured[None]


@pytest.mark.parametrize("heading,travel,person,line", [
    (22.4, -148.9, -135.0, 45.0),  # backing up: in line heads opposite to the person's walk
    (-140.0, -148.9, -135.0, -135.0),  # driving forward the person's way
    (-20.0, 175.0, -170.0, 10.0),  # backing up, across the +-180 wrap
    (170.0, 175.0, -170.0, -170.0),  # forward, across the wrap
    (0.0, 0.0, 0.0, 0.0), (0.0, 180.0, 0.0, 180.0)])
def test_the_heading_in_line_with_the_persons_travel(heading, travel, person, line):
    assert pc.in_line_heading(heading, travel, person) == pytest.approx(line)


def test_the_drive_says_how_the_base_headed_against_the_persons_line():
    phases = [_phase("settle", 0, 3, 0.5), _phase("rotate", 3, 13, 0.6), _phase("forward", 15, 29, 0.82)]

    def drive():
        (c,) = [c for c in pc.judge("forward_park", _summary(phases)) if c.paper == pc.DRIVING]
        return c.measured
    assert "heading" not in drive()  # a run from before the course was measured
    phases[2]["base_course"] = {"heading_deg": [33.3, 22.4], "travel_deg": -148.9, "person_travel_deg": -135.0}
    assert "the base's heading 33.3 -> 22.4 deg against 45.0 in line with the person" in drive()
    assert "its travel -148.9 deg against the person's -135.0" in drive()
    phases[2]["base_course"]["person_travel_deg"] = None  # no person recorded: nothing to be in line with
    assert "heading" not in drive()


def test_a_phase_a_final_hold_cut_short_is_not_judged():
    """A run that ended on a hold (the robot stood, its input untrustworthy) says nothing of the motion of the phase
    the hold began in; the phases before it are judged."""
    s = _summary([_phase("settle", 0, 3, 0.5), _phase("rotate", 3, 4.6, 0.0003, reversals=0)], completed=False)
    s["held_from_s"] = 3.5
    v = {c.paper: (c.verdict, c.measured) for c in pc.judge("rotate_in_place", s)}
    assert [x for x, _ in v.values()] == [None, None, None]  # not the paper's failure: it never rotated
    assert v[pc.ARMS_FIRST][1] == "the robot held still from t = 3.5 s"
    s["held_from_s"] = 4.6  # the rotation ended before the hold: judged
    assert [c.verdict for c in pc.judge("rotate_in_place", s)] == [True, True, False]
    bt = copy.deepcopy(BT)
    bt.update(completed=False, held_from_s=12.0)  # held in the turn: the straight still counts
    v = _verdicts("backwards_turn", bt)
    assert v[pc.STRAIGHT] is True and v[pc.TURN_ARMS] is None and v[pc.TURN_LIMIT] is None and v[pc.TURN_V] is None


def test_every_path_has_the_same_claims_whatever_the_run_reached():
    """The page lines the two profiles' verdicts up claim by claim."""
    rip = _summary([_phase("settle", 0, 3, 0.5), _phase("rotate", 3, 19, 0.3)])
    full = {"backwards_turn": BT, "rotate_in_place": rip}
    for path, s in full.items():
        early = _summary(s["phases"][:1], completed=False)
        assert [(c.figure, c.paper) for c in pc.judge(path, early)] == [(c.figure, c.paper) for c in pc.judge(path, s)]


def test_the_turn_claim_says_what_the_path_asked_of_the_arms():
    s = copy.deepcopy(BT)
    s["phases"][1]["base_alone_shortfall"], s["phases"][2]["base_alone_shortfall"] = 0.015, 0.25
    (turn,) = [c for c in pc.judge("backwards_turn", s) if c.paper == pc.TURN_ARMS]
    assert "all but 25.0 % of the grippers' wanted planar motion there (1.5 % backing up)" in turn.measured
    (older,) = [c for c in pc.judge("backwards_turn", BT) if c.paper == pc.TURN_ARMS]  # a summary without it
    assert "all but" not in older.measured and older.verdict == turn.verdict


def test_the_rotation_claim_says_what_the_path_left_to_the_arms():
    s = _summary([_phase("settle", 0, 3, 0.5), _phase("rotate", 3, 10, 0.3, reversals=pc.ZIGZAG_REVERSALS)],
                 completed=False)
    s["phases"][1]["base_alone_shortfall"] = 0.23
    (arms,) = [c for c in pc.judge("rotate_in_place", s) if c.paper == pc.ARMS_FIRST]
    assert arms.measured == "base share 0.300 over the rotation's first 2 s, 0.300 over the whole rotation; the " \
                            "base alone could give all but 23.0 % of the grippers' wanted planar motion there"


def test_the_start_spike_line_says_when_the_arms_first_moved():
    s = copy.deepcopy(BT)
    (line,) = [c for c in pc.judge("backwards_turn", s) if "start spike" in c.paper]
    assert "first move" not in line.measured  # a summary from before the metric: nothing said
    s["initial_transient"]["arms_first_move_s"] = 0.19
    (line,) = [c for c in pc.judge("backwards_turn", s) if "start spike" in c.paper]
    assert "the arms first move at 0.19 s" in line.measured and "bow-cloth transient" in line.measured


def test_the_results_page_judges_the_paper_profile_with_sight_rows_beside_the_others(tmp_path):
    """The forward park's `paper` run stops early; the run that gets further (the paper's controller plus the
    line-of-sight rows) has its own column in the claims table, its verdicts those of its summary."""
    phases = [_phase("settle", 0, 3, 0.5), _phase("rotate", 3, 13, 0.6), _phase("pause", 13, 15, 0.5),
              _phase("forward", 15, 29, 0.95), _phase("pause", 29, 31, 0.5), _phase("rotate back", 31, 41, 0.6)]
    ours = _summary(phases)
    sight = _summary(phases, [{"joint": "right_s0", "from_s": 36.0, "to_s": 40.0, "min_margin_rad": 0.05}])
    sight["controller"] = "paper"
    (tmp_path / "forward_park_paper_sight").mkdir()
    (tmp_path / "forward_park_paper_sight" / "summary.json").write_text(json.dumps(sight))
    lines = results_doc._claims_section(tmp_path, tmp_path / "pictures", {"forward_park": ours})
    start = lines.index("### forward_park")
    assert lines[start + 2] == "| fig. | the paper | `paper` profile | `paper` + line-of-sight rows | ours |"
    rows = {row.split(" | ")[1]: row.strip("| ").split(" | ") for row in lines[start + 4:] if row.startswith("| 10")}
    for c in pc.judge("forward_park", sight):
        if c.figure.startswith("10"):
            assert rows[c.paper][3] == results_doc._verdict(c)
    final = rows["in the final rotation the arms turn until the right shoulder's joint limit"]
    assert final[2] == "not run" and final[3].startswith("reproduced") and final[4].startswith("**not reproduced**")


def test_the_ablation_rows_judge_each_changed_run_beside_its_unchanged_profile(tmp_path):
    """A run of ABLATIONS is judged on its claims in its own column, beside the profile it changes; one not made
    says so."""
    name = "backwards_turn_paper_effort"
    path, profile, change, claims, _ = results_doc.ABLATIONS[name]
    unchanged = dict(copy.deepcopy(BT), controller="paper", node_status={"hand_extraction: hand extraction": {
        "values": {"detection_rate_left": "0.577", "detection_rate_right": "0.644"}}})
    unchanged["phases"][1]["base_share_of_gripper_motion"] = 0.86  # the base does not lead: not reproduced
    changed = dict(copy.deepcopy(BT), controller="paper")  # it leads (0.95): reproduced
    for folder, s in ((f"{path}_paper", unchanged), (name, changed)):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "summary.json").write_text(json.dumps(s))
    lines = results_doc._ablations_section(tmp_path, {})
    rows = [row.strip("| ").split(" | ") for row in lines if row.startswith(f"| {path} | `{profile}` | {change} |")]
    assert [r[4] for r in rows] == list(claims)
    expected = {c.paper: c for c in pc.judge(path, changed)}
    before = {c.paper: c for c in pc.judge(path, unchanged)}
    for r in rows:
        assert r[5] == results_doc._verdict(before[r[4]]) and r[6] == results_doc._verdict(expected[r[4]])
        assert r[7] == "0.58 / 0.64 → n/a"  # the gloves hand extraction found, unchanged → changed
    straight = next(r for r in rows if r[4] == pc.STRAIGHT)
    assert straight[5].startswith("**not reproduced**") and straight[6].startswith("reproduced")
    # the runs not made (the forward park's) are said to be missing, not judged
    assert all(row.endswith("| not run | not run | n/a → n/a |") for row in lines if row.startswith("| forward_park |"))


def test_the_ablations_change_what_their_rows_say():
    """Each ablation's run differs from its profile exactly by the change its row names (ours' lambda_3 read from
    the shipped file, and the weight of ours' plan)."""
    ours = shipped_parameters("wholebody_qp")
    effort = results_doc.ABLATIONS["backwards_turn_paper_effort"][-1]["overrides"]["wholebody_qp"]
    assert effort == {"weight_arm_effort": ours["weight_arm_effort"]}
    assert shipped_parameters("wholebody_qp", "paper")["weight_arm_effort"] == 0.0
    plan = results_doc.ABLATIONS["backwards_turn_paper_predict"][-1]["overrides"]["wholebody_qp"]
    assert plan == {"weight_base_plan": ours["weight_base_plan"]}
    for name, (path, profile, _, _, kw) in results_doc.ABLATIONS.items():
        assert kw["path"] == path and kw.get("controller", "ours") == profile, name
        assert results_doc.COMPARISONS[name] == kw
