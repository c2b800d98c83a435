"""The generic run driver: any scenario (warpsph.core.scenario) from parameters to a run directory.

``run_scenario`` builds the problem, puts it on the device, writes run.json first with status
'running', runs the time loop with the VTU series, the energy balance and the scenario's own
recorders, and rewrites run.json at the end. ``resume_arguments`` reads an interrupted run's
directory back. ``simulate`` runs without writing files (tests, studies).

A run that goes unstable stops, keeps its frames, records the failure in run.json and raises
:class:`warpsph.core.solver.InstabilityError`.
"""

from __future__ import annotations

import json
import os
import time as wallclock
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from warpsph.core.model import Model
from warpsph.io.output import PvdSeries, write_json
from warpsph.io.params import as_record
from warpsph.io.provenance import host_cpu, source_commit
from warpsph.core.recorders import EnergyBalance, FrameSeries, GroupHistory
from warpsph.core.runner import Outcome, Simulation, run, time_step

CHECKPOINT_NAME = "checkpoint.npz"


@dataclass
class Run:
    """A finished (or stopped) run held in memory."""

    problem: object
    model: Model
    sim: Simulation
    outcome: Outcome
    recorders: list

    @property
    def failure(self):
        return self.outcome.failure

    def recorder(self, kind):
        """The first recorder of a class."""
        return next(r for r in self.recorders if isinstance(r, kind))


def standard_recorders(model: Model, sim: Simulation, series: PvdSeries | None, on_frame=None) -> list:
    """What every run records: the VTU series (or a callback per frame) and the energy balance."""
    return [FrameSeries(model, series, on_frame), EnergyBalance(model, sim.steps)]


def simulate(scenario, params, device, on_frame=None, problem=None) -> Run:
    """Run a scenario without writing files; params are validated first. problem: one the
    scenario built already (another particle numbering, say)."""
    params.validate()
    problem = problem if problem is not None else scenario.build(params)
    model = Model.from_problem(problem, device)
    sim = Simulation(model, problem.end_time, problem.frames, problem.resolved_speed_limit)
    recorders = standard_recorders(model, sim, None, on_frame) + scenario.recorders(params, problem, model, sim)
    outcome = run(sim, recorders)
    return Run(problem, model, sim, outcome, recorders)


def readable(value: float, unit: str) -> str:
    """A length [m] or a time [s] in the SI prefix that gives it one to three digits before the point
    (2e-6 m: '2 um'; 0.0015 m: '1.5 mm'; 1.98e-7 s: '198 ns')."""
    for factor, prefix in ((1.0, ""), (1e-3, "m"), (1e-6, "u"), (1e-9, "n"), (1e-12, "p")):
        if abs(value) >= factor or factor == 1e-12:
            return f"{value / factor:.4g} {prefix}{unit}"
    return f"{value:.4g} {unit}"


def headline(scenario, params, problem, model) -> str:
    """The log line that opens a run: the materials counted are those some particle is made of."""
    n = problem.numerics
    own = getattr(scenario, "headline", None)
    count = len(problem.present_materials)
    text = own(params, problem) if own is not None else (
        f"{scenario.name}: {problem.particle_count} particles of {count} material{'s' if count != 1 else ''}, "
        f"dx = {readable(problem.spacing, 'm')}, support = {readable(n.support_radius, 'm')}, "
        f"t_end = {readable(problem.end_time, 's')}, {problem.steps} steps, {n.formulation}")
    return f"{text}, device {model.device}"


def start_record(scenario, params, problem, model: Model, sim: Simulation, checkpoint_every: int,
                 restart: dict | None) -> dict:
    """run.json as it stands before the first step."""
    import warp as wp

    from warpsph import __version__

    dt_cfl, c_p = time_step(model)
    support = problem.numerics.support_radius
    record = {
        "warpsph_version": __version__,
        "source_commit": source_commit(),
        "scenario": scenario.name,
        "status": "running",
        "parameters": params.to_dict() if hasattr(params, "to_dict") else as_record(params),
        "derived": {
            "particles_total": problem.particle_count,
            "spacing": problem.spacing,
            "support_radius": support,
            "support_over_spacing": support / problem.spacing,
            "p_wave_speed": c_p,
            "time_step_cfl": dt_cfl,
            "steps_planned": sim.steps,
            "speed_limit": problem.resolved_speed_limit,
            "materials": list(problem.materials),
            # what the run used, which the parameters need not show (a phase file's table, the
            # support a specimen's --support-voxels sets)
            "material_table": {name: as_record(material) for name, material in problem.materials.items()},
            "numerics": as_record(problem.numerics),
            **scenario.describe(params, problem),
        },
        "device": str(model.device),
        "device_name": model.device.name,
        "host_cpu": host_cpu(),
        "host_cores": os.cpu_count(),
        "warp_version": wp.config.version,
        "checkpoint_every": checkpoint_every,
    }
    if restart is not None:
        record["resumed_from_step"] = int(restart["step"])
    return record


