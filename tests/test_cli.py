"""The command line, in process: one tiny bar run checked file by file, bad input, --version/list/--help."""

from __future__ import annotations

import importlib.metadata
import io
import json
import math
import re
import shutil
import xml.etree.ElementTree as ET
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv
import warp as wp

import warpsph
from warpsph.cli import main

# Validation accepts these (its floor is 11 particles, 2 layers, support > dx); they are the values the
# brief asks for: 21 x 2 x 2 = 84 particles, support/dx = 2.625, 79 steps, well under a second
# once the kernels are compiled.
PARTICLES, LAYERS, H, FRAMES = 21, 2, 0.025, 3
LENGTH = 0.2  # BarParameters default [m]
E0, RHO0 = 70.8e9, 1550.0  # Table 1

# The .pvd and the CSVs store values with "%.9g": relative rounding of at most 5e-9 per value.
NINE_DIGITS_RTOL = 6e-9

RUN_FILES = ["bar.pvd", "bar_0000.vtu", "bar_0001.vtu", "bar_0002.vtu", "bar_0003.vtu",
             "centre.csv", "energy.csv", "profile.csv", "run.json"]
SCALARS = ["damage", "strain_xx", "stress_xx", "density", "shepard_sum", "neighbour_count"]
VECTORS = ["displacement", "velocity"]
TENSORS = ["strain", "stress"]


def bar_argv(out, **overrides) -> list[str]:
    """argv of the tiny bar; overrides replace flags (underscores for dashes), None drops one."""
    flags = {"particles": str(PARTICLES), "layers": str(LAYERS), "h": str(H), "frames": str(FRAMES),
             "device": "cpu", "out": str(out)}
    flags.update(overrides)
    argv = ["scenario", "bar"]
    for name, value in flags.items():
        if value is not None:
            argv += [f"--{name.replace('_', '-')}", value]
    return argv + ["--quiet"]


@dataclass
class Run:
    out: Path
    code: int
    stdout: str
    stderr: str
    record: dict


def _run_quietly(argv) -> tuple[int, str, str]:
    stdout, stderr = io.StringIO(), io.StringIO()
    with redirect_stdout(stdout), redirect_stderr(stderr):
        code = main(argv)
    return code, stdout.getvalue(), stderr.getvalue()


@pytest.fixture(scope="module")
def bar_run(tmp_path_factory) -> Run:
    """ONE tiny bar for the whole module, into a directory that does not exist yet (nested)."""
    out = tmp_path_factory.mktemp("cli") / "runs" / "bar"
    code, stdout, stderr = _run_quietly(bar_argv(out))
    record = json.loads((out / "run.json").read_text()) if (out / "run.json").exists() else {}
    return Run(out, code, stdout, stderr, record)


# A second, elastic bar, long enough for the energy and wave checks: 41 x 3 x 3 = 369 particles,
# dx = 4.88 mm, support h = 12.5 mm = 2.56 dx (3 driven layers at each end), 154 steps, an energy
# sample every step; about half a second.
ELASTIC_PARTICLES, ELASTIC_LAYERS, ELASTIC_H = 41, 3, 0.0125


def _elastic_argv(out, *extra) -> list[str]:
    return ["scenario", "bar", "--particles", str(ELASTIC_PARTICLES), "--layers", str(ELASTIC_LAYERS),
            "--h", str(ELASTIC_H), "--damage-model", "none", "--frames", "1", "--device", "cpu",
            "--out", str(out), "--quiet", *extra]


@pytest.fixture(scope="module")
def elastic_run(tmp_path_factory) -> Run:
    """The elastic bar with the default stabilisation (viscosity, hourglass control, XSPH)."""
    out = tmp_path_factory.mktemp("cli_elastic") / "bar"
    code, stdout, stderr = _run_quietly(_elastic_argv(out))
    assert code == 0, stderr
    return Run(out, code, stdout, stderr, json.loads((out / "run.json").read_text()))


