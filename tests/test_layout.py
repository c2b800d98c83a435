"""The package's shape: layers that import only the layers below them, an import graph without a
circle, the CLI imported by nothing, kernels that are device code only, a run driver of short
functions, every subpackage shipped, and no path in the code or docs that names nothing in the
tree.

The graph is read from the source (every ``import`` statement, also those inside functions,
which Python only runs later but which still tie two modules together), not from what one
process happens to import.
"""

from __future__ import annotations

import ast
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = {
    # rank: a module imports modules of its own rank or lower; two packages of one rank import
    # neither each other
    "warpsph.kernels": 0, "warpsph.io": 1, "warpsph.core": 2, "warpsph.parallel": 3, "warpsph.scenarios": 4,
    "warpsph.studies": 5, "warpsph.calibration": 5, "warpsph.cli": 6,
}
PACKAGES = {"warpsph": ROOT / "warpsph", "warpsph.kernels": ROOT / "kernels", "warpsph.scenarios": ROOT / "scenarios",
            **{name: ROOT / "warpsph" / name.split(".")[1] for name in LAYERS
               if name not in ("warpsph.kernels", "warpsph.scenarios")}}
DRIVER_MODULES = ("warpsph/parallel/driver.py", "warpsph/core/runner.py", "warpsph/core/recorders.py",
                  "warpsph/core/scenario.py")
MAX_FUNCTION_LINES = 60


def modules() -> dict[str, Path]:
    out = {}
    for package, folder in PACKAGES.items():
        for path in folder.glob("*.py"):
            out[package if path.stem == "__init__" else f"{package}.{path.stem}"] = path
    return out


def layer_of(module: str) -> str | None:
    """The layer package a module belongs to (the longest LAYERS name it starts with)."""
    owners = [name for name in LAYERS if module == name or module.startswith(name + ".")]
    return max(owners, key=len) if owners else None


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
    from warpsph.core.scenario import available

    found = available()
    assert {"bar", "specimen"} <= set(found)
    for name, scenario in found.items():
        for attribute in ("summary", "Parameters", "build", "recorders", "describe", "notes", "outputs", "done"):
            assert hasattr(scenario, attribute), (name, attribute)
        scenario.Parameters().validate()  # the defaults are valid parameters


def layer_violations(edges: dict[str, set[str]]) -> list[str]:
    """Imports of a higher layer, or of a sibling of the same rank. The scenario registry's import
    of the bare package warpsph.scenarios (a namespace whose __init__ imports nothing) is the
    plugin lookup by which the protocol finds its modules, not a dependency on them."""
    bad = []
    for module, targets in edges.items():
        own = layer_of(module)
        if own is None:
            continue
        for target in targets:
            other = layer_of(target)
            if other is None or other == own or target == "warpsph.scenarios":
                continue
            if LAYERS[other] > LAYERS[own] or (LAYERS[other] == LAYERS[own]):
                bad.append(f"{module} -> {target}")
    return sorted(bad)


def test_each_layer_imports_only_the_layers_below_it():
    edges = graph()
    assert {layer_of(name) for name in edges} >= set(LAYERS)  # every layer has modules
    assert not layer_violations(edges)
    # the rule bites: an upward import (the model reading the studies' analysis) is found
    assert layer_violations({"warpsph.core.model": {"warpsph.studies.study"}}) == \
        ["warpsph.core.model -> warpsph.studies.study"]


def test_pyproject_ships_every_subpackage():
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {name for name, path in modules().items() if path.name == "__init__.py"}
    assert listed == found


PATH_LIKE = re.compile(r"(?<![\w/.$-])((?:[\w-]+/)*[\w.-]+\.(?:md|py|sh|toml))\b")
OUTSIDE = re.compile(r"\bshared/[\w./-]+")
SCANNED = (".py", ".md", ".toml", ".sh")
SCANNED_ROOTS = ("warpsph/", "kernels/", "scenarios/", "tools/", "docs/", "README.md", "pyproject.toml")
"""Code, docs and help texts (the tests name the temporary files they make)."""
EXEMPT = ("docs/results/",  # result files record the paths of the machine that wrote them
          "docs/bad_inputs.md", "tools/bad_input_table.py")  # bad inputs name missing files on purpose
PLACEHOLDER = re.compile(r"(^|/)(FILE|NAME|TMP|DIR|OUT|PATH)(\.|/|$)")
"""FILE.toml, TMP/case.toml, scenarios/NAME.py: a name the reader chooses."""


def tracked_text_files() -> list[Path]:
    listed = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    return [ROOT / rel for rel in listed.split()
            if rel.endswith(SCANNED) and rel.startswith(SCANNED_ROOTS) and not rel.startswith(EXEMPT)]


def unresolved_paths(text: str, where: Path, names: set[str], tree: set[str]) -> list[str]:
    """Path-like references in ``text`` that resolve to nothing: not a file of the tree (from the
    root or from ``where``), nor, for a bare file name, the name of one."""
    bad = [m.group(0) for m in OUTSIDE.finditer(text)]
    for match in PATH_LIKE.finditer(text):
        ref = match.group(1).strip("./")
        if PLACEHOLDER.search(ref):
            continue
        if "/" not in ref:
            if ref not in names:
                bad.append(ref)
            continue
        relative = (where.parent / ref).resolve().relative_to(ROOT) if (where.parent / ref).resolve().is_relative_to(
            ROOT) else None
        if ref not in tree and (relative is None or str(relative) not in tree):
            bad.append(ref)
    return bad


def test_no_path_in_code_or_docs_names_nothing_in_the_tree():
    files = tracked_text_files()
    tree = {str(p.relative_to(ROOT)) for p in files} | {
        rel for rel in subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True).stdout.split()}
    names = {Path(rel).name for rel in tree}
    missing = {}
    for path in files:
        bad = unresolved_paths(path.read_text(encoding="utf-8"), path, names, tree)
        if bad:
            missing[str(path.relative_to(ROOT))] = sorted(set(bad))
    assert not missing, missing
    # the rule bites: a reference document that is not in the repository is found
    assert unresolved_paths("see SOLIDS.md 1.2", ROOT / "README.md", names, tree) == ["SOLIDS.md"]
    assert unresolved_paths("in ../shared/reference/", ROOT / "README.md", names, tree)
