"""Write docs/examples/rock16.npy, the README's example voxel image: 16^3 voxels (z, y, x) of the
labels of docs/examples/cox_phases.toml (0 pore, 1 clay, 2 quartz, 3 calcite), a few spherical
grains and pores placed from a fixed seed, so that the file is the same on every machine.

    python tools/example_image.py
"""
from pathlib import Path

import numpy as np

EDGE = 16
GRAINS = ((2, 3.5), (2, 3.0), (3, 2.5), (3, 2.0))  # (label, radius in voxels)
PORES = (1.5, 1.5)


def example_image(seed: int = 7) -> np.ndarray:
    rng = np.random.default_rng(seed)
    centres = np.stack(np.meshgrid(*[np.arange(EDGE) + 0.5] * 3, indexing="ij"), axis=-1)
    labels = np.ones((EDGE,) * 3, np.uint8)
    for label, radius in GRAINS + tuple((0, r) for r in PORES):
        # clear of the box's faces by a voxel, where the grips are added
        centre = rng.uniform(radius + 1.0, EDGE - radius - 1.0, 3)
        labels[np.linalg.norm(centres - centre, axis=-1) < radius] = label
    return labels


if __name__ == "__main__":
    path = Path(__file__).resolve().parents[1] / "docs" / "examples" / "rock16.npy"
    np.save(path, example_image())
    print(path)