@pytest.fixture(scope="module")
def conservative_run(tmp_path_factory) -> Run:
    """The same elastic bar with viscosity and XSPH off (hourglass control kept: it is a pair force
    that restores the affine separation)."""
    out = tmp_path_factory.mktemp("cli_conservative") / "bar"
    code, stdout, stderr = _run_quietly(_elastic_argv(out, "--viscosity", "0", "--xsph", "0"))
    assert code == 0, stderr
    return Run(out, code, stdout, stderr, json.loads((out / "run.json").read_text()))


def _assert_run_files(out: Path, expected) -> None:
    """The directory holds exactly the expected files, plus one profile_<name>.csv for each moment
    run.json records under <name> (a profile recorder's output): no temporary files, no strays."""
    names = {p.name for p in out.iterdir()}
    assert set(expected) <= names, sorted(set(expected) - names)
    record = json.loads((out / "run.json").read_text())
    extra = names - set(expected)
    recorded = {f"profile_{key}.csv" for key, value in record.items() if isinstance(value, dict) and "time" in value}
    assert extra <= recorded, sorted(extra - recorded)


def _csv(path: Path) -> tuple[str, np.ndarray]:
    lines = path.read_text().split("\n")
    assert lines[-1] == ""  # ends with a newline
    header, rows = lines[0], lines[1:-1]
    return header, np.array([[float(v) for v in row.split(",")] for row in rows])


def _snapshot(directory: Path) -> dict:
    return {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in sorted(directory.iterdir())}


# ---- the one run ---------------------------------------------------------------------------------

def test_run_succeeds_quietly(bar_run):
    assert bar_run.code == 0
    assert bar_run.stdout == ""
    assert bar_run.stderr == ""  # --quiet, and the default load has no note


def test_run_writes_exactly_its_files(bar_run):
    # exact listing: no temporary files, no stray outputs
    _assert_run_files(bar_run.out, RUN_FILES)


def test_pvd_series_times(bar_run):
    record = bar_run.record
    end_time = record["parameters"]["end_time"]
    reader = pv.get_reader(bar_run.out / "bar.pvd")
    assert isinstance(reader, pv.PVDReader)
    times = np.asarray(reader.time_values)
    assert times.shape == (FRAMES + 1,)
    assert times[0] == 0.0
    assert np.all(np.diff(times) > 0.0)
    assert times[-1] == pytest.approx(end_time, rel=1e-6, abs=0.0)  # pvd stores 9 significant digits

    files = [d.get("file") for d in ET.parse(bar_run.out / "bar.pvd").getroot().iter("DataSet")]
    assert files == [f"bar_{k:04d}.vtu" for k in range(FRAMES + 1)]
    # run.json lists the same frames, at the same times
    assert [f["file"] for f in record["frames"]] == files
    np.testing.assert_allclose(times, [f["time"] for f in record["frames"]],
                               rtol=NINE_DIGITS_RTOL, atol=0.0)  # pvd stores 9 significant digits
    # frame k is written at step round(k * steps / frames)
    d = record["derived"]
    planned = [round(k * d["steps"] / FRAMES) * d["time_step"] for k in range(FRAMES + 1)]
    # state.time is a float sum of dt over the steps (~1e-15 relative), then 9 digits in the pvd
    np.testing.assert_allclose(times, planned, rtol=1e-8, atol=0.0)


