"""``bow-cloth check``: what a person checks at hardware bring-up, against a running robot (fake or real).

Listens for ``timeout`` seconds and prints one PASS/FAIL line per check:

- every robot topic is alive at its expected rate (joint states, odometry, both camera streams and
  their camera_info, diagnostics, the robot description);
- the joint names are the contract's, in its order, the positions are inside the URDF's limits, and the
  published ``/robot_description`` has the same joints and limits as ``config/bow.urdf``;
- the camera intrinsics are plausible (focal lengths, principal point, field of view, image sizes match
  their camera_info, known encodings);
- clocks agree: the median of the stamps' offset from the reference clock (the latest ``/clock`` when a
  simulator publishes one, else this machine's wall clock: a robot PC out of NTP sync shows here) is within
  0.25 s, and the camera's median offset is within 0.25 s of the joint states';
- the controllers are ready: someone subscribes to ``/cmd_vel`` and ``/arm_velocity_controller/commands``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from urdf_parser_py.urdf import URDF

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.executor import LeanExecutor
from bow_cloth_control.resources import urdf_path

# topic -> minimum rate [Hz] over the listening window
RATES = {"/joint_states": 50.0, "/odom": 20.0, "/head_camera/color/image_raw": 5.0,
         "/head_camera/depth/image_raw": 5.0, "/head_camera/color/camera_info": 5.0,
         "/head_camera/depth/camera_info": 5.0, "/diagnostics": 0.5}
CLOCK_TOLERANCE = 0.25  # [s]


@dataclass
class Check:
    name: str
    ok: bool
    detail: str

    def line(self) -> str:
        return f"{'PASS' if self.ok else 'FAIL'}  {self.name}: {self.detail}"


def urdf_joint_limits(urdf_xml: str) -> dict:
    """joint name -> (lower, upper, velocity) of the revolute joints of a URDF text."""

    robot = URDF.from_xml_string(urdf_xml)
    return {j.name: (j.limit.lower, j.limit.upper, j.limit.velocity) for j in robot.joints
            if j.type == "revolute" and j.limit is not None}


def check(timeout: float = 5.0, domain_id: int | None = None, print_lines: bool = True) -> bool:
    return all(c.ok for c in run_checks(timeout, domain_id, print_lines))


def run_checks(timeout: float = 5.0, domain_id: int | None = None, print_lines: bool = True) -> list[Check]:
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    checks: list[Check] = []
    try:
        node = Node("bow_check", context=ctx)
        ex = LeanExecutor(context=ctx)
        ex.add_node(node)
        clock = {"t": None, "n": 0}  # the latest /clock: the reference time when a simulator publishes one
        seen: dict[str, list] = {t: [] for t in RATES}
        last: dict[str, object] = {}
        skew: dict[str, list] = {t: [] for t in RATES}

        def on_clock(msg):
            clock["t"] = ros_io.time_from_msg(msg.clock)
            clock.setdefault("t0", clock["t"])
            clock["n"] += 1

        def make_cb(name):
            def cb(msg):
                sim_now = clock["t"]  # None until a /clock came
                seen[name].append((time.monotonic(), sim_now))
                last[name] = msg
                if hasattr(msg, "header"):
                    skew[name].append((sim_now, (time.time() if sim_now is None else sim_now)
                                       - ros_io.time_from_msg(msg.header.stamp)))
            return cb

        node.create_subscription(ros_io.msg_class(bow.CLOCK), bow.CLOCK.relative, on_clock, ros_io.qos(bow.CLOCK))
        topics = {t.name: t for t in bow.TOPICS}
        for name in RATES:
            node.create_subscription(ros_io.msg_class(topics[name]), topics[name].relative, make_cb(name),
                                     ros_io.qos(topics[name]))
        description = []
        node.create_subscription(ros_io.msg_class(bow.ROBOT_DESCRIPTION), bow.ROBOT_DESCRIPTION.relative,
                                 description.append, ros_io.qos(bow.ROBOT_DESCRIPTION))
        t0_wall = time.monotonic()
        while time.monotonic() - t0_wall < timeout:
            ex.spin_once(timeout_sec=0.05)
        # --- rates ---------------------------------------------------------------------------------
        sim = clock["n"] > 0
        checks.append(Check("clock", True, "sim time (/clock published)" if sim
                            else "wall time (no /clock)"))
        # on sim time the rates are per sim second (a simulator may run slower than real time)
        span = (clock["t"] - clock["t0"]) if sim else timeout
        for name, minimum in RATES.items():
            n = sum(1 for _, c in seen[name] if c is not None) if sim else len(seen[name])
            rate = n / span if span > 0 else 0.0
            checks.append(Check(f"rate {name}", rate >= minimum,
                                f"{rate:.1f} Hz (expected >= {minimum:g})" if n else "nothing received"))
        # --- joints ---------------------------------------------------------------------------------
        shipped = urdf_joint_limits(urdf_path().read_text())
        js = last.get("/joint_states")
        if js is None:
            checks.append(Check("joint names", False, "no /joint_states received"))
        else:
            names = tuple(js.name)
            checks.append(Check("joint names", names == bow.JOINT_STATE_NAMES,
                                "as the contract" if names == bow.JOINT_STATE_NAMES else
                                f"got {names}, expected {bow.JOINT_STATE_NAMES}"))
            outside = [f"{n} = {p:.3f}" for n, p in zip(names, js.position)
                       if n in shipped and not (shipped[n][0] - 1e-3 <= p <= shipped[n][1] + 1e-3)]
            finite = all(math.isfinite(p) for p in js.position)
            checks.append(Check("joint positions", finite and not outside,
                                "finite, inside the URDF limits" if finite and not outside
                                else "outside limits: " + ", ".join(outside) if outside else "NaN/inf position"))
        if not description:
            checks.append(Check("robot_description", False, "nothing latched on /robot_description"))
        else:
            try:
                published = urdf_joint_limits(description[-1].data)
                diff = [n for n in bow.ARM_JOINTS if n not in published or
                        not np.allclose(published[n], shipped[n], atol=1e-6)]
                checks.append(Check("robot_description", not diff, "arm joints and limits equal config/bow.urdf"
                                    if not diff else "differ from config/bow.urdf: " + ", ".join(diff)))
            except Exception as err:  # noqa: BLE001 - any parse error is a failed check
                checks.append(Check("robot_description", False, f"not a parsable URDF: {err}"))
        # --- camera ------------------------------------------------------------------------------------
        for kind in ("color", "depth"):
            info, image = last.get(f"/head_camera/{kind}/camera_info"), last.get(f"/head_camera/{kind}/image_raw")
            checks.append(_camera_check(kind, info, image))
        # --- clocks ------------------------------------------------------------------------------------
        offsets = {}
        for name in ("/joint_states", "/odom", "/head_camera/color/image_raw"):
            s = np.array([d for c, d in skew[name] if (c is not None) == sim])
            if s.size:
                checks.append(clock_check(name, s))
                offsets[name] = float(np.median(s))
        if {"/joint_states", "/head_camera/color/image_raw"} <= set(offsets):
            d = offsets["/head_camera/color/image_raw"] - offsets["/joint_states"]
            checks.append(Check("clock camera vs joints", abs(d) <= CLOCK_TOLERANCE,
                                f"the camera's stamps {abs(d) * 1e3:.0f} ms {'behind' if d >= 0 else 'ahead of'} "
                                "the joint states' in the median"))
        # --- controllers ready -------------------------------------------------------------------------
        for t in (bow.CMD_VEL, bow.ARM_VELOCITY_COMMAND):
            n = node.count_subscribers(t.name)
            checks.append(Check(f"controller {t.name}", n > 0, f"{n} subscriber(s)" if n else "nobody listens"))
        ex.remove_node(node)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    if print_lines:
        for c in checks:
            print(c.line())
        failed = sum(not c.ok for c in checks)
        print(f"{'PASS' if not failed else 'FAIL'}: {len(checks) - failed} of {len(checks)} checks passed")
    return checks


def clock_check(name: str, skew: np.ndarray) -> Check:
    """Whether ``name``'s stamps agree with this node's clock, from ``skew`` (n,): its clock at each message's
    arrival minus the message's stamp [s]. A clock out of sync offsets every message; a delivery late under load
    only some, so the median is judged and the worst only shown."""
    offset, worst = float(np.median(skew)), float(np.max(np.abs(skew)))
    return Check(f"clock {name}", abs(offset) <= CLOCK_TOLERANCE,
                 f"stamps {offset * 1e3:.0f} ms behind this node's clock in the median, {worst * 1e3:.0f} ms at "
                 f"most (tolerance {CLOCK_TOLERANCE * 1e3:.0f} ms)")


def _camera_check(kind: str, info, image) -> Check:
    name = f"camera {kind}"
    if info is None or image is None:
        return Check(name, False, "no camera_info or no image")
    K = np.array(info.k).reshape(3, 3)
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    problems = []
    if not (fx > 0 and fy > 0 and abs(fx - fy) / fx < 0.2):
        problems.append(f"focal lengths fx={fx:.1f}, fy={fy:.1f}")
    if not (0 < cx < info.width and 0 < cy < info.height):
        problems.append(f"principal point ({cx:.1f}, {cy:.1f}) outside {info.width}x{info.height}")
    fov = math.degrees(2 * math.atan(info.height / (2 * fy))) if fy > 0 else 0.0
    if not 20.0 <= fov <= 120.0:
        problems.append(f"vertical field of view {fov:.0f} deg")
    if (image.width, image.height) != (info.width, info.height):
        problems.append(f"image {image.width}x{image.height} vs camera_info {info.width}x{info.height}")
    known = ("rgb8", "bgr8") if kind == "color" else ("32FC1", "16UC1")
    if image.encoding not in known:
        problems.append(f"encoding {image.encoding} (expected {' or '.join(known)})")
    return Check(name, not problems, "; ".join(problems) if problems else
                 f"{info.width}x{info.height} {image.encoding}, fx {fx:.1f}, vertical fov {fov:.0f} deg")
