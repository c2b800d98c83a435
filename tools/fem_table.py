"""The markdown table of tools/fem_compare.py's result files: warpsph's E_app against the
finite-element estimate of the same voxels, for each case, on the readings the files hold, with
the error's observed order where a case was run at two resolutions (name20 and name40, or
box16 and box32: the same geometry at half the voxel size).

    python tools/fem_table.py docs/results/fem_reference/interface_20.json docs/results/fem_reference/interface_40.json
"""
import json
import math
import sys

LABELS = {"box": "box", "pore": "centred pore, R = edge/4", "quartz": "elastic quartz sphere, R = edge/4",
          "rigid": "rigid sphere, R = edge/4"}
PAIRS = {"box16": "box32", "pore20": "pore40", "quartz20": "quartz40", "rigid20": "rigid40"}


def label(name: str) -> str:
    if name.startswith("grains"):
        seed = name[len("grains") + 2:].rstrip("e").lstrip("s")
        return f"grains, seed {seed}, {'elastic' if name.endswith('e') else 'rigid'}"
    return LABELS[name.rstrip("0123456789")]


def main(paths) -> int:
    cases = {}
    for path in paths:
        cases.update(json.load(open(path))["cases"])
    pairs = dict(PAIRS)
    pairs.update({n: n.replace("20", "40", 1) for n in cases if n.startswith("grains20")})
    print("| case | voxels | SPH | FEM cut (splits) | SPH / FEM | error order |")
    print("| --- | --- | --- | --- | --- | --- |")
    for coarse, fine in pairs.items():
        if coarse not in cases:
            continue
        errors = []
        for name in (coarse, fine):
            if name not in cases:
                continue
            case = cases[name]
            cut = case["fem"]["cut"]
            errors.append(abs(case["sph_over_fem"]["cut"] - 1.0))
            order = ""
            if len(errors) == 2 and errors[1] > 0 and errors[0] > 0:
                order = f"{math.log(errors[0] / errors[1]) / math.log(2.0):.1f}"
            voxels = name[len(name.rstrip("0123456789")):] if not name.startswith("grains") else name[6:8]
            splits = "+".join(str(s) for s in cut["splits"])
            print(f"| {label(name)} | {voxels}^3 | {case['sph']['youngs_over_matrix']:.4f} | {cut['estimate']:.4f} "
                  f"({splits}) | {case['sph_over_fem']['cut']:.3f} | {order} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