def test_end_time_default_and_derived_values(bar_run):
    p, d = bar_run.record["parameters"], bar_run.record["derived"]
    c = math.sqrt(E0 / RHO0)
    assert d["wave_speed"] == pytest.approx(c, rel=1e-12)  # float64 sqrt of the same numbers
    assert p["end_time"] == pytest.approx(1.5 * (LENGTH / 2) / c, rel=1e-12)  # float64 arithmetic
    dx = LENGTH / PARTICLES
    assert d["support_over_spacing"] == pytest.approx(H / dx, rel=1e-12)  # float64 arithmetic
    # the step is the CFL step shrunk just enough to land on end_time
    assert 0.0 < d["time_step"] <= d["time_step_cfl"]
    assert d["time_step_cfl"] == pytest.approx(0.2 * dx / c, rel=1e-12)  # default courant 0.2, float64
    assert d["steps"] == math.ceil(p["end_time"] / d["time_step_cfl"] - 1e-9)
    assert d["steps"] * d["time_step"] == pytest.approx(p["end_time"], rel=1e-12)  # float64 product
    assert d["particles_total"] == PARTICLES * LAYERS * LAYERS
    assert 1 <= d["neighbours_min"] <= d["neighbours_max"]
    assert d["load_warning"] is None  # the default load localises at the centre


def test_run_json_record(bar_run):
    r = bar_run.record
    assert r["status"] == "completed"
    p = r["parameters"]
    assert (p["particles"], p["layers"], p["frames"]) == (PARTICLES, LAYERS, FRAMES)
    assert p["numerics"]["smoothing_length"] == H
    c = math.sqrt(E0 / RHO0)
    d = r["derived"]
    # the default load 0.75 eps_t0 c (README), its wave strain v/c, float64 arithmetic
    assert p["velocity"] == pytest.approx(0.75 * 0.022 * c, rel=1e-12)
    assert d["wave_strain"] == pytest.approx(0.75 * 0.022, rel=1e-12)
    # support h (eq. 4 as written) and ceil(support / dx) = ceil(2.625) = 3 driven layers each end
    assert d["support_radius"] == H
    assert d["spacing"] == pytest.approx(LENGTH / PARTICLES, rel=1e-12)
    assert d["driven_layers_each_end"] == 3
    assert isinstance(d["steps"], int)
    assert r["device"] == "cpu"
    assert r["warp_version"] == wp.config.version
    assert r["loop_wall_time_s"] > 0.0
    steps, n = r["derived"]["steps"], r["derived"]["particles_total"]
    # same float64 division, serialised by json with repr precision
    assert r["particle_steps_per_s"] == pytest.approx(n * steps / r["loop_wall_time_s"], rel=1e-12)


def test_vtu_point_data(bar_run):
    n = PARTICLES * LAYERS * LAYERS
    for k in range(FRAMES + 1):
        mesh = pv.read(bar_run.out / f"bar_{k:04d}.vtu")
        assert mesh.n_points == n and mesh.n_cells == n
        pd = mesh.point_data
        for name in VECTORS:
            assert pd[name].shape == (n, 3), name
        for name in SCALARS:
            assert pd[name].shape == (n,), name
        for name in TENSORS:
            assert pd[name].shape == (n, 9), name
        for name in VECTORS + SCALARS + TENSORS:
            assert np.all(np.isfinite(pd[name])), name
        # the xx scalars are component 0 of the row-major flattened tensors
        np.testing.assert_array_equal(pd["strain_xx"], pd["strain"][:, 0])
        np.testing.assert_array_equal(pd["stress_xx"], pd["stress"][:, 0])
        assert np.all((pd["damage"] >= 0.0) & (pd["damage"] <= 1.0))
        assert np.all(pd["density"] > 0.0)
        assert np.all(pd["shepard_sum"] > 0.0)
    first = pv.read(bar_run.out / "bar_0000.vtu").point_data
    assert np.all(first["displacement"] == 0.0)
    assert np.all(first["damage"] == 0.0)
    # the last frame is the final state that run.json's neighbour statistics describe
    last = pv.read(bar_run.out / f"bar_{FRAMES:04d}.vtu").point_data
    assert int(last["neighbour_count"].min()) == bar_run.record["derived"]["neighbours_min"]
    assert int(last["neighbour_count"].max()) == bar_run.record["derived"]["neighbours_max"]
    # neighbour_count is the number of other particles closer than the support, counted here by
    # brute force over all pairs of each frame's points; a pair within 1e-5 of the support (float32
    # positions) may fall either way
    support = bar_run.record["derived"]["support_radius"]
    for k in (0, FRAMES):
        mesh = pv.read(bar_run.out / f"bar_{k:04d}.vtu")
        points = mesh.points.astype(np.float64)
        r = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1)
        surely = (r < support * (1 - 1e-5)).sum(axis=1) - 1
        maybe = (r < support * (1 + 1e-5)).sum(axis=1) - 1
        count = mesh.point_data["neighbour_count"]
        assert np.all((surely <= count) & (count <= maybe)), k
    # the reference lattice of 21 x 2 x 2 with support 2.625 dx: |i| <= 2 along x for every
    # transverse offset (sqrt(4 + 2) < 2.625 < sqrt(9)), 4 x 5 - 1 = 19 inside, 4 x 3 - 1 = 11 at an end
    assert (int(first["neighbour_count"].min()), int(first["neighbour_count"].max())) == (11, 19)


