"""The package's shape: the import graph of ``usv_mj`` has no cycle, follows the layers of the
data flow, never reaches the CLI from library code, and modules and functions stay small.

Every import counts, including those inside functions (they hide cycles, they do not break them).
"""
import ast
from pathlib import Path

import pytest

import usv_mj

ROOT = Path(usv_mj.__file__).resolve().parent

# The layers, bottom to top (README "Architecture"): a module imports its own layer or lower ones.
LAYERS = [
    ("foundation", ("specs", "registry")),
    ("physics", ("hydrodynamics", "otter_model", "fossen6", "actuation", "environment", "sensors")),
    ("vessels", ("vessels", "hull_check", "vessel_mjcf")),
    ("guidance and laws", ("guidance", "los", "formation", "observers", "controllers", "reference_table")),
    ("scenario", ("scenario", "scenario_checks")),
    ("engine", ("numba_start", "layout_cache", "clock", "mujoco_messages", "scene", "hull_actuators", "coupling", "coupling6", "fastloop", "fastloop_kernels", "fastloop_guidance", "fastloop_plant",
                "fastloop_plan", "fastloop_records", "fastloop_cache", "fastloop_borrow", "fastloop_contacts", "fastloop_plant6", "fastloop_plan6", "plant", "monitors", "compose", "sim")),
    ("outputs", ("recording", "rendering", "metrics", "formation_metrics", "analysis", "figures", "plotting")),
    ("experiments", ("run", "compare", "sweep", "sweep_report", "reproduction", "trials", "trials_report", "heading_step",
                     "trials_stability", "trials_forces")),
    ("suite", ("suite",)),
    ("cli", ("cli",)),
]
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60


def _modules() -> dict[str, Path]:
    out = {}
    for path in ROOT.rglob("*.py"):
        name = ".".join(("usv_mj", *path.relative_to(ROOT).with_suffix("").parts))
        out[name.removesuffix(".__init__")] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """usv_mj modules that ``name`` imports (anywhere in the file), resolved to known modules."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([base] if base else []))
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        for target in targets:
            while target and target not in MODULES:
                target = target.rsplit(".", 1)[0] if "." in target else ""
            if target and target != name:
                found.add(target)
    return found


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _layer(module: str) -> int:
    top = module.split(".")[1] if module != "usv_mj" else ""
    for i, (_, names) in enumerate(LAYERS):
        if top in names:
            return i
    raise AssertionError(f"{module}: in no layer of tests/test_architecture.py (add it to LAYERS and the README)")


def _related(a: str, b: str) -> bool:
    """A package and its own submodule (``__init__`` re-exports) are one unit."""
    return a.startswith(b + ".") or b.startswith(a + ".")


def _cycle_from(start: str) -> list[str] | None:
    stack, seen = [(start, [start])], set()
    while stack:
        node, path = stack.pop()
        for nxt in GRAPH[node]:
            if _related(node, nxt):
                continue
            if nxt == start:
                return path + [start]
            if nxt not in seen:
                seen.add(nxt)
                stack.append((nxt, path + [nxt]))
    return None


def test_the_graph_is_real():
    assert len(MODULES) > 30
    assert "usv_mj.compose" in GRAPH["usv_mj.sim"] and "usv_mj.scenario" in GRAPH["usv_mj.compose"]


def test_no_import_cycle():
    cycles = [c for c in (_cycle_from(m) for m in sorted(GRAPH) if m != "usv_mj") if c]
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles[:5])


def test_library_never_imports_the_cli():
    offenders = sorted(m for m, deps in GRAPH.items() if not m.startswith("usv_mj.cli")
                       and any(d.startswith("usv_mj.cli") for d in deps))
    assert not offenders, f"library modules importing the CLI: {offenders}"


def test_imports_follow_the_layers():
    wrong = [f"{m} ({LAYERS[_layer(m)][0]}) imports {d} ({LAYERS[_layer(d)][0]})"
             for m, deps in GRAPH.items() if m != "usv_mj" for d in deps
             if d != "usv_mj" and _layer(d) > _layer(m)]
    assert not wrong, "imports against the data flow:\n" + "\n".join(sorted(wrong))


@pytest.mark.parametrize("module", sorted(MODULES))
def test_module_and_function_sizes(module):
    source = MODULES[module].read_text()
    assert source.count("\n") <= MAX_MODULE_LINES, f"{module}: {source.count(chr(10))} lines"
    long = [f"{node.name} ({node.end_lineno - node.lineno + 1} lines)" for node in ast.walk(ast.parse(source))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES]
    assert not long, f"{module}: functions over {MAX_FUNCTION_LINES} lines: {long}"
