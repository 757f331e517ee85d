"""The numbers the docs restate from code and config are the code's: every "`name` (value ...)" in docs/ that
names a node parameter gives its declared default, and a list of other restated constants (QP weights and
limits, run timing, the sheet, the table's grid, rates) is read from the code (the generated pages aside)."""
from __future__ import annotations

import importlib
import math
import re
from pathlib import Path

from urdf_parser_py.urdf import URDF

from bow_cloth_bringup.cotransport import TORN_STRETCH
from bow_cloth_bringup.graph import TF_RATE
from bow_cloth_bringup.run_config import RunConfig
from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.resources import urdf_path
from bow_cloth_control.wholebody_qp import SIGHT_BAND, QpLimits, QpWeights
from bow_cloth_control.wholebody_qp_node import SCHEMA as QP
from bow_cloth_perception.hand_extraction_node import SCHEMA as HAND_EXTRACTION
from bow_cloth_perception.hands import MAX_AREA_RATIO, MAX_CANDIDATES, DetectorParams
from bow_cloth_planner.optimal_pose import PlannerSettings
from bow_cloth_planner.table import ALPHA_GRID_DEG, W_GRID
from bow_sim_bridge.cloth import ClothMesh, ClothSpec, SheetSettings
from bow_sim_bridge.person import PATHS, Hands
from bow_sim_bridge.sheet_solver import build_links

DOCS = Path(__file__).resolve().parents[1] / "docs"
GENERATED = {"results.md", "reliability.md"}
NODES = ("bow_sim_bridge.fake_bow_node", "bow_cloth_control.task_controller_node",
         "bow_cloth_control.wholebody_qp_node", "bow_cloth_perception.hand_extraction_node",
         "bow_cloth_planner.lookup_node")
# the docs' convention for a default: the parameter in backticks, its value first in the parentheses after it
DEFAULT = re.compile(r"`(\w+)` \((-?\d+(?:\.\d+)?(?:e-?\d+)?)")


def _numeric_defaults() -> dict[str, set[float]]:
    out: dict[str, set[float]] = {}
    for module in NODES:
        for p in importlib.import_module(module).SCHEMA:
            if isinstance(p.default, (int, float)) and not isinstance(p.default, bool):
                out.setdefault(p.name, set()).add(float(p.default))
    return out


def test_every_default_the_docs_state_is_the_declared_one():
    defaults = _numeric_defaults()
    seen, wrong = 0, []
    for page in sorted(DOCS.glob("*.md")):
        if page.name in GENERATED:
            continue
        for n, line in enumerate(page.read_text().splitlines(), 1):
            for name, value in DEFAULT.findall(line):
                if name in defaults:
                    seen += 1
                    if float(value) not in defaults[name]:
                        wrong.append(f"{page.name}:{n}: `{name}` ({value}) but the default is {sorted(defaults[name])}")
    assert not wrong, "\n".join(wrong)
    assert seen >= 15, f"only {seen} stated defaults found: the pattern no longer matches the docs' convention"