def test_profile_csv(bar_run):
    header, rows = _csv(bar_run.out / "profile.csv")
    assert header == "x,damage,u_x,v_x,strain_xx,stress_xx"
    assert rows.shape == (PARTICLES, 6)
    dx = LENGTH / PARTICLES
    stations = -LENGTH / 2 + (np.arange(PARTICLES) + 0.5) * dx
    np.testing.assert_allclose(rows[:, 0], stations, rtol=0.0, atol=1e-10)  # 9 digits of |x| <= 0.1 m
    v = bar_run.record["parameters"]["velocity"]
    # the driven ends move at -v and +v: float32 velocities, then 9 digits
    assert rows[0, 3] == pytest.approx(-v, rel=1e-6)
    assert rows[-1, 3] == pytest.approx(v, rel=1e-6)

    # each row is the cross-section average of the final frame (reference x from frame 0)
    x0 = pv.read(bar_run.out / "bar_0000.vtu").points[:, 0]
    station = np.rint((x0 + LENGTH / 2) / dx - 0.5).astype(int)
    assert np.array_equal(np.bincount(station, minlength=PARTICLES), np.full(PARTICLES, LAYERS * LAYERS))
    last = pv.read(bar_run.out / f"bar_{FRAMES:04d}.vtu").point_data
    averages = {"damage": last["damage"], "u_x": last["displacement"][:, 0], "v_x": last["velocity"][:, 0],
                "strain_xx": last["strain_xx"], "stress_xx": last["stress_xx"]}
    for j, (name, values) in enumerate(averages.items(), start=1):
        mean = np.bincount(station, weights=values.astype(np.float64)) / (LAYERS * LAYERS)
        # float32 fields averaged in float64, then 9 significant digits; atol for stations near 0
        np.testing.assert_allclose(rows[:, j], mean, rtol=1e-7, atol=1e-7 * np.abs(mean).max(), err_msg=name)
    assert bar_run.record["damage"]["peak_damage"] == pytest.approx(rows[:, 1].max(), rel=1e-8)  # 9 digits


def test_centre_csv(bar_run):
    header, rows = _csv(bar_run.out / "centre.csv")
    assert header == "t,strain_xx,stress_xx,damage"
    d = bar_run.record["derived"]
    assert rows.shape == (d["steps"] + 1, 4)
    # t_n = n dt, then 9 significant digits
    np.testing.assert_allclose(rows[:, 0], np.arange(d["steps"] + 1) * d["time_step"], rtol=NINE_DIGITS_RTOL)
    assert rows[-1, 0] == pytest.approx(bar_run.record["parameters"]["end_time"], rel=1e-8)  # 9 digits
    assert np.all(rows[0, 1:] == 0.0)  # at rest at t = 0
    assert rows[-1, 3] == pytest.approx(bar_run.record["damage"]["centre_final"], rel=1e-8)  # 9 digits


