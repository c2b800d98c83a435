"""A bar decomposed over 2 and 4 real MPI ranks (mpich, localhost, shared memory only) against
the same bar in one domain (warpsph.parallel.distributed, warpsph.parallel.halo; docs/theory_parallel.md, 'Checking a decomposed run
against one domain').

The ranks hold their particles in ascending global order and cut the body again, and refill
their tables, at the steps one domain refills its table, so each neighbourhood is summed in one
domain's order: the profile and the centre history agree to the digits the CSV files keep (9
significant), not merely to float32 round-off.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mpi4py")
from warpsph.core.neighbours import TABLE_SKIN  # noqa: E402
MPIEXEC = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or shutil.which("mpiexec")
pytestmark = pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec (pip install mpich)")
SCRIPT = Path(__file__).with_name("mpi_bar.py")
AGREEMENT = 1e-6
"""Largest difference per column over its largest magnitude: float32 rounding. The ranks' tables
list some neighbours in another order than one domain's, so those sums differ by a few float32
ulps, which the bar's softening carries through the run (measured 9.2e-8 at 4e8833f and 1.2e-7
with the corotational law, in the centre's strain)."""


def mpirun(ranks: int, out: Path, halo: float, bar: list[str], fail_at: int | None = None, migrate: bool = True,
           timeout: int = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "UCX_TLS": "self,sm", "PYTHONUNBUFFERED": "1",
           "WARPSPH_MPI_FAIL_AT": "" if fail_at is None else str(fail_at), "WARPSPH_MPI_MIGRATE": str(int(migrate))}
    command = [MPIEXEC, "-hosts", "localhost", "-n", str(ranks), sys.executable, "-m", "mpi4py", str(SCRIPT),
               str(out), repr(halo), *bar]
    return subprocess.run(["timeout", "-k", "10", str(timeout), *command], capture_output=True, text=True, env=env,
                          cwd=SCRIPT.parents[1])


def single_domain(bar: list[str]):
    """(profile, centre history) of the bar in one process (which also fills Warp's kernel cache
    before the ranks start)."""
    from warpsph.io import flags
    from warpsph.core import scenario as scenarios
    from warpsph.parallel.decomposition import decompose
    from warpsph.parallel.driver import simulate
    from warpsph.core.recorders import GroupHistory
    from warpsph.scenarios.bar import state_profile

    scenario = scenarios.get("bar")
    run = simulate(scenario, flags.parse(scenario.Parameters, bar), "cpu")
    decompose(run.problem.positions, 2, 8e-3)  # and the ghost kernel's
    profile = np.array(state_profile(run.problem.context, run.sim.state, run.sim.fields)).T
    return profile, run.recorder(GroupHistory).rows(run.sim.step).astype(np.float64)


@pytest.fixture(scope="module")
def one_domain():
    sys.path.insert(0, str(SCRIPT.parent))
    from mpi_bar import BAR

    return single_domain(BAR)


def worst(new: np.ndarray, old: np.ndarray) -> np.ndarray:
    return np.abs(new - old).max(axis=0) / np.maximum(np.abs(old).max(axis=0), 1e-300)


def compare(out: Path, reference) -> list[dict]:
    """Assert that a decomposed run's files agree with one domain's; the ranks' halo records."""
    profile = np.loadtxt(out / "profile.csv", delimiter=",", skiprows=1)
    centre = np.loadtxt(out / "centre.csv", delimiter=",", skiprows=1)[:, 1:]
    assert profile.shape == reference[0].shape and centre.shape == reference[1].shape
    assert worst(profile, reference[0]).max() < AGREEMENT
    assert worst(centre, reference[1]).max() < AGREEMENT
    halo = json.loads((out / "halo.json").read_text())
    assert sum(rank["owned"] for rank in halo) == reference[0].shape[0] * 9  # stations x 3 x 3
    assert all(rank["ghosts"] > 0 and rank["rounds"] == halo[0]["rounds"] for rank in halo)
    return halo


