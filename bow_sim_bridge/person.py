"""The simulated person and the paths of the paper (section IV-B).

A path is a list of segments, each holding a constant body twist in the person's own frame (x the
way the person faces, y to their left) until an absolute time: ``forward`` and ``lateral`` [m/s] and
``turn`` [deg/s]. Between segments the person stands still. The person faces the robot, so "backing
up" is a negative ``forward``; "rotating about the robot" is a sideways walk while turning, which keeps
the person facing a point ``lateral / turn`` in front of them (the sheet and the robot).

The three paths of the paper, with its speeds and switch times:

- ``backwards_turn``: backs up at 0.25 m/s until t = 8 s; turns the corner at 11.25 deg/s with
  0.6 m/s until t = 16 s; backs up at 0.25 m/s until t = 24 s; stands until t = 26 s.
- ``forward_park``: rotates about the robot at 4.5 deg/s with 0.08 m/s (sideways, to the person's right)
  until t = 10 s; stands; moves forward at 0.07 m/s from t = 12 s to 26 s; stands; rotates back the
  other way (to the left) at 4.5 deg/s, 0.08 m/s from t = 28 s to 38 s. The workstation (0.5 x 0.8 m,
  0.55 m high) sits under the sheet's final position, between the person's and the robot's end points.
- ``rotate_in_place``: turns on the spot at 11.25 deg/s (the paper's antagonistic case) for 16 s (180 deg;
  the paper gives no duration).

Two harder paths beyond the paper's: ``backwards_turn_tight`` (its corner a 90-deg arc of radius 0.5 m at
0.3 m/s) and ``rotate_in_place_fast`` (180 deg at 22.5 deg/s).

The paper does not say which way the corner turn goes; ours turns to the person's left (positive turn).
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import yaml

from bow_sim_bridge.unicycle import Pose2D, integrate_planar


class PathError(ValueError):
    """A path (file) that cannot be used; the message names the bad field."""


@dataclass(frozen=True)
class Segment:
    """Constant body twist from ``start`` to ``end`` [s] of path time."""

    start: float
    end: float
    forward: float  # [m/s] along the way the person faces
    lateral: float  # [m/s] to the person's left
    turn: float  # [rad/s] counter-clockwise seen from above
    phase: str


@dataclass(frozen=True)
class Obstacle:
    """A box on the floor, in the person's start frame: centre (x, y) [m], size (x, y, z) [m]."""

    center: tuple
    size: tuple


@dataclass(frozen=True)
class PersonPath:
    """Segments in time order, not overlapping; gaps between them are standing still. Looking up a time is a
    binary search, and the pose at each segment's start is integrated once per start pose: a 30-minute soak
    path (720 segments) costs the physics step no more than a 26-s one."""

    name: str
    segments: tuple
    obstacles: tuple = ()
    description: str = ""

    def __post_init__(self):
        for a, b in zip(self.segments, self.segments[1:]):
            if b.start < a.end:
                raise ValueError(f"path '{self.name}': a segment starting at {b.start} s overlaps one ending at "
                                 f"{a.end} s")

    @property
    def duration(self) -> float:
        return self.segments[-1].end if self.segments else 0.0

    @cached_property
    def _starts(self) -> list:
        return [s.start for s in self.segments]

    def _segment(self, t: float) -> int:
        """Index of the last segment starting before ``t`` (-1: none)."""
        return bisect.bisect_left(self._starts, t) - 1

    def twist_at(self, t: float) -> tuple[float, float, float, str]:
        """(forward, lateral [m/s], turn [rad/s], phase) at path time ``t``; standing between segments."""
        k = bisect.bisect_right(self._starts, t) - 1  # the segment with start <= t, if t is inside it
        if k >= 0 and t < self.segments[k].end:
            s = self.segments[k]
            return s.forward, s.lateral, s.turn, s.phase
        return 0.0, 0.0, 0.0, "stand" if t < self.duration else "end"

    def switch_times(self) -> list[float]:
        return sorted({s.start for s in self.segments} | {s.end for s in self.segments})

    def _start_poses(self, start: Pose2D) -> list:
        """The pose at each segment's start, from ``start`` (cached: a person walks a path from one start)."""
        cache = self.__dict__.setdefault("_start_pose_cache", {})
        if start not in cache:
            poses, pose = [], start
            for s in self.segments:
                poses.append(pose)
                pose = integrate_planar(pose, s.forward, s.lateral, s.turn, s.end - s.start)
            if len(cache) > 8:
                cache.clear()
            cache[start] = poses
        return cache[start]

    def pose_at(self, t: float, start: Pose2D) -> Pose2D:
        """The person's pose at path time ``t`` [s] from ``start``, integrated exactly segment by segment."""
        k = self._segment(t)
        if k < 0:
            return start
        s = self.segments[k]
        return integrate_planar(self._start_poses(start)[k], s.forward, s.lateral, s.turn, min(t, s.end) - s.start)