def test_centre_history_of_the_elastic_bar(elastic_run):
    """The centre of an elastic bar stays at rest until the two waves arrive, then holds the doubled
    strain 2 v/c at the stress E0 * strain (nu = 0, undamaged)."""
    _, rows = _csv(elastic_run.out / "centre.csv")
    t, strain, stress, damage = rows.T
    c = elastic_run.record["derived"]["wave_speed"]
    v = elastic_run.record["parameters"]["velocity"]
    half = LENGTH / 2
    assert np.all(damage == 0.0)
    # float32 stress from the float32 strain of the same particles, averaged and written with 9
    # digits: a few 1e-7 of the stress scale (measured 3e-7)
    np.testing.assert_allclose(stress, E0 * strain, rtol=0.0, atol=2e-6 * RHO0 * c * v)
    # before t = L/(2c) the exact fronts are 50 mm (4 supports) away: only the kernel's precursor
    # of the smeared front reaches the centre (measured 0.25% of v/c)
    assert np.abs(strain[t < 0.5 * half / c]).max() < 0.01 * v / c
    # after they met: 2 v/c, averaged over the last 0.2 L/c to smooth the ringing of the coarse
    # front (+-5% at 2.56 dx); 3% for that average (measured 1.0%)
    late = t > 1.3 * half / c
    assert strain[late].mean() == pytest.approx(2 * v / c, rel=0.03)


def test_energy_csv(bar_run):
    header, rows = _csv(bar_run.out / "energy.csv")
    assert header == "t,external_work,kinetic,elastic,dissipated"
    t, work, kinetic, elastic, dissipated = rows.T
    assert t[0] == 0.0 and np.all(rows[0, 1:] == 0.0)  # at rest before the grip starts
    assert t[-1] == pytest.approx(bar_run.record["parameters"]["end_time"], rel=1e-8)  # 9 digits
    assert np.all(np.diff(work) > 0.0)  # the ends pull outward against a tensile bar: work only grows
    # the last row is the final state: its kinetic energy sum m v^2 / 2 (m = rho dx^3) and elastic
    # energy sum V0 P:eps / 2 (V0 = dx^3) recomputed from the last frame's float32 fields, in
    # float64; 1e-6 for float32 fields summed two ways and 9 digits
    last = pv.read(bar_run.out / f"bar_{FRAMES:04d}.vtu").point_data
    cell = (LENGTH / PARTICLES) ** 3
    vel = last["velocity"].astype(np.float64)
    assert kinetic[-1] == pytest.approx(0.5 * RHO0 * cell * np.sum(vel * vel), rel=1e-6)
    p_eps = np.sum(last["stress"].astype(np.float64) * last["strain"].astype(np.float64))
    assert elastic[-1] == pytest.approx(0.5 * cell * p_eps, rel=1e-6)
    # the damaged bar has lost energy: a softened zone does not return what loaded it. Measured: 34%
    # of the work here, against 3.5% for the same tiny bar kept elastic (the v = 7 m/s run below),
    # which the stabilisation alone takes; 10% separates the two
    assert dissipated[-1] > 0.1 * work[-1]


def _end_power(run: Run) -> float:
    """2 A sigma0 v [W]: the two driven ends' power in the exact solution (before any wave comes
    back to them, t < 2 L/c), A = (layers dx)^2 and sigma0 = rho c v."""
    d, p = run.record["derived"], run.record["parameters"]
    area = (p["layers"] * d["spacing"]) ** 2
    return 2.0 * area * RHO0 * d["wave_speed"] * p["velocity"] ** 2


def _start_energy(run: Run) -> float:
    """The kinetic energy the grip's driven layers get at t = 0, which the runner counts as work:
    2 ends x layers_each_end x layers^2 particles of mass rho dx^3 at v."""
    d, p = run.record["derived"], run.record["parameters"]
    mass = 2 * d["driven_layers_each_end"] * p["layers"] ** 2 * RHO0 * d["spacing"] ** 3
    return 0.5 * mass * p["velocity"] ** 2


