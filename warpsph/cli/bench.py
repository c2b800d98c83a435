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
    sizes = args.particles_total or ([] if edges else default_sizes(wp.get_device(device)))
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
    if args.json:
        print(write_bench(document, args.json))
    return EXIT_OK