def _seg(start, end, forward=0.0, lateral=0.0, turn_deg=0.0, phase=""):
    return Segment(start, end, forward, lateral, math.radians(turn_deg), phase)


PATHS = {
    "backwards_turn": PersonPath("backwards_turn", (
        _seg(0.0, 8.0, forward=-0.25, phase="back up"),
        _seg(8.0, 16.0, forward=-0.6, turn_deg=11.25, phase="turn"),
        _seg(16.0, 24.0, forward=-0.25, phase="back up"),
        _seg(24.0, 26.0, phase="pause"),
    ), description="backs up, turns backwards around a corner, backs up (fig. 7a)"),
    "forward_park": PersonPath("forward_park", (
        _seg(0.0, 10.0, lateral=-0.08, turn_deg=4.5, phase="rotate"),
        _seg(10.0, 12.0, phase="pause"),
        _seg(12.0, 26.0, forward=0.07, phase="forward"),
        _seg(26.0, 28.0, phase="pause"),
        _seg(28.0, 38.0, lateral=0.08, turn_deg=-4.5, phase="rotate back"),
    ), obstacles=(Obstacle(center=(1.34, 0.72), size=(0.5, 0.8, 0.55)),),  # under the final sheet
        description="moves right facing the robot, pushes it behind the workstation, moves back left (fig. 7b)"),
    "rotate_in_place": PersonPath("rotate_in_place", (
        _seg(0.0, 16.0, turn_deg=11.25, phase="rotate"),
    ), description="turns on the spot at 11.25 deg/s, the paper's antagonistic case (fig. 12)"),
    # harder antagonistic paths, beyond the paper's
    "backwards_turn_tight": PersonPath("backwards_turn_tight", (
        _seg(0.0, 8.0, forward=-0.25, phase="back up"),
        _seg(8.0, 8.0 + math.pi / 2 / 0.6, forward=-0.3, turn_deg=math.degrees(0.6), phase="turn"),
        _seg(8.0 + math.pi / 2 / 0.6, 16.0 + math.pi / 2 / 0.6, forward=-0.25, phase="back up"),
    ), description="the backwards turn with a 90-deg corner of radius 0.5 m at 0.3 m/s"),
    "rotate_in_place_fast": PersonPath("rotate_in_place_fast", (
        _seg(0.0, 8.0, turn_deg=22.5, phase="rotate"),
    ), description="turns on the spot at 22.5 deg/s, twice the paper's rate (180 deg)"),
}

_SEGMENT_FIELDS = {"until", "forward", "lateral", "turn_deg_s", "phase", "from"}


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise PathError(f"{where} must be a finite number, got {value!r}")
    return float(value)


