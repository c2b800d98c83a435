"""The package's tree and its layers' import graph, as tests/test_layout.py reads them: every
module under its layer with its line count, then which layer imports which (with the number of
module-to-module imports behind each arrow).

    python tools/layers.py
"""
import ast
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ["warpsph.kernels", "warpsph.io", "warpsph.core", "warpsph.parallel", "warpsph.scenarios",
          "warpsph.studies", "warpsph.calibration", "warpsph.cli"]
FOLDERS = {"warpsph.kernels": ROOT / "kernels", "warpsph.scenarios": ROOT / "scenarios",
           **{name: ROOT / "warpsph" / name.split(".")[1] for name in LAYERS
              if name not in ("warpsph.kernels", "warpsph.scenarios")}}


def layer_modules(layer: str) -> list[Path]:
    folder = FOLDERS[layer]
    return sorted(folder.glob("*.py")) if folder.is_dir() else [folder.with_suffix(".py")]


def imported(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
    return {name for name in names if name.startswith("warpsph.")}


def owner(name: str) -> str | None:
    found = [layer for layer in LAYERS if name == layer or name.startswith(layer + ".")]
    return max(found, key=len) if found else None


def main() -> None:
    arrows = Counter()
    for layer in LAYERS:
        paths = layer_modules(layer)
        print(f"{layer}/  ({len(paths)} modules)")
        for path in paths:
            print(f"    {path.name:28s} {len(path.read_text(encoding='utf-8').splitlines()):5d} lines")
            for target in {owner(n) for n in imported(path)} - {None, layer}:
                arrows[(layer, target)] += 1
    print("\nimports between layers (importer -> imported: modules importing it):")
    for (source, target), count in sorted(arrows.items(), key=lambda item: (LAYERS.index(item[0][0]),
                                                                           LAYERS.index(item[0][1]))):
        print(f"    {source:20s} -> {target:20s} {count}")


if __name__ == "__main__":
    main()
