"""`warpsph bench --specimen-voxels N ...`: the cost of one full time step of a pore-scale specimen.

The specimen is the synthetic Callovo-Oxfordian-like claystone of ``warpsph scenario specimen
--generate grains --edge-voxels N --voxel-size 1e-6``: a clay matrix with damage, rigid quartz and
calcite grains (one rigid body each), pores, and the matrix grip layers with their prescribed
velocities, in tension along x; one particle per solid voxel. The step timed is the run loop's
(``Solver.step``), timed as the bars are (warpsph.studies.bench.bench_problem). The phases are the bars':
the bodies' force, torque and motion (kernels.bodies) count in ``integration``, the rigid
particles' stress (the kernel average of their deformable neighbours') and the damage dissipation
sum in ``damage``.

The grains are the scenario's defaults (seed 0; warpsph.io.microstructure.default_radius_range):
radii 5-25 um from 64 voxels up; a smaller box takes those of the 64-voxel box scaled by N / 64,
with no radius below the kernel support (2.5 voxels), so that every grain spans a support and
the random packing does not jam.
"""

from __future__ import annotations

import warp as wp

from warpsph.studies.bench import BenchSettings, bench_problem
from warpsph.io.flags import parse
from warpsph.core.model import check_fits
from warpsph.io.params import ParameterError
from warpsph.scenarios.specimen import SPECIMEN, SpecimenParameters
from warpsph.core.voxel_specimen import MicrostructureParameters

VOXEL_SIZE = 1.0e-6
"""Voxel edge [m], the scenario's micrometre voxels."""


def grain_radii(edge_voxels: int) -> tuple[float, float]:
    """(smallest, largest) grain radius [m] of the benchmark specimen of this edge [voxels]: the
    scenario's defaults for it."""
    return MicrostructureParameters().grain_radii(VOXEL_SIZE, edge_voxels)


def _refused(error: ParameterError, edge_voxels: int) -> ParameterError:
    """The scenario's refusal of an edge, named ``specimen_voxels``."""
    if error.name == "edge_voxels":
        return ParameterError("specimen_voxels", edge_voxels, error.allowed)
    return ParameterError("specimen_voxels", edge_voxels, f"an edge whose specimen the scenario builds ({error})")


def specimen_parameters(edge_voxels: int, formulation: str = "ulsph") -> SpecimenParameters:
    """The specimen's validated parameters (cheap: nothing built); ParameterError, named
    ``specimen_voxels``, when the scenario refuses this edge."""
    flags = ["--generate", "grains", "--edge-voxels", str(edge_voxels), "--voxel-size", repr(VOXEL_SIZE),
             "--formulation", formulation]
    try:
        return parse(SpecimenParameters, flags)  # validated
    except ParameterError as error:
        raise _refused(error, edge_voxels) from None


def specimen_problem(edge_voxels: int, device: str, formulation: str = "ulsph"):
    """(parameters, problem) of the specimen of this edge [voxels], checked as the scenario's run
    checks it (the device's memory included) before anything is allocated."""
    params = specimen_parameters(edge_voxels, formulation)
    try:
        SPECIMEN.preflight(params, device)
        problem = SPECIMEN.build(params)
        problem.validate()
        check_fits(problem.particle_count, problem.numerics.support_radius / problem.spacing, device)
    except ParameterError as error:
        raise _refused(error, edge_voxels) from None
    return params, problem


def bench_specimen(edge_voxels: int, device: str, steps: int, repeats: int, warmup: int = 4,
                   settings: BenchSettings = BenchSettings()) -> dict:
    """Time the specimen of this edge [voxels] on one device; returns one entry of the results'
    ``specimens``."""
    params, problem = specimen_problem(edge_voxels, device, settings.formulation)
    described = SPECIMEN.describe(params, problem)
    rigid = int((problem.resolved_body_id >= 0).sum())
    row = bench_problem(problem, problem.time_step_cfl, wp.get_device(device), steps, repeats, warmup, settings)
    return {"particles": row["particles"],
            "specimen": f"{edge_voxels}^3 voxels",
            "edge_voxels": edge_voxels,
            "voxel_size": VOXEL_SIZE,
            "bodies": described["bodies"],
            "rigid_particles": rigid,
            "particles_by_material": described["particles_by_material"],
            "porosity": described["porosity"],
            "grip_layers": described["grip_layers"],
            "grain_radius_range": list(grain_radii(edge_voxels)),
            "seed": params.microstructure.seed,
            "support_over_dx": problem.numerics.support_radius / problem.spacing,
            "time_step": problem.time_step_cfl,
            **row,
            "particle_order": "cell"}  # the scenario's numbering, whatever --particle-order gives the bars

