"""The numbers the docs restate from code and config are the code's: every "`name` (value ...)" in docs/ that
names a node parameter gives its declared default, and a list of other restated constants (QP weights and
limits, run timing, the sheet, the table's grid, rates) is read from the code (the generated pages aside)."""
from __future__ import annotations

import importlib
import re
from pathlib import Path

from bow_cloth_bringup.cotransport import TORN_STRETCH
from bow_cloth_bringup.graph import TF_RATE
from bow_cloth_bringup.pacing import PACED_RTF
from bow_cloth_bringup.run_config import RunConfig
from bow_cloth_control.wholebody_qp import SIGHT_BAND, QpLimits, QpWeights
from bow_cloth_control.wholebody_qp_node import SCHEMA as QP
from bow_cloth_planner.table import ALPHA_GRID_DEG, W_GRID
from bow_sim_bridge.cloth import ClothSpec, SheetSettings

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
        ("performance.md", "asks for a real-time factor of ", PACED_RTF),
    ]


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
        if said is None or said != float(value):
            wrong.append(f"{page}: after {before!r} the docs say {said}, the code {value}")
        checked += 1
    assert not wrong, "\n".join(wrong)
    assert checked >= 25