def test_external_work_is_the_ends_force_times_their_displacement(elastic_run):
    """The work the driven ends do, against an independent estimate: each end pulls with
    A sigma0 while it moves at v (until a wave comes back, t < 2 L/c), plus the grip's start."""
    _, rows = _csv(elastic_run.out / "energy.csv")
    t, work = rows[:, 0], rows[:, 1]
    c = elastic_run.record["derived"]["wave_speed"]
    power = _end_power(elastic_run)
    expected = power * t + np.where(t > 0.0, _start_energy(elastic_run), 0.0)
    # once the front has left the grip (t > L/(2c)) the ends' force is steady: the slope of the work
    # is 2 A sigma0 v within 1%, the ringing behind the coarse front (measured 0.3%)
    late = t > 0.5 * (LENGTH / 2) / c
    slope = np.polyfit(t[late], work[late], 1)[0]
    assert slope == pytest.approx(power, rel=0.01)
    # the discrete front is spread over about one support, so the force at the grip reaches
    # A sigma0 about support/c late: the work stays within power * support / c (103 J here; measured
    # 30 J of 1300 J at the end)
    lag = power * elastic_run.record["derived"]["support_radius"] / c
    assert np.all(np.abs(work[1:] - expected[1:]) <= lag)


def test_energy_only_leaves_a_stabilised_elastic_bar(elastic_run):
    """Viscosity, hourglass control and XSPH may only take energy out of an elastic bar: the
    dissipated column (work - kinetic - elastic) never decreases, and ends a visible part of the work."""
    _, rows = _csv(elastic_run.out / "energy.csv")
    d = elastic_run.record["derived"]
    work, dissipated = rows[:, 1], rows[:, 4]
    # the work is summed with each step's force from the step's start (zero at t = 0), so the first
    # step's elastic energy (0.37 J) arrives with no work counted: at most one step of the full power
    assert dissipated[1] >= -d["time_step"] * _end_power(elastic_run)
    # from then on non-decreasing to round-off: float32 fields summed in float64 and 9 digits, 1e-6
    # of the work (1.3e-3 J; the smallest step's increase measured is 0.13 J)
    assert np.diff(dissipated[1:]).min() >= -1e-6 * work.max()
    # viscosity and XSPH remove about 3% of the work here (measured 37 J of 1269 J): more than the
    # 1% that would leave the conservative run's test below unable to tell them apart
    assert dissipated[-1] > 0.01 * work[-1]


def test_energy_is_conserved_without_viscosity_and_xsph(conservative_run):
    """With viscosity and XSPH off the elastic bar keeps what the ends put in: kinetic + elastic
    equals the external work."""
    _, rows = _csv(conservative_run.out / "energy.csv")
    d = conservative_run.record["derived"]
    work, kinetic, elastic = rows[:, 1], rows[:, 2], rows[:, 3]
    # bound: one step of the ends' full power, dt 2 A sigma0 v = 8.0 J (0.6% of the final work):
    # the work sum's lag (each step's force from its start, under a rising force), the symplectic
    # step's energy error and the hourglass pair forces' uncounted energy (measured 4.0 J at most,
    # where the stabilised run above is 37 J off at the end)
    bound = d["time_step"] * _end_power(conservative_run)
    assert np.abs(kinetic + elastic - work).max() <= bound


# ---- bad input -----------------------------------------------------------------------------------