def _claims() -> list[tuple[str, str, float]]:
    """(page, the text just before a number, the value the code holds) for the numbers the docs restate from
    code and config other than parameter defaults."""
    qp = {p.name: p.default for p in QP}
    w, limits, run, sheet, spec = QpWeights(), QpLimits(None, None, None), RunConfig(), SheetSettings(), ClothSpec()
    return [
        ("control.md", "λ1 = ", qp["weight_internal"]), ("control.md", "λ2 = ", qp["weight_base"]),
        ("control.md", "λ3 = ", qp["weight_arm_effort"]), ("control.md", "ε = ", w.damping),
        ("control.md", "(γ = ", qp["barrier_gain"]), ("control.md", "/s, m = ", qp["joint_margin"]),
        ("control.md", "base |v| ≤ ", qp["base_max_linear_velocity"]),
        ("control.md", "m/s, |ω| ≤ ", qp["base_max_angular_velocity"]),
        ("control.md", "(x_torso ≥ ", qp["torso_clearance"]), ("control.md", "(z_torso ≥ ", limits.chair_clearance),
        ("control.md", "grippers ≥ ", qp["gripper_clearance"]),
        ("control.md", "demand capped at ", limits.max_recovery),
        ("control.md", "`sight_clearance` = ", qp["sight_clearance"]),
        ("control.md", "`sight_timeout` = ", qp["sight_timeout"]), ("control.md", "Within ", SIGHT_BAND),
        ("running.md", "the sheet settles for ", run.start_delay),
        ("running.md", "the person walks the path, then ", run.tail),
        ("running.md", "has held still for ", run.max_hold),
        ("sheet_and_person.md", "counts the sheet as pulled apart only past ", TORN_STRETCH),
        ("sheet_and_person.md", "| size, nodes, mass | ", spec.width),
        ("sheet_and_person.md", "| kLST ", sheet.structural_stiffness),
        ("sheet_and_person.md", "| kDP ", sheet.damping),
        ("sheet_and_person.md", "a link past ", sheet.max_stretch_abort),
        ("sheet_and_person.md", "`grasp_radius` = ", spec.grasp_radius),
        ("planner.md", "0.550 m (", len(W_GRID)), ("planner.md", "−28°, …, 30° (", len(ALPHA_GRID_DEG)),
        ("planner.md", "(31) = ", len(W_GRID) * len(ALPHA_GRID_DEG)),
        ("interfaces.md", "the moving joints from `/joint_states`, at ", TF_RATE),
        ("performance.md", "The recorder now subscribes ", ros_io.RECORDER_DEPTH),
        *_perception_claims(), *_urdf_claims(), *_qos_claims(), *_planner_claims(), *_path_claims(),
        ("sheet_and_person.md", "two links apart. ", len(_authors_links().nodes) - int(_authors_links().bending.sum())),
        ("sheet_and_person.md", "two links apart. 2760 + ", int(_authors_links().bending.sum())),
        ("sheet_and_person.md", "hands ", Hands().forward),
    ]


def _path_claims() -> list[tuple[str, str, float]]:
    """The person's paths as the table in sheet_and_person.md gives them."""
    bt, fp, rp = (PATHS[n].segments for n in ("backwards_turn", "forward_park", "rotate_in_place"))
    deg = math.degrees
    return [("sheet_and_person.md", "| `backwards_turn` | back up ", -bt[0].forward),
            ("sheet_and_person.md", "| `backwards_turn` | back up 0.25 m/s to ", bt[0].end),
            ("sheet_and_person.md", "s; turn ", deg(bt[1].turn)),
            ("sheet_and_person.md", "°/s at ", -bt[1].forward), ("sheet_and_person.md", "(backing) to ", bt[1].end),
            ("sheet_and_person.md", "s; back up 0.25 m/s to ", bt[2].end),
            ("sheet_and_person.md", "s; stand to ", bt[3].end),
            ("sheet_and_person.md", "sideways to the right at ", -fp[0].lateral),
            ("sheet_and_person.md", "m/s turning ", deg(fp[0].turn)),
            ("sheet_and_person.md", "r = 1.02 m) to ", fp[0].end),
            ("sheet_and_person.md", "stand; forward ", fp[2].forward),
            ("sheet_and_person.md", "m/s from ", fp[2].start),
            ("sheet_and_person.md", "back to the left, ", fp[4].lateral),
            ("sheet_and_person.md", "m/s at −", -deg(fp[4].turn)),
            ("sheet_and_person.md", "turn on the spot at ", deg(rp[0].turn)),
            ("sheet_and_person.md", "°/s for ", rp[0].end)]


def _planner_claims() -> list[tuple[str, str, float]]:
    ps = PlannerSettings()
    return [("planner.md", "fake BOW's hand height (", ps.hand_height),
            ("planner.md", "carriers move there in ", ps.move_steps), ("planner.md", "the sheet settles for ",
                                                                       ps.settle_steps),
            ("planner.md", "V is the mean of three samples ", ps.sample_every),
            ("planner.md", "corners ≥ ", ps.min_corner_distance), ("planner.md", "the robot frame ≥ ", ps.min_distance),
            ("planner.md", "gripper separation ", ps.w_robot[0]), ("planner.md", "m and tilt ≤ ", ps.tilt_robot_deg),
            ("planner.md", "both grippers ", ps.gripper_height[0]),
            ("planner.md", "derivative-free: a simulated V is slightly noisy), ", ps.max_evaluations),
            ("planner.md", "first trust region of ", 100 * ps.rhobeg), ("planner.md", "cm down to ", 1e3 * ps.rhoend),
            ("planner.md", "per variable, step ", 100 * ps.polish_step),
            ("planner.md", "halved to ", 100 * ps.polish_min_step),
            ("planner.md", "halved to 1 cm, ", ps.polish_evaluations), ("planner.md", "uses a ", 100 * ps.warm_rhobeg),
            ("planner.md", "cm trust region, ", ps.warm_max_evaluations),
            ("planner.md", "evaluations and a ", 100 * ps.warm_polish_step)]


