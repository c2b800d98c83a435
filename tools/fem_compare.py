"""warpsph's apparent Young's modulus of voxel specimens against a finite-element reference on
exactly the same voxels (tests/fem_reference.py, scikit-fem): each case is run by warpsph on the
CPU with an elastic matrix (no damage), its voxels are read back from the run's first VTU frame
and run.json, and the FEM solves them in each reading of the grip material, at each split of a
voxel into s^3 elements and extrapolated.

    python tools/fem_compare.py box16 rigid20 [--splits 2 4] [--readings kept attached cut]
                                [--work DIR] [--reuse] [--json FILE] [--device cuda] [--sph-only]
                                [--fem-from FILE ...]

(``--sph-only`` runs warpsph alone, on ``--device``: the 40^3 cases on a GPU, their FEM later here
with ``--reuse``. ``--fem-from`` takes each case's FEM from earlier result files instead of
solving it again: for a change of warpsph that leaves the voxels as they were, which the case's
solid and rigid voxel counts stand for, checked where the file records them.)

Cases (CASES): box16 (a 16^3 box), pore20 (a centred pore of R = 5 voxels in 20^3), quartz20 (an
elastic quartz sphere of R = 5, warpsph's QUARTZ_ELASTIC), rigid20 (a rigid sphere of R = 5),
grains20 (20^3 voxels of 2 um, 17 rigid quartz and calcite grains and pores; the phase file's clay
elastic). The matrix: E = 5 GPa, nu = 0.3.

SPH E_app: the slope of axial_stress against applied_strain after the ramp (response.csv). FEM
estimate: the midpoint of the first- and second-order Richardson extrapolations from the two
finest splits, with half their difference as its uncertainty (the voxels' corners make the
order lie between). Everything over the matrix's E. A 20^3 case at s = 4 takes about 30 s and
4 GB per reading on 2 cores.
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
from fem_reference import READINGS, apparent_modulus, read_warpsph_output  # noqa: E402

MATRIX_YOUNGS = 5.0e9
# warpsph's elastic quartz, QUARTZ_ELASTIC: E [Pa] and nu [-] of Carmichael's (1989) K = 37, G = 44 GPa
QUARTZ = ["--inclusion-youngs-modulus", "94.5e9", "--inclusion-poisson-ratio", "0.074", "--inclusion-density", "2650"]
MATRIX_FLAGS = ["--matrix-youngs-modulus", repr(MATRIX_YOUNGS), "--matrix-poisson-ratio", "0.3",
                "--matrix-damage-model", "none"]
SPHERE = ["--edge-voxels", "20", "--radius-voxels", "5"]
CASES = {
    "box16": ["--generate", "box", "--edge-voxels", "16"] + MATRIX_FLAGS,
    "pore20": ["--generate", "cavity"] + SPHERE + MATRIX_FLAGS,
    "quartz20": ["--generate", "inclusion"] + SPHERE + MATRIX_FLAGS + QUARTZ,
    "rigid20": ["--generate", "inclusion", "--inclusion-kind", "rigid", "--inclusion-density", "2650"]
    + SPHERE + MATRIX_FLAGS,
    # radii of 4-10 um and seed 1 give 17 bodies; the matrix comes from the phase file, not flags
    "grains20": ["--generate", "grains", "--edge-voxels", "20", "--voxel-size", "2e-6", "--grain-radius-min",
                 "4e-6", "--grain-radius-max", "1e-5", "--seed", "1"],
}
SPHERE40 = ["--edge-voxels", "40", "--radius-voxels", "10"]
# the same physical grains at 2 and 1 um voxels: the gap of the coarser voxels (sqrt(3) of them) in both
GRAINS = ["--generate", "grains", "--grain-radius-min", "4e-6", "--grain-radius-max", "1e-5",
          "--grain-gap", "3.4641016e-6"]
CASES.update({
    "box32": ["--generate", "box", "--edge-voxels", "32"] + MATRIX_FLAGS,
    "pore40": ["--generate", "cavity"] + SPHERE40 + MATRIX_FLAGS,
    "quartz40": ["--generate", "inclusion"] + SPHERE40 + MATRIX_FLAGS + QUARTZ,
    "rigid40": ["--generate", "inclusion", "--inclusion-kind", "rigid", "--inclusion-density", "2650"]
    + SPHERE40 + MATRIX_FLAGS,
    **{f"grains{n}s{seed}{kind}": GRAINS + ["--edge-voxels", str(n), "--voxel-size", f"{40 / n:g}e-6", "--seed",
                                           str(seed)]
       for n in (20, 40) for seed in (1, 2) for kind in ("", "e")},
})
ELASTIC_GRAINS = """
[materials.quartz]
youngs-modulus = 94.5e9
poisson-ratio = 0.074
density = 2650

