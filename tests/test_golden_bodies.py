"""Golden test of the rigid bodies: a specimen with a rigid spherical inclusion, pinned byte for
byte before the body kernels changed (issue 17: their force and torque reduced across ranks).

A 12-voxel CPU box with a centred rigid sphere of radius 3 voxels, pulled to its end: the body's
force, torque and motion (kernels.bodies) and the stress its particles take from the matrix
(extrapolate_rigid_stress: the matrix's law at its strain where it meets the body) feed every column of response.csv and energy.csv and every array of
the VTU frames. The rules of tests/test_golden.py apply: bit for bit under the Warp version and
CPU architecture that wrote the files, float32 round-off under another.

Regenerate (only after a change meant to alter the rigid bodies' physics, stated in the commit):
``python tests/test_golden_bodies.py --write``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import meshio
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from test_golden import _assert_round_off, _digest, _identity  # noqa: E402

GOLDEN = Path(__file__).parent / "golden" / "specimen_rigid"
ARGS = ["scenario", "specimen", "--generate", "inclusion", "--inclusion-kind", "rigid", "--inclusion-density", "2650",
        "--edge-voxels", "12", "--frames", "2", "--device", "cpu", "--quiet"]
CSV_FILES = ("response.csv", "energy.csv")


def _run(out: Path) -> dict[str, dict[str, np.ndarray]]:
    from warpsph.cli import main

    assert main([*ARGS, "--out", str(out)]) == 0
    return {path.name: {"points": np.asarray(mesh.points), **{k: np.asarray(v) for k, v in mesh.point_data.items()}}
            for path in sorted(out.glob("specimen_*.vtu")) for mesh in [meshio.read(path)]}


def write_golden() -> None:
    import shutil
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        frames = _run(out)
        GOLDEN.mkdir(parents=True, exist_ok=True)
        for name in CSV_FILES:
            shutil.copy(out / name, GOLDEN / name)
        last = sorted(frames)[-1]
        np.savez_compressed(GOLDEN / "last_frame.npz", **frames[last])
        digests = {frame: {k: _digest(v) for k, v in arrays.items()} for frame, arrays in frames.items()}
        (GOLDEN / "frames.json").write_text(json.dumps({**_identity(), "last_frame": last, "digests": digests},
                                                       indent=1) + "\n")


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    out = tmp_path_factory.mktemp("golden_bodies") / "run"
    return out, _run(out)


def test_rigid_inclusion_specimen_matches_the_golden_run(fresh):
    out, frames = fresh
    meta = json.loads((GOLDEN / "frames.json").read_text())
    same_build = _identity() == {"warp_version": meta["warp_version"], "machine": meta["machine"]}
    rotation = np.genfromtxt(GOLDEN / "response.csv", delimiter=",", names=True)["max_body_rotation"]
    assert rotation.max() > 0  # the pinned run does move its body
    assert sorted(frames) == sorted(meta["digests"])
    for name in CSV_FILES:
        if same_build:
            assert (out / name).read_bytes() == (GOLDEN / name).read_bytes(), name
        else:
            new = np.genfromtxt(out / name, delimiter=",", skip_header=1)
            _assert_round_off(new, np.genfromtxt(GOLDEN / name, delimiter=",", skip_header=1), name, axis=0)
    if same_build:
        for frame, arrays in frames.items():
            changed = [k for k, digest in meta["digests"][frame].items() if _digest(arrays[k]) != digest]
            assert not changed, f"{frame}: arrays changed bit-wise: {changed}"
    else:
        with np.load(GOLDEN / "last_frame.npz") as old:
            for key in old.files:
                _assert_round_off(frames[meta["last_frame"]][key].astype(np.float64), old[key].astype(np.float64),
                                  key)


if __name__ == "__main__":
    if sys.argv[1:] == ["--write"]:
        write_golden()
        print(f"golden files written to {GOLDEN}")
    else:
        print(__doc__)
