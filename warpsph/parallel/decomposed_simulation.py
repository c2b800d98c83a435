"""A decomposed run behind the interface of warpsph.core.runner.Simulation, so that ``mpiexec -n P
warpsph scenario NAME ...`` runs through the normal driver, time loop and recorders.

Every rank advances its block (warpsph.parallel.distributed.RankRun). After each step rank 0 gathers from
every rank's own particles what the scenario's recorders read (the VTU series, the energy
balance, its own histories and profiles), and they read it on rank 0 as they read a single
domain's; the other ranks record nothing and write nothing. A recorder says what it reads
(warpsph.core.recorders.Reads): between its samples the energy balance reads only the held
particles, a group history its group, the specimen's response its grips. A frame, a checkpoint
and the guard's failure gather the whole body, and so does every step of a recorder that does
not say (the bar's profiles): right for a bar, and O(particles) a step where a recorder needs it.
"""

from __future__ import annotations

import functools
import os

import numpy as np
import warp as wp

import warpsph.kernels.decomposition as decomposition
from warpsph.parallel.distributed import BODY_ARRAYS, RankRun
from warpsph.core.model import Fields, Model
from warpsph.parallel.nccl_transport import transport_for
from warpsph.io.params import plan_steps
from warpsph.core.solver import InstabilityError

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


def _field_names(fields) -> list[str]:
    """The per-particle arrays of ``fields``: not the one-row stand-ins of the arrays a model does
    not use (warpsph.core.solver.Solver._with_options)."""
    rows = fields.volumes.shape[0]
    return [name for name, array in vars(fields).items() if isinstance(array, wp.array) and array.shape[0] == rows]


def _all_names(fields) -> list[str]:
    """"state.NAME" and "fields.NAME" of every particle array a gather of the whole body takes."""
    return [f"state.{n}" for n in _STATE_NAMES] + [f"fields.{n}" for n in _field_names(fields)]


def _named(state, fields, name: str):
    """The array "state.NAME" or "fields.NAME"."""
    where, field = name.split(".")
    return getattr(state if where == "state" else fields, field)