@pytest.mark.parametrize("ranks", [2, 4])
def test_decomposed_bar_gives_the_single_domain_result(tmp_path, one_domain, ranks):
    """The whole run to failure with ghosts one support plus the table's skin deep, the cut made
    again wherever one domain refills its table (the particles migrate). A ghost's own sums
    miss neighbours, so every field the passes read of a ghost must come from its owner
    (warpsph.parallel.halo.ROUNDS) or from the migration's gather."""
    from mpi_bar import BAR

    support = 2.5e-3
    done = mpirun(ranks, tmp_path, support * (1.0 + TABLE_SKIN), BAR)
    assert done.returncode == 0, done.stderr[-2000:]
    halo = compare(tmp_path, one_domain)
    assert one_domain[0][:, 1].max() == 1.0  # the comparison covers a bar that failed at its centre
    assert all(rank["migrations"] > 10 for rank in halo)  # the ends outrun the skin every few dozen steps


def test_first_cut_kept_with_a_halo_that_covers_the_displacements(tmp_path, one_domain):
    """Without migration the ghosts must reach the support beyond the largest displacement; then
    the ghosts next to a rank's own see all of their neighbours."""
    from mpi_bar import BAR, WIDE_HALO

    done = mpirun(2, tmp_path, WIDE_HALO, BAR, migrate=False)
    assert done.returncode == 0, done.stderr[-2000:]
    assert all(rank["migrations"] == 0 for rank in compare(tmp_path, one_domain))


def test_a_failing_rank_ends_the_whole_job_within_seconds(tmp_path, one_domain):
    started = time.monotonic()
    from mpi_bar import BAR

    done = mpirun(4, tmp_path, 2.5e-3 * (1.0 + TABLE_SKIN), BAR, fail_at=20, timeout=120)
    elapsed = time.monotonic() - started
    assert done.returncode not in (0, 124), done.stderr[-2000:]  # failed, and not by the outer timeout
    assert "fails at step 20" in done.stderr
    assert elapsed < 60  # start-up of 4 ranks on 2 cores and 20 steps; a hang would wait for the timeout
    assert not (tmp_path / "profile.csv").exists()


def mpiexec_warpsph(ranks: int, *args: str, timeout: int = 300, **variables: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "UCX_TLS": "self,sm", "PYTHONUNBUFFERED": "1", **variables}
    command = [MPIEXEC, "-hosts", "localhost", "-n", str(ranks), sys.executable, "-m", "mpi4py", "-m", "warpsph",
               *args]
    return subprocess.run(["timeout", "-k", "10", str(timeout), *command], capture_output=True, text=True, env=env)


SPECIMEN = ["scenario", "specimen", "--generate", "inclusion", "--edge-voxels", "12", "--inclusion-kind", "elastic",
            "--inclusion-youngs-modulus", "94.5e9", "--inclusion-poisson-ratio", "0.074", "--inclusion-density",
            "2650", "--device", "cpu", "--frames", "2", "--quiet"]


RIGID_SPECIMEN = ["scenario", "specimen", "--generate", "inclusion", "--edge-voxels", "12", "--inclusion-kind", "rigid",
                  "--inclusion-density", "2650", "--device", "cpu", "--frames", "2", "--quiet"]
"""The specimen's sphere a rigid body, which the cut of 2 ranks splits."""


