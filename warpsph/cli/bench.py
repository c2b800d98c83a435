"""warpsph bench: the full step's time per phase, of bars or grain specimens."""

from __future__ import annotations

from warpsph.cli.common import resolve_device
from warpsph.io.flags import EXIT_OK, UsageError
from warpsph.io.params import ParameterError


def run(args) -> int:
    import warp as wp

    from warpsph.studies.bench import BenchSettings, default_sizes, run_bench, write_bench
    from warpsph.core.neighbours import TABLE_SKIN

    device = resolve_device(args.device)
    edges = args.specimen_voxels or []
    sizes = args.particles_total or ([] if edges or args.default_bar else default_sizes(wp.get_device(device)))
    settings = BenchSettings(formulation=args.formulation, particle_order=args.particle_order,
                             neighbour_search=args.neighbour_search,
                             table_skin=TABLE_SKIN if args.table_skin is None else args.table_skin,
                             cuda_graph=args.cuda_graph, max_registers=args.max_registers,
                             block_dim=args.block_dim, keep_subnormals=args.keep_subnormals,
                             fast_math=None if args.fast_math is None else
                             tuple(name for name in args.fast_math if name != "none"))
    try:
        time_specimen = None
        if edges:
            from warpsph.studies.bench_specimen import bench_specimen as time_specimen
            from warpsph.studies.bench_specimen import specimen_parameters

            for edge in edges:  # every edge checked before any size is timed
                specimen_parameters(edge, args.formulation)
        document = run_bench(device, sizes, args.h_over_dx, args.steps, args.repeats,
                             log=lambda msg: print(msg, flush=True), settings=settings, specimen_voxels=edges,
                             time_specimen=time_specimen)
    except ParameterError as error:
        if error.name != "specimen_voxels":
            raise
        # an edge the scenario refuses or cannot pack, or a specimen too large for the device
        raise UsageError(f"--specimen-voxels must be {error.allowed} (got {error.value!r})")
    if args.default_bar:
        document["default_bar"] = time_default_bar(device, args.repeats, log=lambda msg: print(msg, flush=True))
    if args.json:
        print(write_bench(document, args.json))
    return EXIT_OK


def time_default_bar(device: str, repeats: int, log=print) -> dict:
    """The default bar's whole run (``warpsph scenario bar`` in a process of its own, frames and
    records written to a scratch directory) ``repeats`` times after one that compiles the kernels: each run's loop wall
    time from its run.json, their median, and per step. A small run's step is bound by what the host
    does around the kernels (launches, reads, frames), which the step benchmark leaves out."""
    import json
    import statistics
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    walls, record = [], {}
    with tempfile.TemporaryDirectory() as scratch:
        for k in range(repeats + 1):  # each its own process, as a user runs it
            out = Path(scratch) / f"bar{k}"
            run = subprocess.run([sys.executable, "-m", "warpsph", "scenario", "bar", "--device", device, "--quiet",
                                  "--out", str(out)], capture_output=True, text=True)
            if run.returncode != 0:
                raise RuntimeError(f"the default bar failed:\n{run.stderr[-2000:]}")
            record = json.loads((out / "run.json").read_text())
            if k > 0:  # the first run compiles the kernels
                walls.append(record["loop_wall_time_s"])
    steps = record["derived"]["steps"]
    median = statistics.median(walls) if walls else float("nan")
    row = {"particles": record["derived"]["particles_total"], "steps": steps, "frames": len(record["frames"]),
           "loop_wall_time_s": walls, "median_loop_wall_time_s": median, "time_per_step_s": median / steps}
    log(f"default bar: {row['particles']} particles, {steps} steps, {row['frames']} frames: loop {median:.3f} s "
        f"(median of {len(walls)}), {row['time_per_step_s'] * 1e3:.3f} ms a step")
    return row
