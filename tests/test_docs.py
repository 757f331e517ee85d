"""The docs state parameter defaults the way the code declares them: every "`name` (value ...)" in docs/ that
names a node parameter gives that parameter's declared default (the generated pages aside)."""
from __future__ import annotations

import importlib
import re
from pathlib import Path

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