@pytest.mark.parametrize("case", ["bar", "tlsph", "smoothed", "symmetric", "specimen", "rigid", "relaxed"])
def test_mpiexec_warpsph_scenario_writes_what_one_domain_writes(tmp_path, case):
    """`mpiexec -n 2 python -m mpi4py -m warpsph scenario ...`: rank 0 records the gathered body
    with the scenario's own recorders, so every CSV file is byte for byte one domain's, the VTU
    frames array for array, and run.json names the ranks. Between the specimen recorders' samples
    rank 0 gathers only the rows they read (the grips, the damage), and still writes the same.
    With a rigid sphere, whose force and torque the ranks add in rank order (float64), the
    float32 motion came out the same too. A total-Lagrangian bar keeps its first cut (its
    neighbours are the reference's). Eq. (8b)'s smoothing has a round of its own, the symmetric
    momentum form reads sigma_j, which the damage round then sends. A relaxed specimen stops on
    every rank at the step its monitor, on rank 0, finds it at rest."""
    import meshio

    from warpsph.cli import main

    bar = ["scenario", "bar", "--particles", "101", "--layers", "3", "--velocity", "100", "--device", "cpu", "--frames",
           "4", "--quiet"]
    args = {"bar": bar, "tlsph": [*bar, "--formulation", "tlsph"], "smoothed": [*bar, "--smooth-stress"],
            "symmetric": [*bar, "--momentum-form", "symmetric"], "specimen": SPECIMEN, "rigid": RIGID_SPECIMEN,
            "relaxed": [*RIGID_SPECIMEN, "--relax", "--relax-tolerance", "0.01",
                        "--relax-force-tolerance", "0.5"]}[case]
    one, two = tmp_path / "one", tmp_path / "two"
    assert main([*args, "--out", str(one)]) == 0  # also fills the kernel cache for the ranks
    done = mpiexec_warpsph(2, *args, "--out", str(two))
    assert done.returncode == 0, done.stderr[-2000:]
    files = sorted(p.name for p in one.glob("*.csv"))
    assert files and files == sorted(p.name for p in two.glob("*.csv"))
    for name in files:
        assert (one / name).read_bytes() == (two / name).read_bytes(), name
    last = sorted(one.glob("*.vtu"))[-1].name
    first_mesh, second_mesh = meshio.read(one / last), meshio.read(two / last)
    for key, values in first_mesh.point_data.items():
        np.testing.assert_array_equal(values, second_mesh.point_data[key])
    record = json.loads((two / "run.json").read_text())
    assert record["ranks"] == 2 and record["status"] == "completed"
    if case in ("specimen", "rigid"):  # its recorders read the whole body only at their samples and frames
        gathers = record["rank0_gathers"]
        assert gathers["rows_read"] > 3 * gathers["whole_body"], gathers
    if case == "relaxed":  # rank 0's monitor stops every rank at the step where one domain stops
        derived = record["derived"]
        assert record["relaxation"]["converged_at_step"] == derived["steps"] < derived["steps_planned"]


def test_an_unstable_decomposed_run_fails_as_one_domain_fails(tmp_path, capsys):
    """The difference momentum form goes unstable in this bar: on 2 ranks at the same step, the
    guard (over each rank's own particles) naming the same particle and speed, with one
    domain's files up to there."""
    from warpsph.cli import main

    args = ["scenario", "bar", "--particles", "101", "--layers", "3", "--velocity", "100", "--device", "cpu",
            "--frames", "4", "--quiet", "--momentum-form", "difference"]
    assert main([*args, "--out", str(tmp_path / "one")]) == 3
    one = [line for line in capsys.readouterr().err.splitlines() if "went unstable" in line]
    done = mpiexec_warpsph(2, *args, "--out", str(tmp_path / "two"))
    assert done.returncode != 0
    two = [line for line in done.stderr.splitlines() if "went unstable" in line]
    assert len(one) == len(two) == 1, done.stderr[-2000:]
    assert two[0].split("; frames")[0] == one[0].split("; frames")[0]  # all but the directory
    for name in ("centre.csv", "energy.csv"):
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "two" / name).read_bytes(), name


def test_bad_input_under_mpiexec_is_one_line_from_one_rank(tmp_path):
    out = tmp_path / "run"
    for bad, named in ((["--particles", "5"], "particles"), (["--velocity", "-1"], "velocity")):
        done = mpiexec_warpsph(2, "scenario", "bar", "--layers", "3", "--device", "cpu", *bad, "--out", str(out))
        assert done.returncode == 2
        lines = [line for line in done.stderr.splitlines() if line.startswith("warpsph: error:")]
        assert len(lines) == 1 and named in lines[0], done.stderr[-2000:]
        assert not out.exists()
    # the halo's transport: a name it does not know, and NCCL on the CPU device
    for transport, allowed in (("carrier-pigeon", "mpi or nccl"), ("nccl", "mpi on the cpu device")):
        done = mpiexec_warpsph(2, "scenario", "bar", "--layers", "3", "--device", "cpu", "--out", str(out),
                               WARPSPH_HALO_TRANSPORT=transport)
        lines = [line for line in done.stderr.splitlines() if line.startswith("warpsph: error:")]
        assert done.returncode == 2 and len(lines) == 1, done.stderr[-2000:]
        assert "WARPSPH_HALO_TRANSPORT" in lines[0] and allowed in lines[0], lines[0]
        assert not out.exists()