BAD_INPUT = [
    pytest.param({"particles": "-5"}, ["--particles", "-5"], id="particles-negative"),
    pytest.param({"velocity": "abc"}, ["--velocity", "abc"], id="velocity-not-a-number"),
    pytest.param({"particles": "3"}, ["particles", "3"], id="particles-too-few"),
    pytest.param({"h": "0.0001"}, ["h must", "0.0001", "neighbours"], id="h-below-spacing"),
    pytest.param({"h": "1.0"}, ["h must", "1.0", "driven layers"], id="h-too-large"),
    pytest.param({"device": "tpu"}, ["--device", "tpu"], id="device-unknown"),
    pytest.param({"frames": "0"}, ["--frames", "0"], id="frames-zero"),
    pytest.param({"end_time": "-1"}, ["--end-time", "-1"], id="end-time-negative"),
    pytest.param({"damage_model": "3"}, ["--damage-model", "'3'"], id="damage-model-unknown"),
    pytest.param({"velocity": "nan"}, ["--velocity", "nan"], id="velocity-nan"),
]


def _assert_one_error_line(capsys, *expected):
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "Traceback" not in captured.err
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert captured.err == lines[0] + "\n"
    assert lines[0].startswith("warpsph: error: ")
    for text in expected:
        assert text in lines[0], (text, lines[0])


@pytest.mark.parametrize("overrides, expected", BAD_INPUT)
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, capsys, overrides, expected):
    out = tmp_path / "fresh"
    assert main(bar_argv(out, **overrides)) == 2
    _assert_one_error_line(capsys, *expected)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_out_under_a_regular_file(tmp_path, capsys):
    blocker = tmp_path / "afile"
    blocker.write_text("not a directory\n")
    out = blocker / "sub"
    assert main(bar_argv(out)) == 2
    _assert_one_error_line(capsys, "--out", str(out), "cannot be written")
    assert not out.exists()
    assert blocker.read_text() == "not a directory\n"
    assert [p.name for p in tmp_path.iterdir()] == ["afile"]


def test_out_is_a_regular_file(tmp_path, capsys):
    blocker = tmp_path / "afile"
    blocker.write_text("keep\n")
    assert main(bar_argv(blocker)) == 2
    _assert_one_error_line(capsys, "--out", str(blocker))
    assert blocker.read_text() == "keep\n"


def test_out_holding_a_run_needs_overwrite(bar_run, capsys):
    before = _snapshot(bar_run.out)
    assert main(bar_argv(bar_run.out)) == 2
    _assert_one_error_line(capsys, "--out", str(bar_run.out), "already holds a run", "--overwrite")
    assert _snapshot(bar_run.out) == before  # same names, bytes and modification times


def test_overwrite_replaces_the_old_run(bar_run, tmp_path, capsys):
    out = tmp_path / "copy"
    shutil.copytree(bar_run.out, out)
    # fewer frames than the old run: its bar_0003.vtu must not survive as a stale frame
    assert main(bar_argv(out, frames="2") + ["--overwrite"]) == 0
    assert capsys.readouterr().err == ""
    _assert_run_files(out, set(RUN_FILES) - {"bar_0003.vtu"})
    assert not (out / "bar_0003.vtu").exists()
    assert len(pv.get_reader(out / "bar.pvd").time_values) == 3
    assert json.loads((out / "run.json").read_text())["parameters"]["frames"] == 2


# ---- other commands ------------------------------------------------------------------------------