def finish_record(record: dict, problem, sim: Simulation, outcome: Outcome) -> None:
    """The entries every run adds at its end."""
    counts = sim.initial_neighbour_count
    record["status"] = outcome.status
    record["derived"].update({
        "time_step": sim.dt,
        "steps": sim.step,
        "neighbours_min": int(counts.min()),
        "neighbours_max": int(counts.max()),
        "neighbours_mean": float(counts.mean()),
    })
    record.update({
        "loop_wall_time_s": outcome.wall_time,
        "particle_steps_per_s": (problem.particle_count * outcome.steps_run / outcome.wall_time)
        if outcome.wall_time > 0 else None,
    })
    if outcome.failure is not None:
        f = outcome.failure
        record["failure"] = {"step": f.step, "time": f.time, "particle": f.particle, "quantity": f.quantity,
                             "message": str(f)}


def run_scenario(scenario, params, out_dir: Path, device, progress: bool = False, log=print,
                 checkpoint_every: int = 0, restart: dict | None = None, stop_requested=None, problem=None,
                 comm=None) -> dict:
    """Run a scenario into out_dir (an existing, writable directory); returns the run record.
    problem: the scenario's problem if already built (None: built here). comm: the ranks of an
    MPI job to decompose the run over (warpsph.parallel.decomposed_simulation); rank 0 records and writes,
    the others only compute."""
    started = wallclock.perf_counter()
    out_dir = Path(out_dir)
    problem = scenario.build(params) if problem is None else problem
    model = Model.from_problem(problem, device)
    root = comm is None or comm.Get_rank() == 0
    if comm is None:
        sim = Simulation(model, problem.end_time, problem.frames, problem.resolved_speed_limit, restart)
    else:
        from warpsph.parallel.decomposed_simulation import DecomposedSimulation

        sim = DecomposedSimulation(problem, model, comm, problem.frames, problem.resolved_speed_limit,
                                   restart=restart)
        if stop_requested is not None:  # a signal reaches the ranks at different steps: all stop at one
            from mpi4py import MPI

            asked = stop_requested
            stop_requested = lambda: bool(comm.allreduce(int(bool(asked())), op=MPI.MAX))  # noqa: E731
    record = start_record(scenario, params, problem, model, sim, checkpoint_every, restart)
    recorders = []
    if root:
        log(headline(scenario, params, problem, model) + (f", {comm.Get_size()} ranks" if comm else ""))
        if comm is not None:
            record["ranks"] = comm.Get_size()
        write_json(out_dir / "run.json", record)
        # a scenario of the protocol need not offer the choice: zlib, the frames' default, then
        compression = getattr(params, "frame_compression", "zlib")
        recorders = standard_recorders(model, sim, PvdSeries(out_dir, scenario.name, compression))
        recorders += scenario.recorders(params, problem, model, sim)
        if comm is not None:  # rank 0 gathers each step only what they read
            sim.readers = recorders
    for recorder in recorders:
        if isinstance(recorder, GroupHistory):
            recorder.out_dir = out_dir
        if restart is not None:
            recorder.restore(restart)
    outcome = run(sim, recorders, progress=progress and root, checkpoint_path=out_dir / CHECKPOINT_NAME,
                  checkpoint_every=checkpoint_every, stop_requested=stop_requested)
    if root:
        finish_record(record, problem, sim, outcome)
        if comm is not None:
            record["rank0_gathers"] = dict(sim.gathers)
        for recorder in recorders:
            recorder.finish(sim, outcome, record, out_dir)
        record["total_wall_time_s"] = wallclock.perf_counter() - started
        write_json(out_dir / "run.json", record)
    if outcome.failure is not None:
        raise outcome.failure
    return record


def load_checkpoint(out_dir: Path) -> dict:
    """The arrays of a run directory's checkpoint."""
    with np.load(Path(out_dir) / CHECKPOINT_NAME, allow_pickle=False) as data:
        return {name: data[name] for name in data.files}


def read_record(out_dir: Path) -> dict | None:
    """A run directory's run.json, or None if there is none to read."""
    try:
        return json.loads((Path(out_dir) / "run.json").read_text())
    except (OSError, ValueError):
        return None
