"""A decomposed run behind the interface of warpsph.runner.Simulation, so that ``mpiexec -n P
warpsph scenario NAME ...`` runs through the normal driver, time loop and recorders (issue 17).

Every rank advances its block (warpsph.distributed.RankRun). After each step rank 0 gathers every
rank's own particles into one global state and set of fields, and the scenario's recorders (the
VTU series, the energy balance, its own histories and profiles) read those on rank 0 as they
read a single domain's; the other ranks record nothing and write nothing. The gather is every
particle to rank 0 every step: right for the sizes one node's CPUs or a few cards run, and the
place where recorders that reduce across ranks will come in for the large specimens.
"""

from __future__ import annotations

import functools
import os

import numpy as np
import warp as wp

from warpsph.distributed import BODY_ARRAYS, RankRun
from warpsph.model import Fields, Model
from warpsph.nccl_transport import transport_for
from warpsph.params import plan_steps

_STATE_NAMES = ("positions", "displacements", "velocities", "densities", "damage", "dissipation")


LAUNCHER_SIZES = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "SLURM_NTASKS", "MPI_LOCALNRANKS")
"""Variables in which mpiexec (MPICH's Hydra: PMI_SIZE; Open MPI), srun and others give the
job's size."""


@functools.cache
def world():
    """MPI's world communicator when this process is one of several ranks of an MPI job, else
    None. mpi4py is imported only where a launcher says the job has several ranks: a one-domain
    run never starts MPI (an MPI started in one process leaves variables that its children
    inherit, and a child that started MPI on them would be a job of one)."""
    sizes = []
    for name in LAUNCHER_SIZES:
        try:
            sizes.append(int(os.environ.get(name, "")))
        except ValueError:
            pass
    if not sizes or max(sizes) <= 1:
        return None
    from mpi4py import MPI

    return MPI.COMM_WORLD if MPI.COMM_WORLD.Get_size() > 1 else None


def rank_device(requested: str | None, resolved: str, comm) -> str:
    """A rank's device: one card a rank, the rank's index on its node, where the job asked for
    CUDA without naming a card (``requested`` None or ``cuda``, ``resolved`` a CUDA device);
    otherwise ``resolved`` as it is (an explicit cuda:K, or the CPU)."""
    if comm is None or requested not in (None, "cuda") or not resolved.startswith("cuda"):
        return resolved
    from mpi4py import MPI

    local = comm.Split_type(MPI.COMM_TYPE_SHARED).Get_rank()
    return f"cuda:{local % max(wp.get_cuda_device_count(), 1)}"


class DecomposedSimulation:
    """Simulation's interface over the ranks of comm: on rank 0, ``state``, ``spare`` (the step
    before) and ``fields`` are the whole body's (gathered), ``model`` the whole problem's."""

    def __init__(self, problem, model: Model, comm, frames: int, speed_limit: float, halo: float | None = None,
                 restart: dict | None = None):
        self.comm, self.root = comm, comm.Get_rank() == 0
        self.rank_run = RankRun(problem, comm, str(model.device), halo, restart=restart,
                                transport=transport_for(comm, str(model.device)))
        self.model = model
        self.state, self.spare = model.state(), model.state()
        self.fields = Fields(model.particle_count, model.device)
        self.steps, self.dt = plan_steps(problem.end_time, problem.time_step_cfl)
        self.frame_steps = {round(k * self.steps / frames) for k in range(frames + 1)}
        self.speed_limit = speed_limit
        self.step = self.rank_run.step
        self.converged_at = None
        self._gather()
        if restart is not None:
            self.spare.densities.assign(restart["previous_densities"])
            self.spare.damage.assign(restart["previous_damage"])
            self.initial_neighbour_count = np.asarray(restart["initial_neighbour_count"])
        elif self.root:
            self.initial_neighbour_count = self.fields.neighbour_count.numpy().copy()
        else:
            self.initial_neighbour_count = None

    @property
    def time(self) -> float:
        return self.rank_run.state.time

    def _gather(self) -> None:
        """The whole body's state and fields on rank 0, from every rank's own particles."""
        run = self.rank_run
        slots = run.layout.owned_slots
        mine = {f"state.{n}": getattr(run.state, n).numpy()[slots] for n in _STATE_NAMES}
        mine.update({f"fields.{n}": array.numpy()[slots] for n, array in vars(run.fields).items()
                     if isinstance(array, wp.array)})
        parts = self.comm.gather((run.layout.owned, mine), root=0)
        self.state.time = run.state.time
        if not self.root:
            return
        for name in BODY_ARRAYS:  # every rank's, alike
            getattr(self.state, name).assign(getattr(run.state, name))
        self.model.bodies.force.assign(run.model.bodies.force)
        self.model.bodies.torque.assign(run.model.bodies.torque)
        for key in mine:
            where, name = key.split(".")
            target = getattr(self.state if where == "state" else self.fields, name)
            whole = np.empty_like(target.numpy())
            for owned, theirs in parts:
                whole[owned] = theirs[key]
            target.assign(whole)

    def advance(self) -> None:
        self.rank_run.advance()
        self.step = self.rank_run.step
        self.state, self.spare = self.spare, self.state  # the previous state, as a Simulation keeps it
        self._gather()

    def check(self) -> None:
        self.rank_run.check(self.speed_limit)

    def snapshot(self) -> dict | None:
        """The whole body's checkpoint, on rank 0 (None elsewhere; every rank calls it): the
        state, the step before's densities and damage, and where the tables were filled, from
        which any rank count resumes where this run was (RankRun)."""
        run = self.rank_run
        slots = run.layout.owned_slots
        filled = self.comm.gather((run.layout.owned, run.solver.search.filled_at().numpy()[slots]), root=0)
        if not self.root:
            return None
        filled_at = np.zeros((self.model.particle_count, 3), np.float32)
        for owned, theirs in filled:
            filled_at[owned] = theirs
        arrays = {name: getattr(self.state, name).numpy() for name in (*_STATE_NAMES, *BODY_ARRAYS)}
        arrays.update(previous_densities=self.spare.densities.numpy(), previous_damage=self.spare.damage.numpy(),
                      time=np.float64(self.state.time), step=np.int64(self.step),
                      initial_neighbour_count=self.initial_neighbour_count, neighbour_table_filled_at=filled_at,
                      ranks=np.int64(self.comm.Get_size()))
        return arrays
