"""Scenarios behind one protocol: a scenario written here and registered through the protocol
alone runs through the real CLI; the specimen scenario's outputs and its measured stiffness."""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import pytest

from warpsph.cli import main
from warpsph.io.params import ParameterError, param
from warpsph.core.scenario import ScenarioBase

QUIET = ["--device", "cpu", "--quiet"]


# ---- a scenario of a few lines, in the test suite, through the protocol alone ----------------
@dataclass(frozen=True)
class SqueezeParameters:
    edge: int = param(5, "particles along each edge [-]", metavar="N")
    speed: float = param(0.5, "speed of the top face along -z [m/s]", metavar="M_PER_S")

    def validate(self) -> None:
        if not 3 <= self.edge <= 20:
            raise ParameterError("edge", self.edge, "an integer in [3, 20]")


class Squeeze(ScenarioBase):
    """A cube of the bar's material, bottom layer fixed, top layer pushed down at a constant speed."""

    name, summary, Parameters = "squeeze", "A cube squeezed between a fixed base and a moving top.", SqueezeParameters

    def build(self, p):
        from warpsph.core.boundary import Fixed, PrescribedVelocity
        from warpsph.io.params import Material, Numerics
        from warpsph.core.problem import Problem

        dx = 1e-3
        grid = np.stack(np.meshgrid(*[np.arange(p.edge)] * 3, indexing="ij"), -1).reshape(-1, 3) * dx
        z = grid[:, 2]
        return Problem(positions=grid, volumes=np.full(len(grid), dx**3), material_id=np.zeros(len(grid), np.int32),
                       materials={"solid": Material(damage_model="none")}, spacing=dx,
                       numerics=Numerics(smoothing_length=1.9 * dx), end_time=2e-6, frames=2,
                       groups={"base": np.flatnonzero(z == 0), "top": np.flatnonzero(z == z.max())},
                       conditions=[Fixed("base"), PrescribedVelocity("top", (None, None, -p.speed))])


@pytest.fixture
def squeeze():
    from warpsph.core import scenario

    scenario.register(Squeeze())
    yield
    scenario._EXTRA.pop("squeeze", None)


def test_a_scenario_registered_through_the_protocol_runs_through_the_cli(squeeze, tmp_path, capsys):
    import meshio

    assert main(["list"]) == 0
    assert "squeeze" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["scenario", "squeeze", "--help"])
    assert "--speed M_PER_S" in capsys.readouterr().out
    assert main(["scenario", "squeeze", "--edge", "2", *QUIET, "--out", str(tmp_path / "bad")]) == 2
    assert "--edge must be an integer in [3, 20] (got 2)" in capsys.readouterr().err

    out = tmp_path / "run"
    assert main(["scenario", "squeeze", "--speed", "0.8", *QUIET, "--out", str(out)]) == 0
    record = json.loads((out / "run.json").read_text())
    assert record["scenario"] == "squeeze" and record["status"] == "completed"
    assert record["parameters"] == {"edge": 5, "speed": 0.8}
    mesh = meshio.read(out / "squeeze_0002.vtu")
    x, u = mesh.point_data["reference_position"], mesh.point_data["displacement"]
    base, top = x[:, 2] == 0, np.isclose(x[:, 2], x[:, 2].max())
    assert np.all(u[base] == 0.0)  # Fixed: held exactly where it started
    t = record["frames"][-1]["time"]
    # the top moves at -0.8 m/s along z from the first step (float32 sums of ~100 steps)
    np.testing.assert_allclose(u[top, 2], -0.8 * t, rtol=1e-5)
    assert np.abs(u[top, :2]).max() > 0.0  # x and y of the top are free, and the squeeze moves them


# ---- the specimen ------------------------------------------------------------------------
SMALL = ["--edge-voxels", "12", "--end-strain", "1e-4", "--frames", "1", *QUIET]