def test_version(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out == "warpsph 0.1.0\n"
    # the package and its installed metadata agree on the version
    assert warpsph.__version__ == importlib.metadata.version("warpsph") == "0.1.0"


def test_list(capsys):
    assert main(["list"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    assert any(re.match(r"bar\s+\S", line) for line in captured.out.splitlines()), captured.out


def test_plot_writes_a_png_of_the_run(bar_run, tmp_path, capsys):
    """`warpsph plot` reads a finished run (its parameters where run.json now keeps them) and
    writes a real PNG: the signature, and a figure of the size it asks for."""
    target = tmp_path / "profiles.png"
    assert main(["plot", str(bar_run.out), "--output", str(target)]) == 0
    data = target.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert width > 800 and height > 400, (width, height)
    assert main(["plot", str(tmp_path)]) == 2  # not a run directory
    assert "must hold a finished bar run" in capsys.readouterr().err


def test_bar_help_shows_defaults(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")  # no wrapping in the middle of "(default: 151)"
    with pytest.raises(SystemExit) as exit_info:
        main(["scenario", "bar", "--help"])
    assert exit_info.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--particles" in text
    assert "(default: 151)" in text
    assert "(default: 0.0025)" in text  # --h


# ---- the literal Table 1 load --------------------------------------------------------------------

def test_table1_velocity_stays_elastic_with_a_note(tmp_path, capsys):
    out = tmp_path / "v7"
    assert main(bar_argv(out, velocity="7")) == 0
    err = capsys.readouterr().err
    notes = [line for line in err.splitlines() if line.startswith("warpsph: note:")]
    assert len(notes) == 1, err  # printed even with --quiet
    assert "cannot reach the damage threshold" in notes[0]
    record = json.loads((out / "run.json").read_text())
    assert record["parameters"]["velocity"] == 7.0
    assert "cannot reach the damage threshold" in record["derived"]["load_warning"]
    _, profile = _csv(out / "profile.csv")
    assert profile.shape[0] == PARTICLES
    assert np.all(profile[:, 1] == 0.0)
    _, centre = _csv(out / "centre.csv")
    assert np.all(centre[:, 3] == 0.0)


def test_an_unstable_run_stops_with_exit_3_and_valid_frames(tmp_path, capsys):
    """The difference momentum form is unstable beside the driven layers (README): the guard
    stops the run, names step, time and particle, and leaves a valid series behind."""
    out = tmp_path / "unstable"
    code = main(["scenario", "bar", "--particles", "81", "--layers", "3", "--kernel-support", "2h", "--velocity", "7",
                 "--damage-model", "none", "--momentum-form", "difference", "--frames", "40", "--device", "cpu", "--quiet", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 3
    assert len(err) == 1 and "unstable at step" in err[0] and "particle" in err[0]
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "unstable" and record["failure"]["step"] > 0
    listed = [f["file"] for f in record["frames"]]
    assert 1 <= len(listed) < 41
    reader = pv.PVDReader(str(out / "bar.pvd"))
    assert len(reader.time_values) == len(listed)
    for k in range(len(listed)):
        reader.set_active_time_point(k)
        mesh = reader.read()[0]
        assert np.all(np.isfinite(mesh.points)) and np.all(np.isfinite(mesh.point_data["velocity"]))
        assert np.abs(mesh.point_data["velocity"]).max() <= record["derived"]["speed_limit"]
    assert not (out / "profile.csv").exists()  # no numbers from a broken state
    # centre.csv holds the history of every step up to the one that failed: t = n dt, n = 0..step
    _, centre = _csv(out / "centre.csv")
    step, dt = record["failure"]["step"], record["derived"]["time_step"]
    assert centre.shape == (step + 1, 4)
    np.testing.assert_allclose(centre[:, 0], np.arange(step + 1) * dt, rtol=NINE_DIGITS_RTOL)  # 9 digits
    assert centre[-1, 0] == pytest.approx(record["failure"]["time"], rel=1e-8)  # 9 digits
    assert np.all(centre[:, 3] == 0.0)  # --damage-model none


def test_an_absurd_time_step_is_caught_by_the_guard(tmp_path, capsys):
    """Courant number 1 (five times the default) on an elastic bar: the run must stop, not
    report numbers from a broken state."""
    out = tmp_path / "cfl"
    code = main(["scenario", "bar", "--particles", "101", "--layers", "3", "--courant", "1", "--velocity", "7",
                 "--damage-model", "none", "--device", "cpu", "--quiet", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 3 and len(err) == 1
    assert "unstable at step" in err[0] and "particle" in err[0] and "t = " in err[0]
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "unstable" and record["failure"]["quantity"]
    assert not (out / "profile.csv").exists()
    reader = pv.PVDReader(str(out / "bar.pvd"))
    assert len(reader.time_values) == len(record["frames"]) >= 1