def free_bar_in_one_domain(rigid: bool):
    """(initial velocities, masses (n, 1), end state) of tests/mpi_free.py's bar in one domain."""
    sys.path.insert(0, str(SCRIPT.parent))
    from mpi_free import STEPS, free_bar

    from warpsph.core.model import Model
    from warpsph.io.params import plan_steps
    from warpsph.core.solver import Solver

    problem, v0 = free_bar(rigid=rigid)
    model = Model.from_problem(problem, "cpu")
    state, spare = model.state(), model.state()
    state.velocities.assign(v0.astype(np.float32))
    solver = Solver(model)
    solver.initialise(state)
    steps, dt = plan_steps(problem.end_time, problem.time_step_cfl)
    assert steps == STEPS
    for _ in range(steps):
        solver.step(state, spare, dt)
        state, spare = spare, state
    return v0, model.masses.numpy().astype(np.float64)[:, None], state


def free_bar_on_ranks(tmp_path: Path, ranks: int, rigid: bool):
    """tests/mpi_free.py's record of the bar on ``ranks`` mpich ranks."""
    from mpi_free import STEPS

    out = tmp_path / f"free{ranks}{'_rigid' if rigid else ''}.npz"
    command = [MPIEXEC, "-hosts", "localhost", "-n", str(ranks), sys.executable, "-m", "mpi4py",
               str(SCRIPT.with_name("mpi_free.py")), str(out), *(["rigid"] if rigid else [])]
    done = subprocess.run(["timeout", "-k", "10", "300", *command], capture_output=True, text=True,
                          env={**os.environ, "UCX_TLS": "self,sm"})
    assert done.returncode == 0, done.stderr[-2000:]
    result = np.load(out)
    assert bool(result["partitioned"]) and int(result["cuts"]) > 5 and int(result["steps"]) == STEPS
    return result


def test_free_bar_keeps_its_momentum_and_its_particles_across_new_cuts(tmp_path):
    """tests/test_conservation.py's free bar (stretched to damage, bent, drifting) on 2 and 4
    ranks: after every new cut the ranks' own particles are the body, once each; the end
    velocities are one domain's, so its momentum is conserved as one domain's is (the variational
    form: to round-off of the exchanged momentum)."""
    v0, masses, state = free_bar_in_one_domain(rigid=False)
    one = state.velocities.numpy()
    exchanged = float((masses[:, 0] * np.linalg.norm(one - v0, axis=1)).sum())
    for ranks in (2, 4):
        result = free_bar_on_ranks(tmp_path, ranks, rigid=False)
        np.testing.assert_array_equal(result["velocities"], one)  # the same sums in the same order
        drift = np.linalg.norm((masses * (result["velocities"].astype(np.float64) - v0)).sum(axis=0))
        assert drift < 1e-5 * exchanged  # as tests/test_conservation.py asks of one domain


