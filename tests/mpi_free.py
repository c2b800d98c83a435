"""A free bar, stretched, bent and drifting, decomposed over the ranks of an MPI job (tests/test_mpi.py):

    mpiexec -hosts localhost -n P python -m mpi4py tests/mpi_free.py OUT.npz

Rank 0 writes OUT.npz: the end velocities and positions by global index, the cuts made, and
whether the ranks' own particles partitioned the body after every cut (none lost, none twice).
"""

import sys

import numpy as np

from warpsph.distributed import RankRun

STEPS = 60


def free_bar():
    """(problem, initial velocities) of tests/test_conservation.py's free bar (81 x 3 x 3, support 2h)."""
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
    from conftest import stretch_and_bend

    from warpsph.params import Numerics
    from warpsph.problem import Problem
    from warpsph.scenarios.bar import BarParameters, build_geometry

    setup = BarParameters(particles=81, layers=3, velocity=0.0, numerics=Numerics(kernel_support="2h"))
    setup.validate()
    x = build_geometry(setup).positions
    n = len(x)
    problem = Problem(positions=np.asarray(x, np.float64), volumes=np.full(n, setup.spacing**3),
                      material_id=np.zeros(n, np.int32), materials={"body": setup.material}, spacing=setup.spacing,
                      numerics=setup.numerics, end_time=STEPS * setup.time_step_cfl * (1 - 1e-9), frames=1)
    return problem, stretch_and_bend(x, setup.half_length, setup.length, setup.material)


def main() -> None:
    from mpi4py import MPI  # here, not at import: the tests import this module's constants in-process

    comm = MPI.COMM_WORLD
    problem, v0 = free_bar()
    run = RankRun(problem, comm, "cpu", velocities=v0)
    partitioned, cuts = True, 0
    while run.step < run.steps:
        run.advance()
        if run.exchange.migrations != cuts:
            cuts = run.exchange.migrations
            owned = np.concatenate(comm.allgather(run.layout.owned))
            partitioned &= bool(np.array_equal(np.sort(owned), np.arange(problem.particle_count)))
    slots = run.layout.owned_slots
    parts = comm.gather((run.layout.owned, run.state.velocities.numpy()[slots], run.state.positions.numpy()[slots]),
                        root=0)
    if comm.Get_rank() == 0:
        velocities = np.zeros((problem.particle_count, 3), np.float32)
        positions = np.zeros_like(velocities)
        for owned, v, x in parts:
            velocities[owned], positions[owned] = v, x
        np.savez(sys.argv[1], velocities=velocities, positions=positions, cuts=cuts, partitioned=partitioned,
                 steps=run.step)


if __name__ == "__main__":
    main()
