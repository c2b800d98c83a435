"""A free bar, stretched, bent and drifting, decomposed over the ranks of an MPI job (tests/test_mpi.py):

    mpiexec -hosts localhost -n P python -m mpi4py tests/mpi_free.py OUT.npz [rigid]

Rank 0 writes OUT.npz: the end velocities and positions by global index, the cuts made,
whether the ranks' own particles partitioned the body after every cut (none lost, none twice),
the rigid body's motion and how many ranks owned a piece of it at the start.
"""

import sys

import numpy as np

from warpsph.parallel.distributed import BODY_ARRAYS, RankRun

STEPS = 60


RIGID_STATIONS = 7
"""With a rigid body: the bar's stations from the centre this many towards x < 0, a block whose
end the cut of 2 and 4 ranks runs beside (so rigid particles have deformable ghosts next to them)."""


def free_bar(rigid: bool = False):
    """(problem, initial velocities) of tests/test_conservation.py's free bar (81 x 3 x 3, support
    2h); ``rigid``: its centre block a rigid body (a quartz grain), which the bend turns."""
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
    from conftest import stretch_and_bend

    from warpsph.io.params import Material, Numerics
    from warpsph.core.problem import Problem
    from warpsph.scenarios.bar import BarParameters, build_geometry

    setup = BarParameters(particles=81, layers=3, velocity=0.0, numerics=Numerics(kernel_support="2h"))
    setup.validate()
    x = build_geometry(setup).positions
    n = len(x)
    station = np.round(x[:, 0] / setup.spacing)
    body = np.where((station <= 0) & (station > -RIGID_STATIONS), 0, -1) if rigid else None
    materials = {"body": setup.material, "grain": Material(kind="rigid", density=2650.0)}
    problem = Problem(positions=np.asarray(x, np.float64), volumes=np.full(n, setup.spacing**3),
                      material_id=np.zeros(n, np.int32) if body is None else (body == 0).astype(np.int32),
                      materials=materials, spacing=setup.spacing, numerics=setup.numerics,
                      end_time=STEPS * setup.time_step_cfl * (1 - 1e-9), frames=1, body_id=body)
    v0 = stretch_and_bend(x, setup.half_length, setup.length, setup.material)
    if rigid:  # the grain starts at rest, as a body's motion does; the matrix around it pushes it
        v0[body == 0] = 0.0
    return problem, v0


def main() -> None:
    from mpi4py import MPI  # here, not at import: the tests import this module's constants in-process

    comm = MPI.COMM_WORLD
    problem, v0 = free_bar(rigid=sys.argv[2:] == ["rigid"])
    run = RankRun(problem, comm, "cpu", velocities=v0)
    rigid = problem.body_id is not None
    body_owners = sum(comm.allgather(int(rigid and np.any(problem.body_id[run.layout.owned] == 0))))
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
        motion = {name: getattr(run.state, name).numpy() for name in BODY_ARRAYS}
        np.savez(sys.argv[1], velocities=velocities, positions=positions, cuts=cuts, partitioned=partitioned,
                 steps=run.step, body_owners=body_owners, **motion)


if __name__ == "__main__":
    main()