[materials.calcite]
youngs-modulus = 84.3e9
poisson-ratio = 0.317
density = 2710
"""
ELASTIC_PHASES = f"""# warpsph's COx-like phases (docs/examples/cox_phases.toml) with the clay elastic (no damage law)
[phases]
1 = "clay"
2 = "quartz"
3 = "calcite"

[materials.clay]
youngs-modulus = {MATRIX_YOUNGS!r}
poisson-ratio = 0.3
density = 2350

[materials.quartz]
kind = "rigid"
density = 2650

[materials.calcite]
kind = "rigid"
density = 2710
"""


def run_sph(name: str, work: Path, reuse: bool, device: str = "cpu") -> Path:
    """The case's warpsph run directory, run now on ``device`` unless ``reuse`` finds it completed
    (cases named grains...e: the grains elastic, warpsph's elastic quartz and calcite)."""
    out = work / name
    record = out / "run.json"
    if reuse and record.exists() and json.loads(record.read_text()).get("status") == "completed":
        return out
    flags = list(CASES[name])
    if name.startswith("grains"):
        phases = (work / ("elastic_grains" if name.endswith("e") else "elastic_phases")).with_suffix(".toml")
        if name.endswith("e"):
            rigid = ELASTIC_PHASES.split("[materials.quartz]")[0]
            phases.write_text(rigid + ELASTIC_GRAINS)
        else:
            phases.write_text(ELASTIC_PHASES)
        flags += ["--phases", str(phases.resolve())]
    command = [sys.executable, "-m", "warpsph", "scenario", "specimen", *flags, "--device", device, "--quiet",
               "--frames", "1", "--out", str(out), "--overwrite"]
    run = subprocess.run(command, capture_output=True, text=True)
    if run.returncode != 0:
        raise SystemExit(f"{name}: warpsph failed:\n{run.stderr}")
    return out


def sph_modulus(out: Path) -> dict:
    """The slope of axial stress [Pa] against applied strain [-] after the ramp (response.csv)."""
    ramp = json.loads((out / "run.json").read_text())["derived"]["ramp_time"]
    table = np.genfromtxt(out / "response.csv", delimiter=",", names=True)
    after = table[table["t"] > ramp]
    slope = np.polyfit(after["applied_strain"], after["axial_stress"], 1)[0]
    return {"youngs_over_matrix": float(slope / MATRIX_YOUNGS), "rows_fitted": int(after.size)}


def voxel_counts(out: Path) -> dict:
    """The solid and rigid voxels between the grip planes (what the cut reading solves) and the
    bodies of a run's voxel model: what a change of the voxels would change, recorded beside the
    SPH result so that a later ``--fem-from`` can check it."""
    model, axis = read_warpsph_output(out)
    low, high = model.grip_planes(axis)
    inside = [slice(None)] * 3
    inside[axis] = slice(int(np.floor(low)), int(np.ceil(high)) + 1)
    body = model.body[tuple(inside)]
    rigid = body >= 0
    return {"solid_between_planes": int(np.count_nonzero((model.youngs[tuple(inside)] > 0) | rigid)),
            "rigid": int(np.count_nonzero(rigid)), "bodies": int(model.body.max()) + 1}


def same_voxels(earlier: dict, now: dict) -> bool:
    """Whether two voxel_counts agree on every count both record (files before the mirror grips
    counted the whole model, grip layers included, as "solid")."""
    return all(earlier[key] == now[key] for key in earlier.keys() & now.keys())


def fem_modulus(out: Path, reading: str, splits) -> dict:
    model, axis = read_warpsph_output(out)
    start = time.perf_counter()
    result = apparent_modulus(model, axis, None, reading, splits)
    values = [v / MATRIX_YOUNGS for v in result["values"]]
    if len(values) > 1:
        first, second = result["order_1"] / MATRIX_YOUNGS, result["order_2"] / MATRIX_YOUNGS
        estimate, uncertainty = 0.5 * (first + second), 0.5 * abs(first - second)
    else:  # one split: no extrapolation, and no error estimate
        first = second = uncertainty = None
        estimate = values[0]
    return {"splits": result["splits"], "values_over_matrix": values, "order_1": first, "order_2": second,
            "observed_order": result["observed_order"], "estimate": estimate, "uncertainty": uncertainty,
            "unknowns": [r["unknowns"] for r in result["solves"]],
            "iterations": [r["iterations"] for r in result["solves"]],
            "force_balance": [r["force_balance"] for r in result["solves"]],
            "seconds": time.perf_counter() - start}


def table(results: dict, readings) -> str:
    head = ["case", "SPH"] + [f"FEM {r} (s=...; est)" for r in readings] + [f"SPH/{r}" for r in readings]
    lines = [" | ".join(head)]
    for name, case in results.items():
        fem = case["fem"]
        cells = [name, f"{case['sph']['youngs_over_matrix']:.4f}"]
        cells += [" ".join(f"{v:.4f}" for v in fem[r]["values_over_matrix"])
                  + f"; {fem[r]['estimate']:.4f}+-{fem[r]['uncertainty'] or float('nan'):.4f}" for r in readings]
        cells += [f"{case['sph_over_fem'][r]:.4f}" for r in readings]
        lines.append(" | ".join(cells))
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("cases", nargs="+", choices=sorted(CASES))
    parser.add_argument("--splits", type=int, nargs="+", default=[2, 4], help="elements per voxel edge (even)")
    parser.add_argument("--readings", nargs="+", default=list(READINGS), choices=READINGS)
    parser.add_argument("--work", type=Path, default=Path("fem_compare_runs"), help="the warpsph runs go here")
    parser.add_argument("--reuse", action="store_true", help="keep a completed run of a case instead of rerunning")
    parser.add_argument("--json", type=Path, default=Path("fem_compare.json"), help="results file")
    parser.add_argument("--device", default="cpu", help="warpsph's device")
    parser.add_argument("--sph-only", action="store_true", help="run warpsph alone; keep the first frame only")
    parser.add_argument("--fem-from", type=Path, nargs="+", default=[],
                        help="result files whose FEM of the same voxels is taken instead of a new solve")
    args = parser.parse_args(argv)
    args.work.mkdir(parents=True, exist_ok=True)
    if args.sph_only:
        for name in args.cases:
            start = time.perf_counter()
            out = run_sph(name, args.work, args.reuse, args.device)
            for frame in sorted(out.glob("specimen_*.vtu"))[1:]:
                frame.unlink()
            print(f"{name}: SPH {sph_modulus(out)['youngs_over_matrix']:.4f} ({time.perf_counter() - start:.0f} s)",
                  flush=True)
        return 0
    earlier = {}
    for path in args.fem_from:
        earlier.update(json.loads(path.read_text())["cases"])
    results = {}
    for name in args.cases:
        out = run_sph(name, args.work, args.reuse, args.device)
        sph = sph_modulus(out)
        if name in earlier:
            fem = {reading: earlier[name]["fem"][reading] for reading in args.readings}
            sph["voxels"] = voxel_counts(out)
            if not same_voxels(earlier[name]["sph"].get("voxels", {}), sph["voxels"]):
                raise SystemExit(f"{name}: other voxels than the FEM of {earlier[name]['run']}")
        else:
            fem = {reading: fem_modulus(out, reading, args.splits) for reading in args.readings}
            sph["voxels"] = voxel_counts(out)
        commit = json.loads((out / "run.json").read_text()).get("source_commit")
        results[name] = {"flags": CASES[name], "run": str(out), "source_commit": commit, "sph": sph, "fem": fem,
                         "sph_over_fem": {r: sph["youngs_over_matrix"] / fem[r]["estimate"] for r in fem}}
        print(f"{name}: SPH {sph['youngs_over_matrix']:.4f}, FEM "
              + ", ".join(f"{r} {fem[r]['estimate']:.4f}" for r in fem), flush=True)
    args.json.write_text(json.dumps({"matrix_youngs_modulus": MATRIX_YOUNGS, "splits": args.splits,
                                     "cases": results}, indent=2) + "\n")
    print(table(results, args.readings))
    return 0


if __name__ == "__main__":
    sys.exit(main())
