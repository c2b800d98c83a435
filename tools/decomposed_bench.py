"""Time a decomposed run's steps and its ghost exchange, against the halo cost model of
docs/theory_parallel.md, "The halo's cost model" (docs/benchmarks.md, "One run over several ranks"):

    mpiexec -n P python -m mpi4py tools/decomposed_bench.py --edge-voxels E [--weak] \
        [--device cuda] [--steps S] [--repeats R] [--json FILE]

The body is `scenario specimen --generate box`: a cube of E^3 particles (1 um voxels) pulled by
its grips, every rank on its own device (cuda:local_rank where --device is cuda). With --weak
the cube's edge grows with the ranks, E P^(1/3), so that each rank holds about E^3 particles.
After warm-up steps (kernel loads, the first table fill), each repeat times S steps with the
device synchronised at both ends; the exchange rounds are timed inside them, each with its
device synchronised before and after (what a round costs including the wait it imposes).

Rank 0 prints and writes (--json) per rank: own particles, ghosts, the ghosts it sends, bytes
sent per step, ms per step (median over repeats) and the halo's ms per step; and the cost model's
ghost count for the block, prod_a (s_a + m_a w) - prod_a s_a, with s_a the block's edges and w
the halo width in spacings (and on a lattice, with floor(w) planes), and its bytes, the ghosts
sent times the bytes per ghost of the rounds.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

import numpy as np


def specimen_problem(edge_voxels: int):
    from warpsph.io import flags
    from warpsph.core import scenario as scenarios

    scenario = scenarios.get("specimen")
    params = flags.parse(scenario.Parameters, ["--generate", "box", "--edge-voxels", str(edge_voxels)])
    params.validate()
    return scenario.build(params)


def block_model(layout, positions: np.ndarray, spacing: float, width: float) -> float:
    """The cost model's ghost count of a block: its own particles' bounding box of edges s_a
    [spacings], grown by ``width`` [spacings] on each side where another rank's particles lie
    beyond it. The cost model's continuum count (docs/theory_parallel.md) takes width = w; on a lattice the ghosts
    are the
    planes strictly within w, floor(w) of them for a w that is not a whole number."""
    own = positions[layout.owned]
    lower, upper = own.min(axis=0), own.max(axis=0)
    body_lower, body_upper = positions.min(axis=0), positions.max(axis=0)
    edges = (upper - lower) / spacing + 1.0
    grown = edges + width * ((lower > body_lower + 0.5 * spacing).astype(float)
                             + (upper < body_upper - 0.5 * spacing).astype(float))
    return float(np.prod(grown) - np.prod(edges))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--edge-voxels", type=int, required=True)
    parser.add_argument("--weak", action="store_true", help="grow the cube with the ranks (E^3 particles a rank)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()

    import warp as wp
    from mpi4py import MPI

    from warpsph.parallel.decomposed_simulation import rank_device
    from warpsph.parallel.distributed import RankRun
    from warpsph.parallel.nccl_transport import transport_for

    wp.config.quiet = True
    wp.init()
    comm = MPI.COMM_WORLD
    ranks, me = comm.Get_size(), comm.Get_rank()
    device = rank_device(args.device if args.device == "cuda" else None, str(wp.get_device(args.device)),
                         comm if ranks > 1 else None)
    edge = int(round(args.edge_voxels * ranks ** (1.0 / 3.0))) if args.weak else args.edge_voxels
    problem = specimen_problem(edge)
    run = RankRun(problem, comm, device, transport=transport_for(comm, device))
    exchange = run.exchange
    halo_seconds = [0.0]
    plain = type(exchange).exchange

    def timed(name, state, fields, previous=None):
        wp.synchronize_device(device)
        start = time.perf_counter()
        plain(exchange, name, state, fields, previous)
        wp.synchronize_device(device)
        halo_seconds[0] += time.perf_counter() - start

    exchange.exchange = timed
    for _ in range(args.warmup):
        run.advance()
    step_ms, halo_ms = [], []
    sent_before = exchange.bytes_sent
    for _ in range(args.repeats):
        halo_seconds[0] = 0.0
        comm.Barrier()
        wp.synchronize_device(device)
        start = time.perf_counter()
        for _ in range(args.steps):
            run.advance()
        wp.synchronize_device(device)
        elapsed = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)  # the job waits for its slowest rank
        step_ms.append(1e3 * elapsed / args.steps)
        halo_ms.append(1e3 * halo_seconds[0] / args.steps)
    layout = run.layout
    state_fields = {**vars(run.state), **vars(run.fields)}
    rounds = ["integration", "kinematics", "damage"] + (["stresses"] if run.model.bodies.count else [])
    per_ghost = sum(state_fields[field].dtype._length_ * 4 if hasattr(state_fields[field].dtype, "_length_")
                    else 4 for name in rounds for _, field in exchange.round_fields[name])
    sent_ghosts = int(sum(len(s) for s in layout.send.values()))
    width = (problem.numerics.support_radius + run.solver.search.skin) / problem.spacing  # the skin is in metres
    mine = {"rank": me, "device": device, "own": int(layout.owned.size), "ghosts": int(layout.ghosts.size),
            "ghosts_sent": sent_ghosts,
            "bytes_sent_per_step": (exchange.bytes_sent - sent_before) / (args.steps * args.repeats),
            "ms_per_step": statistics.median(step_ms), "halo_ms_per_step": statistics.median(halo_ms),
            "model_ghosts": block_model(layout, problem.positions, problem.spacing, width),
            "model_ghosts_lattice": block_model(layout, problem.positions, problem.spacing, float(np.floor(width))),
            "model_bytes_per_step": sent_ghosts * per_ghost, "cuts_after_the_first": getattr(exchange, "migrations", 0)}
    table = comm.gather(mine, root=0)
    if me != 0:
        return
    result = {"ranks": ranks, "edge_voxels": edge, "particles": problem.particle_count, "weak": args.weak,
              "steps": args.steps, "repeats": args.repeats, "halo_width_spacings": width,
              "bytes_per_ghost_per_step": per_ghost, "transport": exchange.transport.name,
              "device_name": wp.get_device(device).name, "rank_table": table}
    from warpsph.io.provenance import host_cpu, source_commit

    result.update(source_commit=source_commit(), host_cpu=host_cpu(), host_cores=os.cpu_count(),
                  warp_version=wp.config.version)
    text = json.dumps(result, indent=1)
    print(text)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    sys.exit(main())
