"""The slab-mean axial stress of a specimen's last frame against the reaction F/A, slab by slab of
voxels between the innermost grip layers: equilibrium makes every slab's mean F/A at rest, so
the spread shows how far the particles' stresses represent the load near the grips.

    python tools/slab_stress.py RUN_DIR [RUN_DIR ...]

Each slab's mean is the sum of its particles' sigma_aa (a the load axis) times dx^2 over the full
cross-section (pores and voids count as zero stress), against the last row of response.csv."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import meshio
import numpy as np


def slab_means(run: Path) -> dict:
    record = json.loads((run / "run.json").read_text())
    derived = record["derived"]
    axis = "xyz".index(record["parameters"].get("axis", "x"))
    frames = sorted(run.glob("specimen_*.vtu"))
    mesh = meshio.read(frames[-1])
    x = mesh.point_data["reference_position"][:, axis]
    sigma = mesh.point_data["cauchy_stress"].reshape(-1, 3, 3)[:, axis, axis]
    driven = mesh.point_data["driven"] != 0
    dx = derived["spacing"]
    layer = np.rint((x - x.min()) / dx).astype(int)
    layers = layer.max() + 1
    area = (derived["edge"] ** 2) if "edge" in derived else None
    table = np.genfromtxt(run / "response.csv", delimiter=",", names=True)
    reaction = float(table["axial_stress"][-1])
    grip_layers = sorted(set(layer[driven]))
    low = max(k for k in grip_layers if k < layers / 2)
    high = min(k for k in grip_layers if k > layers / 2)
    means = []
    for k in range(low + 1, high):
        mine = layer == k
        means.append(float(sigma[mine].sum() * dx * dx / area) if area else float(sigma[mine].mean()))
    ratio = np.array(means) / reaction
    return {"run": str(run), "reaction_stress": reaction, "slabs": int(high - low - 1),
            "slab_over_reaction": ratio.round(4).tolist(), "min": float(ratio.min()), "max": float(ratio.max())}


def main(argv=None) -> int:
    for run in (argv if argv is not None else sys.argv[1:]):
        result = slab_means(Path(run))
        print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
