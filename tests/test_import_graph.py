"""The packages' import graph, read from their source: dependencies run one way and no module cycle exists.

Perception, the simulator and the planner build on control; the planner also uses the sheet model of the
simulator; bringup (the whole system) may use everything and nothing uses it. Every import counts, also one
made inside a function, and such an import must say why it is not at the top (a comment on its line).
"""
import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("bow_cloth_control", "bow_cloth_perception", "bow_cloth_planner", "bow_sim_bridge", "bow_robot_bridge",
            "bow_cloth_bringup")
ALLOWED = {  # package -> the packages it may import
    "bow_cloth_control": set(),
    "bow_cloth_perception": {"bow_cloth_control"},
    "bow_sim_bridge": {"bow_cloth_control"},
    "bow_robot_bridge": {"bow_cloth_control"},  # the real robot's side needs nothing of the simulator's
    "bow_cloth_planner": {"bow_cloth_control", "bow_sim_bridge"},
    "bow_cloth_bringup": set(PACKAGES) - {"bow_cloth_bringup"},
}
SHEET_MODEL = {"bow_sim_bridge.cloth", "bow_sim_bridge.sheet_solver"}  # what the planner may take from the simulator


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def _imports(path: Path, modules: dict) -> list[tuple[str, int, bool, str]]:
    """(imported module of ours, line, inside a function, the line's text) for every import in the file."""
    source = path.read_text()
    lines = source.splitlines()
    tree = ast.parse(source)
    inner = {id(n) for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
             for n in ast.walk(f) if isinstance(n, (ast.Import, ast.ImportFrom))}
    here = _module_name(path)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: resolve against this module's package
                pkg = here.split(".")[: -node.level] if not path.name == "__init__.py" else here.split(".")
                base = ".".join(pkg + ([base] if base else []))
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
        else:
            continue
        for t in targets:
            if t.split(".")[0] in PACKAGES:
                found.append((t, node.lineno, id(node) in inner, lines[node.lineno - 1]))
    return found


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {m: {t for t, *_ in _imports(p, modules) if t in modules and t != m} for m, p in modules.items()}


def test_the_graph_sees_the_packages():
    graph = _graph()
    assert {m.split(".")[0] for m in graph} == set(PACKAGES)
    assert "bow_cloth_control.ros_io" in graph["bow_cloth_planner.lookup_node"]  # a known edge is read


def test_dependencies_between_packages_run_one_way():
    wrong = []
    for module, targets in _graph().items():
        pkg = module.split(".")[0]
        for t in targets:
            tpkg = t.split(".")[0]
            if tpkg == pkg:
                continue
            if tpkg not in ALLOWED[pkg]:
                wrong.append(f"{module} -> {t}")
            elif pkg == "bow_cloth_planner" and tpkg == "bow_sim_bridge" and t not in SHEET_MODEL:
                wrong.append(f"{module} -> {t} (the planner takes only the sheet model from the simulator)")
    assert not wrong, "imports against the package order:\n" + "\n".join(sorted(wrong))


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_module_cycle():
    cycles = _cycles(_graph())
    assert not cycles, f"import cycles: {cycles}"


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


@pytest.mark.parametrize("package", PACKAGES)
def test_imports_inside_functions_say_why(package):
    silent = []
    for path in sorted((ROOT / package).rglob("*.py")):
        lines = path.read_text().splitlines()
        for f in ast.walk(ast.parse(path.read_text())):
            if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef)):
                silent += [f"{path.relative_to(ROOT)}:{n.lineno}: {lines[n.lineno - 1].strip()}" for n in ast.walk(f)
                           if isinstance(n, (ast.Import, ast.ImportFrom)) and "#" not in lines[n.lineno - 1]]
    assert not silent, "imports inside functions without a reason on their line:\n" + "\n".join(silent)


@pytest.mark.parametrize("package", PACKAGES)
def test_package_xml_declares_what_the_package_imports(package):
    xml = (ROOT / "ament" / "share" / package / "package.xml").read_text()
    declared = {p for p in PACKAGES if f"<exec_depend>{p}</exec_depend>" in xml}
    used = {t.split(".")[0] for m, targets in _graph().items() if m.split(".")[0] == package for t in targets}
    used.discard(package)
    assert declared == used


def _node_modules() -> list[str]:
    """The modules of the nodes' executables (``bow-*`` in pyproject.toml, not the tools)."""
    text = (ROOT / "pyproject.toml").read_text().split("[project.scripts]")[1].split("\n[")[0]
    found = [line.split('"')[1].split(":")[0] for line in text.splitlines() if line.startswith("bow-")]
    return [m for m in found if m.split(".")[-1] not in ("cli", "build_lookup")]


def test_no_node_imports_an_optimiser():
    # every node process imports its module at start, and scipy.optimize was 0.4-0.85 s of it, for the tools alone
    code = ("import importlib, sys\nfor m in sys.argv[1:]:\n    importlib.import_module(m)\n"
            "print(sorted(k for k in sys.modules if k.startswith('scipy.optimize')))")
    modules = _node_modules()
    assert len(modules) >= 9 and "bow_cloth_planner.lookup_node" in modules, modules
    out = subprocess.run([sys.executable, "-c", code, *modules], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]", out.stdout