def _modulus_ratio(out):
    """Secant modulus sigma / eps over the run's second half, over the matrix's E [-]."""
    r = np.genfromtxt(out / "response.csv", delimiter=",", names=True)
    late = slice(len(r) // 2, None)
    return r["axial_stress"][late] / r["applied_strain"][late] / 5.0e9, r


@pytest.mark.parametrize("loading", ["tension", "compression"])
def test_box_below_damage_onset_has_the_matrix_youngs_modulus(tmp_path, loading):
    """Uniaxial stress between frictionless grips: the reaction force over the cross-section
    against the grips' displacement over the gauge length gives E, in tension and in compression
    alike (strain 1e-4, a third of eps_t0: no damage). The mirrored grips leave the box's field
    uniform (the old grips, whose outer layers moved with the plane, gave 0.969 and a lateral
    strain of -0.275 of the axial at 12 voxels)."""
    out = tmp_path / loading
    assert main(["scenario", "specimen", "--loading", loading, *SMALL, "--out", str(out)]) == 0
    ratio, r = _modulus_ratio(out)
    sign = 1.0 if loading == "tension" else -1.0
    assert sign * r["applied_strain"][-1] == pytest.approx(1e-4, rel=1e-3)  # the end strain is reached
    assert np.all(r["damaged_volume_fraction"] == 0.0)
    # the exact answer is E; what is left is the dynamic loading (40 transits) and the lateral free
    # surfaces' SPH error, a fraction of a percent; a wrong area or gauge length is off by 30% or more
    assert np.all(np.abs(ratio - 1.0) < 0.01), ratio
    # Poisson's ratio 0.3 in the kernels: the core contracts (or swells) across the axis by -nu eps
    import meshio

    mesh = meshio.read(out / "specimen_0001.vtu")
    x, strain = mesh.point_data["reference_position"], mesh.point_data["strain"].reshape(-1, 3, 3)
    core = (np.abs(x[:, 0]) < 2.5e-6) & (np.abs(x[:, 1]) < 2e-6) & (np.abs(x[:, 2]) < 2e-6)
    for lateral in (1, 2):
        # uniaxial stress: -nu exactly, to the same fraction of a percent (the old grips' -0.275 fails)
        assert strain[core, lateral, lateral].mean() / strain[core, 0, 0].mean() == pytest.approx(-0.3, rel=0.01)


def test_specimen_outputs_carry_materials_positions_and_3d_tensors(tmp_path):
    import pyvista

    out = tmp_path / "inclusion"
    args = ["--generate", "inclusion", "--radius-voxels", "2.5", "--inclusion-youngs-modulus", "94.5e9",
            "--inclusion-poisson-ratio", "0.074", "--inclusion-density", "2650", "--end-strain", "2e-5"]
    assert main(["scenario", "specimen", *args, *SMALL[:2], *SMALL[4:], "--out", str(out)]) == 0
    record = json.loads((out / "run.json").read_text())
    assert record["derived"]["materials"] == ["matrix", "inclusion"]
    # the time step follows the stiffer quartz's P wave, sqrt(E (1 - nu) / ((1 + nu)(1 - 2 nu)) / rho)
    quartz = 94.5e9 * (1 - 0.074) / ((1 + 0.074) * (1 - 2 * 0.074)) / 2650
    assert record["derived"]["p_wave_speed"] == pytest.approx(quartz**0.5, rel=1e-12)
    centres = (np.arange(12) + 0.5 - 6.0)
    expected = int((np.add.outer(np.add.outer(centres**2, centres**2), centres**2) < 2.5**2).sum())
    assert record["derived"]["inclusion_particles"] == expected  # voxel centres inside R, counted exactly
    series = pyvista.get_reader(str(out / "specimen.pvd"))
    series.set_active_time_value(series.time_values[-1])
    mesh = series.read()[0]
    ids = np.asarray(mesh.point_data["material_id"])
    reference = np.asarray(mesh.point_data["reference_position"])
    inside = np.einsum("ia,ia->i", reference, reference) < (2.5e-6) ** 2
    assert np.array_equal(ids, inside.astype(ids.dtype))
    assert mesh.point_data["strain"].shape == (12**3, 9) and mesh.point_data["stress"].shape == (12**3, 9)
    header = (out / "response.csv").read_text().splitlines()[0]
    assert header == ("t,applied_strain,axial_stress,damaged_volume_fraction,mean_damage,kinetic,elastic,"
                      "damage_dissipation,max_body_translation,max_body_rotation")
    assert record["response"]["peak_stress"] > 0.0


def test_cavity_removes_the_voxels_inside_the_sphere(tmp_path):
    out = tmp_path / "cavity"
    assert main(["scenario", "specimen", "--generate", "cavity", "--radius-voxels", "3", *SMALL[:2],
                 "--end-strain", "1e-5", *SMALL[4:], "--out", str(out)]) == 0
    record = json.loads((out / "run.json").read_text())
    centres = np.arange(12) + 0.5 - 6.0
    removed = int((np.add.outer(np.add.outer(centres**2, centres**2), centres**2) < 9.0).sum())
    assert record["derived"]["pore_voxels"] == removed
    assert record["derived"]["particles_total"] == 12**3 - removed


def test_the_generic_resume_continues_a_specimen_bit_for_bit(tmp_path):
    """An interrupted specimen run (stopped at a step boundary, as on SIGINT) resumed by
    `warpsph resume` writes the same files as an uninterrupted one: the generic driver's
    checkpoint carries the response recorder's rows too."""
    from warpsph.parallel.driver import run_scenario
    from warpsph.io.flags import parse
    from warpsph.scenarios.specimen import SCENARIO

    args = ["--generate", "cavity", "--radius-voxels", "2.5", "--edge-voxels", "12", "--end-strain", "4e-4",
            "--frames", "3"]
    whole = tmp_path / "whole"
    assert main(["scenario", "specimen", *args, *QUIET, "--out", str(whole)]) == 0
    stopped = tmp_path / "stopped"
    stopped.mkdir()
    calls = iter(range(10**6))
    record = run_scenario(SCENARIO, parse(SCENARIO.Parameters, args), stopped, "cpu", log=lambda *a: None,
                          stop_requested=lambda: next(calls) >= 500)
    assert record["status"] == "interrupted" and record["derived"]["steps"] == 500
    assert main(["resume", str(stopped), "--quiet"]) == 0
    assert json.loads((stopped / "run.json").read_text())["status"] == "completed"
    names = ["response.csv", "energy.csv", "specimen.pvd"] + [f"specimen_{k:04d}.vtu" for k in range(4)]
    for name in names:
        assert (stopped / name).read_bytes() == (whole / name).read_bytes(), name
    assert json.loads((whole / "run.json").read_text())["response"]["damage_onset"] is not None  # it damaged
