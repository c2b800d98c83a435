"""Ghost exchange of a decomposed run (issue 17): after each pass, every rank sends the fields of
its particles that other ranks hold as ghosts, and overwrites its own ghosts' with what their
owners send. The passes only gather, so the halo flows one way and nothing is summed back.

Every pass runs over a rank's own particles and its ghosts alike: a ghost's own sums miss the
neighbours beyond the halo, so what it computes is wrong, and each round overwrites exactly what
the next passes read of the ghosts before they read it (ROUNDS). Host-staged: on the CPU device a
Warp array's numpy view is its memory, so packing and unpacking are numpy gathers and scatters
and the transport is MPI's (mpi4py); a CUDA device would pack on the card and send over NCCL.
"""

from __future__ import annotations

import numpy as np

ROUNDS = {
    # the momentum pass's and the next kinematics pass's x, u, v of the ghosts
    "integration": (("state", "positions"), ("state", "displacements"), ("state", "velocities")),
    # the new densities and Shepard sums give the ghosts' volumes and neighbour shares
    # (kinematics.compute_volumes runs over all particles); the damage pass reads eps_eq
    "kinematics": (("state", "densities"), ("fields", "shepard_sum"), ("fields", "equivalent_strain")),
    # with rigid bodies: the deformable ghosts' stresses, which a rigid particle's extrapolation
    # averages (kernels.bodies.extrapolate_rigid_stress) before the damage round sends its sigma L
    "stresses": (("fields", "stress_cauchy"), ("fields", "stress_pk1")),
    # the next step's damage (its old damage), momentum (F, sigma L, E(D)/E0) passes
    "damage": (("state", "damage"), ("fields", "remaining_stiffness"), ("fields", "stress_correction"),
               ("fields", "deformation_gradient")),
}
"""Each round's fields: what the passes after it read of a neighbour j, and nothing more."""


class HaloExchange:
    """One rank's rounds over a communicator with ``alltoall(list) -> list`` (mpi4py's, or any
    object with the same call), for a layout of warpsph.decomposition."""

    def __init__(self, comm, layout):
        self.comm, self.layout = comm, layout
        self.size = comm.Get_size()
        self.rounds = 0
        """Rounds exchanged so far."""
        self.bytes_sent = 0
        """Bytes this rank has sent so far."""

    def exchange(self, name: str, state, fields, previous=None) -> None:
        """Round ``name`` of ROUNDS for one evaluated state (``previous``: the step's starting
        state, which a migrating exchange re-cuts too)."""
        arrays = [getattr(state if where == "state" else fields, field) for where, field in ROUNDS[name]]
        views = [array.numpy() if array.device.is_cpu else array.numpy().copy() for array in arrays]
        outgoing = [None] * self.size
        for rank, local in self.layout.send.items():
            outgoing[rank] = [view[local] for view in views]
            self.bytes_sent += sum(part.nbytes for part in outgoing[rank])
        incoming = self.comm.alltoall(outgoing)
        for source, slots in self.layout.receive.items():
            for view, values in zip(views, incoming[source]):
                view[slots] = values
        for array, view in zip(arrays, views):
            if not array.device.is_cpu:
                array.assign(view)
        self.rounds += 1


def gather_to_root(comm, layout, arrays: dict, total: int) -> dict | None:
    """The owned rows of each named array, by global index, on rank 0 (None elsewhere)."""
    slots = layout.owned_slots
    mine = {name: np.asarray(values)[slots] for name, values in arrays.items()}
    parts = comm.gather((layout.owned, mine), root=0)
    if comm.Get_rank() != 0:
        return None
    result = {}
    for name, values in mine.items():
        whole = np.zeros((total,) + values.shape[1:], values.dtype)
        for owned, theirs in parts:
            whole[owned] = theirs[name]
        result[name] = whole
    return result