def _perception_claims() -> list[tuple[str, str, float]]:
    he = {p.name: p.default for p in HAND_EXTRACTION}
    return [("perception.md", "morphological opening (", DetectorParams().opening),
            ("perception.md", "(up to ", MAX_CANDIDATES), ("perception.md", "(> ", MAX_AREA_RATIO),
            ("perception.md", "fit RMS > ", 1e3 * DetectorParams().max_fit_rms),
            ("perception.md", "glove's radius (", he["glove_radius"]),
            ("perception.md", "(accel. noise ", he["accel_noise"]),
            ("perception.md", "measurement ", 1e3 * he["measurement_noise"]),
            ("perception.md", "outlier gate ", he["gate"])]


def _urdf_claims() -> list[tuple[str, str, float]]:
    """From config/bow.urdf's own text (urdf_parser_py)."""
    joints = {j.name: j for j in URDF.from_xml_file(str(urdf_path())).joints}
    z = {name: joints[name].origin.xyz for name in ("left_gripper_base", "left_endpoint", "chair_joint",
                                                      "torso_mount")}
    camera = joints["head_camera"].origin
    return [("robot_model.md", "velocities (", joints["left_s0"].limit.velocity),
            ("robot_model.md", "rad/s s0–e1, ", joints["left_w0"].limit.velocity),
            ("robot_model.md", "the tool point ", round(z["left_gripper_base"][2] + z["left_endpoint"][2], 6)),
            ("robot_model.md", "(0.025 to the gripper base + ", z["left_endpoint"][2]),
            ("robot_model.md", "flange along its z axis (", z["left_gripper_base"][2]),
            ("robot_model.md", "`head_pan` (±", joints["head_pan"].limit.upper),
            ("robot_model.md", "the head camera mount (", camera.xyz[0]), ("robot_model.md", "rpy ", camera.rpy[0]),
            ("robot_model.md", "mid-point; `chair` ", z["chair_joint"][2]),
            ("robot_model.md", "`chair` + (", z["torso_mount"][0]),
            ("robot_model.md", "`chair` + (0.055, 0, ", z["torso_mount"][2])]


def _qos_claims() -> list[tuple[str, str, float]]:
    depth = {name: ros_io.qos(t).depth for name, t in (("state", bow.JOINT_STATES), ("command", bow.CMD_VEL),
                                                         ("sensor", bow.COLOR_IMAGE), ("clock", bow.CLOCK))}
    return [("interfaces.md", f"| {name} | reliable, volatile, keep last ", d) for name, d in depth.items()] + [
        ("interfaces.md", "The robot (fake BOW) subscribes keep last ", ros_io.DRIVER_COMMAND_QOS.depth)]


def _authors_links():
    return build_links(ClothMesh.build(ClothSpec()), SheetSettings())


NUMBER = re.compile(r"−?-?\d+(?:\.\d+)?(?:e-?\d+)?")


def test_the_numbers_the_docs_restate_from_code_are_the_codes():
    wrong, checked = [], 0
    for page, before, value in _claims():
        if value is None:
            continue
        text = " ".join((DOCS / page).read_text().split())  # line breaks are spaces
        n = text.count(before)
        if n != 1:
            wrong.append(f"{page}: {before!r} found {n} times (a claim must name one place)")
            continue
        m = NUMBER.match(text, text.index(before) + len(before))
        said = None if m is None else float(m.group().replace("−", "-"))
        if said is None or not math.isclose(said, float(value), rel_tol=1e-9):
            wrong.append(f"{page}: after {before!r} the docs say {said}, the code {value}")
        checked += 1
    assert not wrong, "\n".join(wrong)
    assert checked >= 25
