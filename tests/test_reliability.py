"""Checkpoints, resume after SIGKILL, SIGINT, and reproducible runs (all on the CPU device,
where Warp runs each kernel in one thread in a fixed order, so results are bit for bit)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from warpsph.cli import main

# 101 x 5 x 5 particles, 379 steps: a few seconds, long enough to be stopped part-way
BAR = ["scenario", "bar", "--particles", "101", "--frames", "10", "--device", "cpu", "--quiet"]
COMPARED = ["profile.csv", "profile_at_0.28.csv", "centre.csv", "energy.csv", "bar.pvd"] + [f"bar_{k:04d}.vtu" for k in range(11)]


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference") / "run"
    assert main(BAR + ["--out", str(out)]) == 0
    return out


def start(out: Path, *extra) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "warpsph", *BAR, "--out", str(out), *extra], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for(path: Path, process: subprocess.Popen, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not path.exists():
        assert process.poll() is None, f"the run ended before {path.name} appeared: {process.stderr.read()}"
        assert time.monotonic() < deadline, f"no {path.name} after {timeout} s"
        time.sleep(0.02)


def assert_same_files(a: Path, b: Path) -> None:
    for name in COMPARED:
        assert (a / name).read_bytes() == (b / name).read_bytes(), f"{name} differs"


def test_two_runs_give_identical_files(reference_run, tmp_path):
    assert main(BAR + ["--out", str(tmp_path / "again")]) == 0
    assert_same_files(reference_run, tmp_path / "again")
    first, second = (json.loads((d / "run.json").read_text()) for d in (reference_run, tmp_path / "again"))
    timing = {"loop_wall_time_s", "particle_steps_per_s", "total_wall_time_s"}
    assert {k: v for k, v in first.items() if k not in timing} == {k: v for k, v in second.items() if k not in timing}


def test_sigkill_then_resume_matches_an_uninterrupted_run(reference_run, tmp_path, capsys):
    out = tmp_path / "killed"
    process = start(out, "--checkpoint-every", "60")
    wait_for(out / "checkpoint.npz", process)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=60)
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "running"  # killed: nothing could record the end
    capsys.readouterr()
    assert main(["resume", str(out)]) == 0
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "completed" and record["resumed_from_step"] > 0
    assert_same_files(reference_run, out)  # bit for bit on the CPU
    # the summary counts the steps this resume ran, not the whole run's, against its own time
    first, last = record["resumed_from_step"], record["derived"]["steps"]
    done = [line for line in capsys.readouterr().err.splitlines() if line.startswith("done:")]
    assert done and done[0].startswith(f"done: {last - first} steps (steps {first} to {last}) of ")


def test_sigint_stops_at_a_step_boundary_with_a_checkpoint_and_valid_frames(reference_run, tmp_path):
    import pyvista as pv

    out = tmp_path / "interrupted"
    process = start(out)
    wait_for(out / "bar_0002.vtu", process)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130
    assert "interrupted at step" in err and "warpsph resume" in err and "Traceback" not in err
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "interrupted" and (out / "checkpoint.npz").is_file()
    reader = pv.PVDReader(str(out / "bar.pvd"))
    assert len(reader.time_values) == len(record["frames"]) >= 3
    for k in range(len(reader.time_values)):
        reader.set_active_time_point(k)
        assert reader.read()[0].n_points == 101 * 25
    assert main(["resume", str(out), "--quiet"]) == 0
    assert_same_files(reference_run, out)


def test_resume_refuses_a_completed_run_and_a_directory_without_a_checkpoint(reference_run, tmp_path, capsys):
    assert main(["resume", str(reference_run)]) == 2
    assert "completed run" in capsys.readouterr().err
    assert main(["resume", str(tmp_path)]) == 2
    assert "no readable run.json" in capsys.readouterr().err