def _take(array, slots) -> np.ndarray:
    """array[slots] on the host (slots: a device int32 array), packed on the device first."""
    rows = wp.empty(slots.shape[0], dtype=array.dtype, device=array.device)
    wp.launch(decomposition.pack_rows, dim=slots.shape[0], device=array.device, inputs=[array, slots], outputs=[rows])
    return rows.numpy()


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
        for name in _field_names(self.rank_run.fields):  # what only some runs hold (eq. 8b's own stresses)
            if getattr(self.fields, name) is None:
                setattr(self.fields, name, wp.zeros(model.particle_count, dtype=getattr(self.rank_run.fields, name).dtype,
                                                    device=model.device))
        self.steps, self.dt = plan_steps(problem.end_time, problem.time_step_cfl)
        self.frame_steps = {round(k * self.steps / frames) for k in range(frames + 1)}
        self.speed_limit = speed_limit
        self.step = self.rank_run.step
        self.converged_at = None
        self.readers = None
        """Rank 0's recorders (set by the driver): a step gathers only what their ``reads`` name
        (every particle at a frame); None: everything every step."""
        self._members = {}
        """Members sets of the recorders' Reads by key, on every rank (rank 0 sends each once)."""
        self._rows, self._rows_layout = {}, None
        """Members key -> the slots and global indices of this rank's own members of the set,
        for the cut ``_rows_layout``."""
        self.gathers = {"whole_body": 0, "rows_read": 0}
        """Steps (and checkpoints) that gathered the whole body, and those that gathered only the
        rows the recorders read."""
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
        self.gathers["whole_body"] += 1
        run = self.rank_run
        slots = run.layout.owned_slots
        mine = {name: _named(run.state, run.fields, name).numpy()[slots] for name in _all_names(run.fields)}
        parts = self.comm.gather((run.layout.owned, mine), root=0)
        self.state.time = run.state.time
        if not self.root:
            return
        for name in BODY_ARRAYS:  # every rank's, alike
            getattr(self.state, name).assign(getattr(run.state, name))
        self.model.bodies.force.assign(run.model.bodies.force)
        self.model.bodies.torque.assign(run.model.bodies.torque)
        for key in mine:
            target = _named(self.state, self.fields, key)
            whole = np.empty_like(target.numpy())
            for owned, theirs in parts:
                whole[owned] = theirs[key]
            target.assign(whole)

    def _plan(self):
        """What this step gathers, the same on every rank (rank 0 decides): None for everything,
        else ([(array names or None, members key or None)], the members sets new this step)."""
        plan = None
        if self.root and self.readers is not None and self.step not in self.frame_steps:
            reads = [r for recorder in self.readers for r in recorder.reads(self.step, self.steps)]
            if not any(r.arrays is None and r.members is None for r in reads):
                plan = ([(r.arrays, None if r.members is None else r.key) for r in reads],
                        {r.key: r.members for r in reads if r.members is not None and r.key not in self._members})
        return self.comm.bcast(plan, root=0)

    def _own_rows(self, key):
        """(local slots, global indices) of this rank's own particles in members set ``key``
        (None: all its own), found once a cut."""
        layout = self.rank_run.layout
        if layout is not self._rows_layout:  # a new cut: the old cut's rows go
            self._rows, self._rows_layout = {}, layout
        if key not in self._rows:
            slots, owned = layout.owned_slots, layout.owned
            if key is not None:
                mine = np.isin(owned, self._members[key])
                slots, owned = slots[mine], owned[mine]
            device = self.rank_run.model.device
            self._rows[key] = (wp.array(slots.astype(np.int32), dtype=wp.int32, device=device), owned)
        return self._rows[key]

    def _gather_rows(self, plan) -> None:
        """The rows of the arrays a step's recorders read, on rank 0 (the rest as they were)."""
        entries, new = plan
        self._members.update(new)
        run = self.rank_run
        parts = []
        for names, key in entries:
            slots, owned = self._own_rows(key)
            parts.append((owned, {name: _take(_named(run.state, run.fields, name), slots)
                                  for name in names or _all_names(run.fields)}))
        gathered = self.comm.gather(parts, root=0)
        self.state.time = run.state.time
        if not self.root:
            return
        for name in BODY_ARRAYS:
            getattr(self.state, name).assign(getattr(run.state, name))
        for rank_parts in gathered:
            for owned, values in rank_parts:
                if owned.size:
                    rows = wp.array(owned.astype(np.int32), dtype=wp.int32, device=self.model.device)
                    for name, part in values.items():
                        target = _named(self.state, self.fields, name)
                        wp.launch(decomposition.unpack_rows, dim=owned.size, device=self.model.device,
                                  inputs=[wp.array(part, dtype=target.dtype, device=target.device), rows],
                                  outputs=[target])

    def advance(self) -> None:
        self.rank_run.advance()
        self.step = self.rank_run.step
        self.state, self.spare = self.spare, self.state  # the previous state, as a Simulation keeps it
        plan = self._plan()
        if plan is None:
            self._gather()
        else:
            self._gather_rows(plan)
            self.gathers["rows_read"] += 1

    def after_recorders(self) -> None:
        """Rank 0's recorders' verdict (a relaxed run at rest: converged_at) on every rank."""
        self.converged_at = self.comm.bcast(self.converged_at, root=0)

    def check(self) -> None:
        try:
            self.rank_run.check(self.speed_limit)
        except InstabilityError:
            self._gather()  # what the run's end reports is the state it failed in
            raise

    def snapshot(self) -> dict | None:
        """The whole body's checkpoint, on rank 0 (None elsewhere; every rank calls it): the
        state, the step before's densities and damage, and where the tables were filled, from
        which any rank count resumes where this run was (RankRun)."""
        run = self.rank_run
        self._gather()  # a step may have gathered only what its recorders read
        slots = run.layout.owned_slots
        mine = (run.solver.search.filled_at().numpy()[slots], run.spare.densities.numpy()[slots],
                run.spare.damage.numpy()[slots])
        parts = self.comm.gather((run.layout.owned, mine), root=0)
        if not self.root:
            return None
        filled_at = np.zeros((self.model.particle_count, 3), np.float32)
        previous_densities = np.zeros(self.model.particle_count, np.float32)
        previous_damage = np.zeros(self.model.particle_count, np.float32)
        for owned, (filled, densities, damage) in parts:
            filled_at[owned], previous_densities[owned], previous_damage[owned] = filled, densities, damage
        arrays = {name: getattr(self.state, name).numpy() for name in (*_STATE_NAMES, *BODY_ARRAYS)}
        arrays.update(previous_densities=previous_densities, previous_damage=previous_damage,
                      time=np.float64(self.state.time), step=np.int64(self.step),
                      initial_neighbour_count=self.initial_neighbour_count, neighbour_table_filled_at=filled_at,
                      ranks=np.int64(self.comm.Get_size()))
        return arrays
