"""Golden test: a short default-physics bar, pinned byte for byte before any kernel changes.

A 101 x 3 x 3 CPU bar with every default (model 1, strain non-locality, support h, viscosity,
hourglass control, XSPH) runs through the real CLI. Its CSV files and the arrays of every VTU
frame must equal the committed ones in ``tests/golden/bar101x3/`` bit for bit, and every value of
the committed run.json must be unchanged, apart from what describes the machine or the moment
(wall times, commit, CPU, Warp version). New keys in run.json are allowed; changed ones are not;
a key that moved is looked up where MOVED_KEYS says it went.

Bit-identity holds only for the Warp version (and the CPU architecture) that wrote the golden
files: another Warp compiles the kernels anew and may round differently. Under another version
the arrays are compared to float32 round-off instead; the golden files record the version
they came from.

Regenerate (only after a change that is meant to alter the default physics, stated in the
commit): ``python tests/test_golden.py --write``.
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys
from pathlib import Path

import numpy as np
import pytest

GOLDEN = Path(__file__).parent / "golden" / "bar101x3"
ARGS = ["scenario", "bar", "--particles", "101", "--layers", "3", "--frames", "4", "--device", "cpu", "--quiet"]
CSV_FILES = ("profile.csv", "centre.csv", "energy.csv")
# what describes the machine or the moment, not the physics
RUN_JSON_VOLATILE = {"source_commit", "loop_wall_time_s", "total_wall_time_s", "particle_steps_per_s", "host_cpu",
                     "host_cores", "warp_version"}
# run.json keys that moved in a refactor, old -> new: the value must be the same under the new key
MOVED_KEYS = {
    # issue 12: the damage law belongs to the material (the material table), not to the numerics
    "parameters.numerics.damage_model": "parameters.material.damage_model",
}
# Another Warp version recompiles the kernels: a few float32 ulps over ~380 steps of a damaging bar
ROUND_OFF_RTOL = 1e-4


def _assert_round_off(new: np.ndarray, old: np.ndarray, name: str, axis=None) -> None:
    """Every entry within ROUND_OFF_RTOL of its column's (axis=0) or the array's largest magnitude."""
    assert new.shape == old.shape, name
    scale = np.abs(old).max(axis=axis, keepdims=axis is not None)
    worst = float(np.max(np.abs(new - old) - ROUND_OFF_RTOL * scale))
    assert worst <= 0.0, f"{name}: beyond round-off by {worst:.3g}"


def _run(out: Path) -> None:
    from warpsph.cli import main

    assert main([*ARGS, "--out", str(out)]) == 0


def _frame_arrays(out: Path) -> dict[str, dict[str, np.ndarray]]:
    import meshio

    frames = {}
    for path in sorted(out.glob("bar_*.vtu")):
        mesh = meshio.read(path)
        frames[path.name] = {"points": np.asarray(mesh.points), **{k: np.asarray(v) for k, v in mesh.point_data.items()}}
    return frames


def _digest(array: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(array).tobytes()).hexdigest()


def _identity() -> dict:
    import warp as wp

    return {"warp_version": wp.config.version, "machine": platform.machine()}


def write_golden() -> None:
    import shutil
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        _run(out)
        GOLDEN.mkdir(parents=True, exist_ok=True)
        for name in (*CSV_FILES, "run.json"):
            shutil.copy(out / name, GOLDEN / name)
        frames = _frame_arrays(out)
        digests = {frame: {k: _digest(v) for k, v in arrays.items()} for frame, arrays in frames.items()}
        last = sorted(frames)[-1]
        np.savez_compressed(GOLDEN / "last_frame.npz", **frames[last])
        (GOLDEN / "frames.json").write_text(json.dumps({**_identity(), "last_frame": last, "digests": digests},
                                                       indent=1) + "\n")


@pytest.fixture(scope="module")
def fresh_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("golden") / "run"
    _run(out)
    return out


@pytest.fixture(scope="module")
def golden_meta():
    return json.loads((GOLDEN / "frames.json").read_text())


def _same_build(meta: dict) -> bool:
    ident = _identity()
    return ident["warp_version"] == meta["warp_version"] and ident["machine"] == meta["machine"]


def test_csv_files_match_the_golden_run(fresh_run, golden_meta):
    for name in CSV_FILES:
        if _same_build(golden_meta):
            assert (fresh_run / name).read_bytes() == (GOLDEN / name).read_bytes(), name
        else:
            new = np.genfromtxt(fresh_run / name, delimiter=",", skip_header=1)
            old = np.genfromtxt(GOLDEN / name, delimiter=",", skip_header=1)
            _assert_round_off(new, old, name, axis=0)


def test_vtu_arrays_match_the_golden_run(fresh_run, golden_meta):
    frames = _frame_arrays(fresh_run)
    assert sorted(frames) == sorted(golden_meta["digests"])
    if _same_build(golden_meta):
        for frame, arrays in frames.items():
            expected = golden_meta["digests"][frame]
            assert set(arrays) >= set(expected), frame  # new arrays may be added, none removed
            changed = [k for k in expected if _digest(arrays[k]) != expected[k]]
            assert not changed, f"{frame}: arrays changed bit-wise: {changed}"
    else:
        with np.load(GOLDEN / "last_frame.npz") as old:
            new = frames[golden_meta["last_frame"]]
            for key in old.files:
                _assert_round_off(new[key].astype(np.float64), old[key].astype(np.float64), key)


def _flatten(record, prefix=""):
    if isinstance(record, dict):
        out = {}
        for k, v in record.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: record}


def test_run_json_values_are_unchanged(fresh_run, golden_meta):
    old = _flatten(json.loads((GOLDEN / "run.json").read_text()))
    new = _flatten(json.loads((fresh_run / "run.json").read_text()))
    for key, value in old.items():
        if key.split(".")[0] in RUN_JSON_VOLATILE:
            continue
        key_now = MOVED_KEYS.get(key, key)
        assert key_now in new, f"run.json lost {key}"
        if _same_build(golden_meta) or not isinstance(value, float):
            assert new[key_now] == value, key
        else:
            assert new[key_now] == pytest.approx(value, rel=ROUND_OFF_RTOL, abs=1e-12), key


if __name__ == "__main__":
    if sys.argv[1:] == ["--write"]:
        write_golden()
        print(f"golden files written to {GOLDEN}")
    else:
        print(__doc__)
