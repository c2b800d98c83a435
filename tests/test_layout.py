"""The package's shape: an import graph without a circle, the CLI imported by nothing, kernels
that are device code only, and a run driver of short functions.

The graph is read from the source (every ``import`` statement, also those inside functions,
which Python only runs later but which still tie two modules together), not from what one
process happens to import.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {"warpsph": ROOT / "warpsph", "warpsph.kernels": ROOT / "kernels", "warpsph.scenarios": ROOT / "scenarios"}
DRIVER_MODULES = ("warpsph/driver.py", "warpsph/runner.py", "warpsph/recorders.py", "warpsph/scenario.py")
MAX_FUNCTION_LINES = 60


def modules() -> dict[str, Path]:
    out = {}
    for package, folder in PACKAGES.items():
        for path in folder.glob("*.py"):
            out[package if path.stem == "__init__" else f"{package}.{path.stem}"] = path
    return out


def imports_of(path: Path, known: dict[str, Path], package: str) -> set[str]:
    """The package modules a source file imports (relative imports resolved)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else []))
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        for name in names:
            while name and name not in known:
                name = name.rpartition(".")[0]
            if name:
                found.add(name)
    return found


def graph() -> dict[str, set[str]]:
    known = modules()
    return {name: imports_of(path, known, name if path.stem == "__init__" else name.rpartition(".")[0]) - {name}
            for name, path in known.items()}


def test_the_import_graph_has_no_circle():
    edges = graph()
    # the package roots import nothing of their own beyond their mapping helper
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(edges[node]):
            if state.get(nxt) == "open":
                raise AssertionError("import circle: " + " -> ".join(stack[stack.index(nxt):] + [nxt]))
            if nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = "done"

    for node in sorted(edges):
        if node not in state:
            visit(node)
    assert len(edges) > 30  # the walk saw the package, not an empty folder


def test_no_module_imports_the_cli():
    importers = sorted(name for name, targets in graph().items() if "warpsph.cli" in targets)
    assert importers == ["warpsph.__main__"]


def test_kernels_are_device_code_that_imports_only_warp_and_kernels():
    for path in (ROOT / "kernels").glob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                assert all(a.name == "warp" for a in node.names), (path.name, [a.name for a in node.names])
            elif isinstance(node, ast.ImportFrom):
                # typing.Any is how Warp spells a generic kernel's argument type
                allowed = node.module.startswith("warpsph.kernels") or (
                    node.module == "typing" and [a.name for a in node.names] == ["Any"])
                assert allowed, (path.name, node.module)


def test_the_run_driver_has_no_function_over_60_lines():
    long = []
    for relative in DRIVER_MODULES:
        for node in ast.walk(ast.parse((ROOT / relative).read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long.append(f"{relative}:{node.lineno} {node.name} ({lines} lines)")
    assert not long, long


def test_every_scenario_module_declares_the_protocol():
    from warpsph.scenario import available

    found = available()
    assert {"bar", "specimen"} <= set(found)
    for name, scenario in found.items():
        for attribute in ("summary", "Parameters", "build", "recorders", "describe", "notes", "outputs", "done"):
            assert hasattr(scenario, attribute), (name, attribute)
        scenario.Parameters().validate()  # the defaults are valid parameters