def test_a_rigid_body_cut_by_the_ranks_moves_as_in_one_domain(tmp_path):
    """The free bar with a rigid grain beside its centre, whose end the cuts of 2 and 4 ranks run
    beside: each rank sums its own particles' pushes on the grain and the ranks' sums are added
    in rank order, so the grain turns and drifts as in one domain and the momentum is conserved
    as one domain conserves it, the grain's included."""
    v0, masses, state = free_bar_in_one_domain(rigid=True)
    one = state.velocities.numpy().astype(np.float64)
    spin = float(np.linalg.norm(state.body_angular_velocity.numpy()))
    assert spin > 10.0 and np.linalg.norm(state.body_velocity.numpy()) > 1.0  # the grain does move
    exchanged = float((masses[:, 0] * np.linalg.norm(one - v0, axis=1)).sum())
    for ranks in (2, 4):
        result = free_bar_on_ranks(tmp_path, ranks, rigid=True)
        assert int(result["body_owners"]) >= 2
        # the grain's force is summed in another order (per rank, then over ranks) in float64, its
        # motion rounded to float32: the 1e-4 of the largest value (measured: identical)
        assert worst(result["velocities"].astype(np.float64), one).max() < 1e-4
        assert abs(np.linalg.norm(result["body_angular_velocity"]) - spin) < 1e-4 * spin
        drift = np.linalg.norm((masses * (result["velocities"].astype(np.float64) - v0)).sum(axis=0))
        assert drift < 1e-5 * exchanged  # as tests/test_conservation.py asks of one domain


def kill_at_first_checkpoint(args: list[str], every: int, out: Path) -> None:
    """`mpiexec -n 2 warpsph ARGS --checkpoint-every EVERY`, killed (SIGKILL, every rank) once its
    first checkpoint stands."""
    import signal

    env = {**os.environ, "UCX_TLS": "self,sm"}
    command = [MPIEXEC, "-hosts", "localhost", "-n", "2", sys.executable, "-m", "mpi4py", "-m", "warpsph", *args,
               "--checkpoint-every", str(every), "--out", str(out)]
    job = subprocess.Popen(command, env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not (out / "checkpoint.npz").exists() and job.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    os.killpg(job.pid, signal.SIGKILL)
    job.wait()
    assert json.loads((out / "run.json").read_text())["status"] == "running"  # killed, not finished


def test_killed_run_with_a_rigid_body_resumes_to_the_uninterrupted_result(tmp_path):
    """The checkpoint holds the bodies' motion, which every rank takes back."""
    from warpsph.cli import main

    assert main([*RIGID_SPECIMEN, "--out", str(tmp_path / "one")]) == 0
    killed = tmp_path / "killed"
    kill_at_first_checkpoint(RIGID_SPECIMEN, 300, killed)
    done = mpiexec_warpsph(2, "resume", str(killed), "--quiet")
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads((killed / "run.json").read_text())["resumed_from_step"] == 300
    for name in ("response.csv", "energy.csv"):
        assert (killed / name).read_bytes() == (tmp_path / "one" / name).read_bytes(), name


def test_killed_decomposed_run_resumes_to_the_uninterrupted_result(tmp_path):
    """The 151 bar on 2 ranks with --checkpoint-every 100, killed (SIGKILL) once a checkpoint
    stands, resumed under mpiexec on 2 ranks: the checkpoint is the whole body's with the table's
    fill positions, so the resumed run cuts where the killed one had cut, refills the same rows and
    writes every CSV byte for byte as one domain does; and from a copy on 4 ranks, since any cut
    sums in one domain's order."""
    from warpsph.cli import main

    bar = ["scenario", "bar", "--particles", "151", "--velocity", "100", "--device", "cpu", "--frames", "4",
           "--quiet"]
    assert main([*bar, "--out", str(tmp_path / "one")]) == 0
    killed = tmp_path / "killed"
    kill_at_first_checkpoint(bar, 100, killed)
    again = tmp_path / "again"
    shutil.copytree(killed, again)
    for directory, ranks in ((killed, 2), (again, 4)):
        done = mpiexec_warpsph(ranks, "resume", str(directory), "--quiet")
        assert done.returncode == 0, done.stderr[-2000:]
        record = json.loads((directory / "run.json").read_text())
        assert record["status"] == "completed" and record["resumed_from_step"] >= 100 and record["ranks"] == ranks
        for name in ("profile.csv", "centre.csv", "energy.csv", "profile_at_0.28.csv"):
            assert (directory / name).read_bytes() == (tmp_path / "one" / name).read_bytes(), (ranks, name)