def parse_path(data: dict, source: str = "path") -> PersonPath:
    """A path from its YAML form::

        name: zigzag
        description: optional text
        segments:              # in order; each lasts from the previous `until` (or `from`) to its own
          - {until: 4.0, forward: -0.25}
          - {from: 5.0, until: 9.0, lateral: 0.1, turn_deg_s: 5.0, phase: sidestep}
        obstacles:             # optional boxes, in the person's start frame
          - {center: [-0.5, 0.0], size: [0.5, 0.9, 0.55]}
    """
    if not isinstance(data, dict):
        raise PathError(f"{source}: a path is a mapping with 'name' and 'segments'")
    unknown = set(data) - {"name", "description", "segments", "obstacles"}
    if unknown:
        raise PathError(f"{source}: unknown field(s) {sorted(unknown)}")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise PathError(f"{source}: 'name' must be a non-empty string")
    segments_in = data.get("segments")
    if not isinstance(segments_in, list) or not segments_in:
        raise PathError(f"{source}: 'segments' must be a non-empty list")
    segments, t = [], 0.0
    for k, s in enumerate(segments_in):
        where = f"{source}: segments[{k}]"
        if not isinstance(s, dict):
            raise PathError(f"{where} must be a mapping")
        bad = set(s) - _SEGMENT_FIELDS
        if bad:
            raise PathError(f"{where}: unknown field(s) {sorted(bad)} (allowed: {sorted(_SEGMENT_FIELDS)})")
        if "until" not in s:
            raise PathError(f"{where}.until is missing")
        start = _number(s["from"], f"{where}.from") if "from" in s else t
        end = _number(s["until"], f"{where}.until")
        if start < t:
            raise PathError(f"{where}.from = {start} overlaps the previous segment (ends at {t})")
        if end <= start:
            raise PathError(f"{where}.until = {end} must be after its start {start}")
        values = {key: _number(s.get(key, 0.0), f"{where}.{key}") for key in ("forward", "lateral", "turn_deg_s")}
        if abs(values["forward"]) > 3.0 or abs(values["lateral"]) > 3.0:
            raise PathError(f"{where}: walking faster than 3 m/s")
        phase = s.get("phase", f"segment {k}")
        if not isinstance(phase, str):
            raise PathError(f"{where}.phase must be a string")
        segments.append(_seg(start, end, values["forward"], values["lateral"], values["turn_deg_s"], phase))
        t = end
    obstacles = []
    for k, o in enumerate(data.get("obstacles") or []):
        where = f"{source}: obstacles[{k}]"
        if not isinstance(o, dict) or set(o) != {"center", "size"}:
            raise PathError(f"{where} must have exactly 'center' and 'size'")
        if not (isinstance(o["center"], list) and len(o["center"]) == 2):
            raise PathError(f"{where}.center must be [x, y]")
        if not (isinstance(o["size"], list) and len(o["size"]) == 3):
            raise PathError(f"{where}.size must be [x, y, z]")
        center = tuple(_number(v, f"{where}.center") for v in o["center"])
        size = tuple(_number(v, f"{where}.size") for v in o["size"])
        if min(size) <= 0:
            raise PathError(f"{where}.size must be positive")
        obstacles.append(Obstacle(center, size))
    description = data.get("description", "")
    return PersonPath(name, tuple(segments), tuple(obstacles), str(description))


def shuttle_path(duration: float, speed: float = 0.25, leg: float = 4.0, pause: float = 1.0) -> dict:
    """A soak path (YAML form): back up ``leg`` s, pause, walk forward ``leg`` s, pause, again and again."""
    segments, t = [], 0.0
    while t < duration:
        for forward, phase in ((-speed, "back up"), (0.0, "pause"), (speed, "forward"), (0.0, "pause")):
            t_end = t + (leg if forward else pause)
            segments.append({"until": round(t_end, 6), "forward": forward, "phase": phase})
            t = t_end
    return {"name": "shuttle", "description": f"back and forth at {speed} m/s for {duration:g} s",
            "segments": segments}


def path_to_yaml(path: PersonPath, until: float | None = None) -> dict:
    """The YAML form of ``path`` (as :func:`parse_path` reads it), cut at path time ``until`` if given: the
    person stands still from then on."""
    segments = []
    for s in path.segments:
        if until is not None and s.start >= until:
            break
        segments.append({"from": s.start, "until": s.end if until is None else min(s.end, until),
                         "forward": s.forward, "lateral": s.lateral, "turn_deg_s": math.degrees(s.turn),
                         "phase": s.phase})
    return {"name": path.name, "description": path.description, "segments": segments,
            "obstacles": [{"center": list(o.center), "size": list(o.size)} for o in path.obstacles]}


def load_path(name_or_file: str) -> PersonPath:
    """A library path by name, or a path from a YAML file."""
    if name_or_file in PATHS:
        return PATHS[name_or_file]
    path = Path(name_or_file)
    if path.suffix not in (".yaml", ".yml"):
        raise PathError(f"unknown path '{name_or_file}' (library: {', '.join(PATHS)}; or a .yaml file)")
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as err:
        raise PathError(f"cannot read path file {path}: {err}") from None
    except yaml.YAMLError as err:
        raise PathError(f"{path}: not valid YAML: {err}") from None
    return parse_path(data, str(path))


TORSO_RADIUS = 0.17  # [m] the person's torso, a vertical cylinder about the body centre (drawn, not collided with)


@dataclass(frozen=True)
class Hands:
    """Where the person holds their hands relative to their body (person frame, metres)."""

    forward: float = 0.35  # in front of the body centre
    height: float = 0.845  # above the floor
    separation: float = 0.4  # between the hands


def hand_positions(body: Pose2D, hands: Hands) -> tuple[np.ndarray, np.ndarray]:
    """World positions (3,) of the left and right hand for a body pose."""
    c, s = math.cos(body.theta), math.sin(body.theta)
    out = []
    for side in (1.0, -1.0):
        lx, ly = hands.forward, side * hands.separation / 2.0
        out.append(np.array([body.x + c * lx - s * ly, body.y + s * lx + c * ly, hands.height]))
    return out[0], out[1]
