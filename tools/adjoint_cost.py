"""What one gradient of warpsph.calibration.adjoint costs: bytes per checkpoint, the peak memory held, and
the gradient's wall time against a forward run of the same differentiable passes.

    python tools/adjoint_cost.py bar151 [--device cpu] [--steps N] [--checkpoint-every K] --json FILE
    python tools/adjoint_cost.py specimen [--edge-voxels 24] ...

bar151: the default 151 bar (151 x 9 x 9), its centre's (strain, stress, damage) against its own
centre.csv made 1% larger, every step. specimen: a box with an elastic inclusion in a damageable
matrix (--generate inclusion, an elastic quartz inclusion: no rigid body), pulled, the middle slab's
mean strain and damage against 1e-4 and 0. Memory: the run's own count (checkpoints plus one recomputed segment,
AdjointRun.stats) and what the process or the card took beyond the forward run (the CPU's peak
resident set; on CUDA, Warp's memory pool high-water mark).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import warp as wp

from warpsph.io import flags
from warpsph.core import scenario as scenarios
from warpsph.calibration.adjoint import AdjointRun, Parameter, Target, column_weights
from warpsph.parallel.driver import simulate
from warpsph.core.model import Model
from warpsph.io.provenance import host_cpu
from warpsph.core.recorders import GroupHistory
from warpsph.core.runner import Simulation


def bar_case(device: str, steps: int | None, every: int) -> tuple[AdjointRun, dict]:
    scenario = scenarios.get("bar")
    params = flags.parse(scenario.Parameters, ["--particles", "151", "--velocity", "100"])
    reference = simulate(scenario, params, device)
    history = reference.recorder(GroupHistory)
    steps = steps or reference.sim.steps
    rows = history.rows(reference.sim.step)[: steps + 1].astype(np.float64) * 1.01
    target = Target(history.members.numpy().astype(np.int64), 0, np.arange(steps + 1), rows,
                    column_weights(rows, np.ones(3), steps + 1))
    model = reference.model
    parameters = [Parameter(k, "bar") for k in ("initial-failure-strain", "critical-failure-strain", "youngs-modulus")]
    run = AdjointRun(model, steps, reference.sim.dt, target, parameters, every)
    return run, {"case": "bar 151 x 9 x 9, v = 100 m/s", "values": [0.022, 0.060, 70.8e9]}


def specimen_case(device: str, steps: int | None, edge: int, every: int) -> tuple[AdjointRun, dict]:
    scenario = scenarios.get("specimen")
    argv = ["--generate", "inclusion", "--edge-voxels", str(edge), "--inclusion-kind", "elastic",
            "--inclusion-youngs-modulus", "94.5e9", "--inclusion-poisson-ratio", "0.074", "--inclusion-density", "2650"]
    params = flags.parse(scenario.Parameters, argv)
    problem = scenario.build(params)
    model = Model.from_problem(problem, device)
    sim = Simulation(model, problem.end_time, problem.frames, problem.resolved_speed_limit)
    steps = steps or min(sim.steps, 300)
    x = model.reference_positions.numpy()[:, 0]
    middle = np.flatnonzero(np.abs(x - x.mean()) < 1.5 * model.spacing)
    values = np.zeros((steps + 1, 3))
    values[:, 0] = 1e-4  # a strain the slab does not have: a misfit whose gradient is not zero
    target = Target(middle, 0, np.arange(steps + 1), values, np.array([1e8, 0.0, 1.0]) / (steps + 1))
    matrix = next(name for name, m in model.material_table.items() if m.damage_model != "none")
    parameters = [Parameter(k, matrix) for k in ("initial-failure-strain", "critical-failure-strain", "youngs-modulus")]
    run = AdjointRun(model, steps, sim.dt, target, parameters, every)
    m = model.material_table[matrix]
    return run, {"case": f"specimen {edge}^3, elastic inclusion in a damageable matrix ({' '.join(argv)})",
                 "values": [m.initial_failure_strain, m.critical_failure_strain, m.youngs_modulus]}


def peak_memory(device) -> float:
    """Bytes: the CPU process's peak resident set, or Warp's CUDA memory pool high-water mark."""
    if wp.get_device(device).is_cuda:
        return float(wp.get_mempool_used_mem_high(device))
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024.0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("case", choices=("bar151", "specimen"))
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--steps", type=int, default=None, help="steps of the run (default: bar the whole run, "
                        "specimen 300)")
    parser.add_argument("--edge-voxels", type=int, default=24)
    parser.add_argument("--checkpoint-every", type=int, default=50)
    parser.add_argument("--json", type=Path, required=True)
    args = parser.parse_args(argv)
    wp.init()
    if args.case == "bar151":
        run, info = bar_case(args.device, args.steps, args.checkpoint_every)
    else:
        run, info = specimen_case(args.device, args.steps, args.edge_voxels, args.checkpoint_every)
    values = info.pop("values")
    run.misfit(values)  # compiles the differentiable passes' forward
    started = time.perf_counter()
    run.misfit(values)
    forward_s = time.perf_counter() - started
    before = peak_memory(args.device)
    misfit, gradient = run.gradient(values)
    after = peak_memory(args.device)
    stats = dict(run.stats)
    started = time.perf_counter()
    run.gradient(values)  # again, compiled: the time that counts
    gradient_s = time.perf_counter() - started
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    record = {
        **info, "particles": run.model.particle_count, "steps": run.steps, "checkpoint_every": run.checkpoint_every,
        "checkpoints": stats["checkpoints"], "bytes_per_checkpoint": stats["bytes_per_checkpoint"],
        "peak_bytes_held_by_the_run": stats["peak_bytes_held"],
        "peak_memory_growth_bytes": after - before,
        "peak_memory_measure": "CUDA mempool high-water" if wp.get_device(args.device).is_cuda else "CPU max RSS",
        "forward_s": forward_s, "gradient_s": gradient_s, "gradient_over_forward": gradient_s / forward_s,
        "backward_over_forward": (gradient_s - forward_s) / forward_s,
        "misfit": misfit, "gradient": gradient.tolist(),
        "device": str(wp.get_device(args.device)), "device_name": wp.get_device(args.device).name,
        "host_cpu": host_cpu(), "warp_version": wp.config.version, "commit": commit,
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(record, indent=2) + "\n")
    print(json.dumps(record, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
