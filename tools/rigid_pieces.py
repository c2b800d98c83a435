"""warpsph's apparent modulus of hand-made rigid pieces in a clay box against the finite-element
solution of the same voxels (tests/fem_reference.py, the cut reading, split 2 and 4 and
extrapolated): where along a rigid face the load transfer falls short.

    python tools/rigid_pieces.py box cube6 slabs1 plate rod [--edge 16] [--json FILE] [--work DIR]

Cases (a 16^3 image by default, loaded along x; clay 5 GPa, nu 0.3, elastic; rigid quartz):
box (no piece), cube6 (a centred rigid 6^3 cube), slabs1 / slabs2 (two full-section rigid slabs
of 2 voxels normal to the load, 1 or 2 clay voxels between them), pairx1 (two 4^3 cubes facing
along the load, 1 clay voxel apart), plate (a rigid plate along the load, 2 voxels thick, full
depth, 3 voxels clear of either end), rod (a 4 x 4 rigid rod along the load, as clear). Each
runs relaxed on the CPU (about 2 minutes with its FEM on 2 cores).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from fem_reference import apparent_modulus, read_warpsph_output  # noqa: E402

# the clay, quartz and calcite of tools/fem_compare.py's grain cases (the clay elastic, the grains rigid)
from fem_compare import ELASTIC_PHASES as PHASES, MATRIX_YOUNGS  # noqa: E402


def image(name: str, n: int) -> np.ndarray:
    """The case's labels (z, y, x): 1 clay, 2 rigid."""
    labels = np.ones((n, n, n), np.uint8)
    c = n // 2
    if name == "cube6":
        labels[c - 3:c + 3, c - 3:c + 3, c - 3:c + 3] = 2
    elif name in ("slabs1", "slabs2"):
        gap = int(name[-1])
        low = c - gap // 2 - gap % 2
        labels[:, :, low - 2:low] = 2
        labels[:, :, c + gap // 2:c + gap // 2 + 2] = 2
    elif name == "pairx1":
        labels[c - 2:c + 2, c - 2:c + 2, c - 5:c - 1] = 2
        labels[c - 2:c + 2, c - 2:c + 2, c:c + 4] = 2
    elif name == "plate":
        labels[:, c - 1:c + 1, 3:n - 3] = 2
    elif name == "rod":
        labels[c - 2:c + 2, c - 2:c + 2, 3:n - 3] = 2
    elif name != "box":
        raise SystemExit(f"unknown case {name!r}")
    return labels


def run_case(name: str, n: int, work: Path) -> dict:
    out = work / name
    np.save(work / f"{name}.npy", image(name, n))
    command = [sys.executable, "-m", "warpsph", "scenario", "specimen", "--image", str(work / f"{name}.npy"),
               "--voxel-size", "1e-6", "--phases", str((work / "phases").with_suffix(".toml")), "--relax",
               "--device", "cpu", "--quiet", "--frames", "1", "--out", str(out), "--overwrite"]
    start = time.perf_counter()
    run = subprocess.run(command, capture_output=True, text=True)
    if run.returncode != 0:
        raise SystemExit(f"{name}: warpsph failed:\n{run.stderr}")
    record = json.loads((out / "run.json").read_text())
    table = np.genfromtxt(out / "response.csv", delimiter=",", names=True)
    after = table[table["t"] > record["derived"]["ramp_time"]]
    sph = float(np.polyfit(after["applied_strain"], after["axial_stress"], 1)[0] / MATRIX_YOUNGS)
    model, axis = read_warpsph_output(out)
    fem = apparent_modulus(model, axis, None, "cut", (2, 4))
    estimate = 0.5 * (fem["order_1"] + fem["order_2"]) / MATRIX_YOUNGS
    return {"sph": sph, "fem_cut": estimate, "fem_values": [v / MATRIX_YOUNGS for v in fem["values"]],
            "sph_over_fem": sph / estimate, "source_commit": record.get("source_commit"),
            "seconds": time.perf_counter() - start}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("cases", nargs="+")
    parser.add_argument("--edge", type=int, default=16, help="image edge in voxels")
    parser.add_argument("--work", type=Path, default=Path("rigid_pieces_runs"))
    parser.add_argument("--json", type=Path, default=Path("rigid_pieces.json"))
    args = parser.parse_args(argv)
    args.work.mkdir(parents=True, exist_ok=True)
    (args.work / "phases").with_suffix(".toml").write_text(PHASES)
    results = {}
    for name in args.cases:
        results[name] = run_case(name, args.edge, args.work)
        print(f"{name}: SPH {results[name]['sph']:.4f} FEM {results[name]['fem_cut']:.4f} "
              f"ratio {results[name]['sph_over_fem']:.4f}", flush=True)
        args.json.write_text(json.dumps({"edge_voxels": args.edge, "cases": results}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
