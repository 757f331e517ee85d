"""The paper's paths: speeds and switch times; path files and their errors."""
import math

import numpy as np
import pytest
import yaml

from bow_sim_bridge.person import PATHS, PathError, load_path, parse_path
from bow_sim_bridge.unicycle import Pose2D

START = Pose2D(2.0, 0.5, math.pi)  # facing the robot (-x)


def _speed(path, t, h=1e-4):
    a, b = path.pose_at(t - h, START), path.pose_at(t + h, START)
    return math.hypot(b.x - a.x, b.y - a.y) / (2 * h), math.remainder(b.theta - a.theta, 2 * math.pi) / (2 * h)


def test_backwards_turn_is_the_papers():
    p = PATHS["backwards_turn"]
    assert p.switch_times() == [0.0, 8.0, 16.0, 24.0, 26.0]
    assert _speed(p, 4.0) == pytest.approx((0.25, 0.0), abs=1e-6)
    assert _speed(p, 12.0) == pytest.approx((0.6, math.radians(11.25)), abs=1e-6)
    assert _speed(p, 20.0) == pytest.approx((0.25, 0.0), abs=1e-6)
    assert _speed(p, 25.0) == pytest.approx((0.0, 0.0), abs=1e-9)
    at8 = p.pose_at(8.0, START)  # backed up 2 m, away from the robot (+x), still facing it
    assert (at8.x, at8.y, at8.theta) == pytest.approx((4.0, 0.5, math.pi))
    at16 = p.pose_at(16.0, START)  # a quarter circle of radius 0.6 / 11.25 deg/s, backwards
    r = 0.6 / math.radians(11.25)
    assert abs(math.remainder(at16.theta - (math.pi + math.pi / 2), 2 * math.pi)) < 1e-9
    assert math.hypot(at16.x - at8.x, at16.y - at8.y) == pytest.approx(r * math.sqrt(2), rel=1e-9)
    assert p.pose_at(30.0, START) == p.pose_at(26.0, START)


def test_forward_park_is_the_papers():
    p = PATHS["forward_park"]
    assert p.switch_times() == [0.0, 10.0, 12.0, 26.0, 28.0, 38.0]
    assert _speed(p, 5.0) == pytest.approx((0.08, math.radians(4.5)), abs=1e-6)
    assert _speed(p, 11.0) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert _speed(p, 20.0) == pytest.approx((0.07, 0.0), abs=1e-6)
    assert _speed(p, 33.0) == pytest.approx((0.08, -math.radians(4.5)), abs=1e-6)
    # the sideways walk keeps facing one point (the robot): distance r = v / omega to it stays fixed
    r = 0.08 / math.radians(4.5)
    a, b = p.pose_at(0.0, START), p.pose_at(10.0, START)
    ca = (a.x + r * math.cos(a.theta), a.y + r * math.sin(a.theta))
    cb = (b.x + r * math.cos(b.theta), b.y + r * math.sin(b.theta))
    assert ca == pytest.approx(cb, abs=1e-9)
    assert len(p.obstacles) == 1
    end = p.pose_at(38.0, START)
    assert abs(math.remainder(end.theta - START.theta, 2 * math.pi)) < 1e-9  # turned back


def test_rotate_in_place():
    p = PATHS["rotate_in_place"]
    assert _speed(p, 3.0) == pytest.approx((0.0, math.radians(11.25)), abs=1e-6)
    end = p.pose_at(p.duration, START)
    assert (end.x, end.y) == pytest.approx((START.x, START.y))


def test_path_file_round_trip(tmp_path):
    f = tmp_path / "zig.yaml"
    f.write_text(yaml.safe_dump({"name": "zig", "segments": [
        {"until": 2.0, "forward": -0.2}, {"from": 3.0, "until": 5.0, "lateral": 0.1, "turn_deg_s": 5.0}]}))
    p = load_path(str(f))
    assert p.name == "zig" and p.switch_times() == [0.0, 2.0, 3.0, 5.0]
    assert _speed(p, 2.5) == pytest.approx((0.0, 0.0), abs=1e-9)


@pytest.mark.parametrize("data,field", [
    ({"segments": [{"until": 1.0}]}, "'name'"),
    ({"name": "x", "segments": []}, "'segments'"),
    ({"name": "x", "segments": [{"forward": 0.1}]}, r"segments\[0\].until is missing"),
    ({"name": "x", "segments": [{"until": 1.0, "forwrd": 0.1}]}, r"segments\[0\]: unknown field\(s\) \['forwrd'\]"),
    ({"name": "x", "segments": [{"until": 1.0, "forward": "fast"}]}, r"segments\[0\].forward must be a finite number"),
    ({"name": "x", "segments": [{"until": 2.0}, {"until": 1.0}]}, r"segments\[1\].until = 1.0 must be after"),
    ({"name": "x", "segments": [{"until": 1.0}], "obstacles": [{"center": [0, 0]}]}, r"obstacles\[0\]"),
    ({"name": "x", "segments": [{"until": 1.0, "forward": float("nan")}]}, r"segments\[0\].forward"),
])
def test_malformed_paths_name_the_bad_field(data, field):
    with pytest.raises(PathError, match=field):
        parse_path(data, "bad.yaml")


def test_unknown_path_name():
    with pytest.raises(PathError, match="unknown path 'sideways'"):
        load_path("sideways")


def test_long_paths_are_looked_up_exactly_and_overlaps_refused():
    """A 30-minute soak path (720 segments): the pose at any time equals integrating every segment before it
    in turn (the lookup is a binary search over cached segment start poses)."""
    from bow_sim_bridge.person import PersonPath, Segment, parse_path, shuttle_path
    from bow_sim_bridge.unicycle import Pose2D, integrate_planar

    path = parse_path(shuttle_path(1800.0), "soak")
    start = Pose2D(1.0, 0.5, 3.0)
    rng = np.random.default_rng(8)
    for t in list(rng.uniform(0.0, path.duration, 40)) + [0.0, 4.0, 5.0, path.duration]:
        pose = start
        for s in path.segments:
            if s.start < t:
                pose = integrate_planar(pose, s.forward, s.lateral, s.turn, min(t, s.end) - s.start)
        got = path.pose_at(t, start)
        assert (got.x, got.y, got.theta) == pytest.approx((pose.x, pose.y, pose.theta), abs=1e-12)
    with pytest.raises(ValueError, match="overlaps"):
        PersonPath("bad", (Segment(0.0, 2.0, 0.1, 0.0, 0.0, "a"), Segment(1.0, 3.0, 0.1, 0.0, 0.0, "b")))
