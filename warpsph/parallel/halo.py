"""Ghost exchange of a decomposed run: after each pass, every rank sends the fields of
its particles that other ranks hold as ghosts, and overwrites its own ghosts' with what their
owners send. The passes only gather, so the halo flows one way and nothing is summed back.

Every pass runs over a rank's own particles and its ghosts alike: a ghost's own sums miss the
neighbours beyond the halo, so what it computes is wrong, and each round overwrites exactly what
the next passes read of the ghosts before they read it (ROUNDS). The rows a rank sends are packed
on its device into one contiguous buffer per field and destination (kernels.decomposition), and
the ghosts' rows unpacked from what arrives, so only the halo's bytes move. The transport moves
the buffers: through the host and MPI (HostStaged, mpi4py; the CPU device's arrays are host
memory already), or between GPUs over NCCL (warpsph.parallel.nccl_transport).
"""

from __future__ import annotations

import numpy as np
import warp as wp

import warpsph.kernels.decomposition as decomposition

ROUNDS = {
    # the momentum pass's and the next kinematics pass's x, u, v of the ghosts
    "integration": (("state", "positions"), ("state", "displacements"), ("state", "velocities")),
    # where materials meet: the ghosts' one-sided gradients, which the kinematics pass extrapolates
    "interfaces": (("fields", "one_sided_gradient"),),
    # the new densities and Shepard sums give the ghosts' volumes and neighbour shares
    # (kinematics.compute_volumes runs over all particles); the damage pass reads eps_eq
    "kinematics": (("state", "densities"), ("fields", "shepard_sum"), ("fields", "equivalent_strain")),
    # with rigid bodies: the deformable ghosts' stresses and damage, which a rigid particle's
    # stress (kernels.bodies.extrapolate_rigid_stress) reads before the damage round sends its sigma L
    "stresses": (("fields", "stress_cauchy"), ("fields", "stress_pk1"), ("state", "damage")),
    # with eq. (8b): the ghosts' own stresses, which the smoothing averages
    "local_stresses": (("fields", "local_stress_cauchy"), ("fields", "local_stress_pk1")),
    # the next step's damage (its old damage), momentum (F, sigma L, E(D)/E0) passes
    "damage": (("state", "damage"), ("fields", "remaining_stiffness"), ("fields", "stress_correction"),
               ("fields", "deformation_gradient")),
}
"""Each round's fields: what the passes after it read of a neighbour j, and nothing more (in
the variational momentum form: rounds_for adds what the others read)."""


def rounds_for(numerics) -> dict:
    """ROUNDS for a run's numerics: the momentum forms other than the variational one read the
    Cauchy stress sigma_j of each neighbour, which the damage round then sends too."""
    rounds = dict(ROUNDS)
    if numerics.momentum_form != "variational":
        rounds["damage"] = (*ROUNDS["damage"], ("fields", "stress_cauchy"))
    return rounds


class HostStaged:
    """Buffers through the host, exchanged by MPI (mpi4py's pickled alltoall, whose numpy
    buffers travel out of band): the transport of the CPU device, and of CUDA devices where
    no NCCL is at hand (MPI wheels are not CUDA-aware, so device pointers never reach MPI)."""

    name = "mpi"

    def __init__(self, comm):
        self.comm = comm

    def exchange(self, outgoing: dict, incoming: dict) -> None:
        """``outgoing``: rank -> the buffers (device arrays) to send it; ``incoming``: rank -> the
        buffers to fill from it, in the same order on both sides."""
        parcels = [None] * self.comm.Get_size()
        for rank, buffers in outgoing.items():
            parcels[rank] = [buffer.numpy() for buffer in buffers]
        arrived = self.comm.alltoall(parcels)
        for rank, buffers in incoming.items():
            for buffer, values in zip(buffers, arrived[rank]):
                buffer.assign(values)


class HaloExchange:
    """One rank's rounds over a communicator with ``alltoall(list) -> list`` (mpi4py's, or any
    object with the same call), for a layout of warpsph.parallel.decomposition; ``transport``: what
    moves the packed buffers (default HostStaged over comm)."""

    def __init__(self, comm, layout, transport=None, rounds: dict | None = None):
        """``rounds``: each round's fields (default ROUNDS; rounds_for gives a run's)."""
        self.comm = comm
        self.round_fields = ROUNDS if rounds is None else rounds
        self.size = comm.Get_size()
        self.transport = HostStaged(comm) if transport is None else transport
        self.layout = layout
        self.rounds = 0
        """Rounds exchanged so far."""
        self.bytes_sent = 0
        """Bytes this rank has sent so far."""

    @property
    def layout(self):
        return self._layout

    @layout.setter
    def layout(self, layout) -> None:  # a new cut: new slots, new buffers
        self._layout = layout
        self._slots = self._buffers = None

    def _device_slots(self, device):
        """The layout's send and receive slots as int32 arrays on ``device`` (made once a cut)."""
        if self._slots is None:
            def on_device(slots):
                return {rank: wp.array(np.asarray(s, np.int32), dtype=wp.int32, device=device)
                        for rank, s in slots.items()}

            self._slots = on_device(self.layout.send), on_device(self.layout.receive)
            self._buffers = {}
        return self._slots

    def exchange(self, name: str, state, fields, previous=None) -> None:
        """Round ``name`` for one evaluated state (``previous``: the step's starting
        state, which a migrating exchange re-cuts too)."""
        arrays = [getattr(state if where == "state" else fields, field) for where, field in self.round_fields[name]]
        device = arrays[0].device
        send, receive = self._device_slots(device)
        if name not in self._buffers:
            self._buffers[name] = (
                {rank: [wp.empty(slots.shape[0], dtype=a.dtype, device=device) for a in arrays]
                 for rank, slots in send.items()},
                {rank: [wp.empty(slots.shape[0], dtype=a.dtype, device=device) for a in arrays]
                 for rank, slots in receive.items()})
        outgoing, incoming = self._buffers[name]
        for rank, slots in send.items():
            for array, buffer in zip(arrays, outgoing[rank]):
                wp.launch(decomposition.pack_rows, dim=slots.shape[0], device=device, inputs=[array, slots],
                          outputs=[buffer])
                self.bytes_sent += buffer.capacity
        self.transport.exchange(outgoing, incoming)
        for rank, slots in receive.items():
            for array, buffer in zip(arrays, incoming[rank]):
                wp.launch(decomposition.unpack_rows, dim=slots.shape[0], device=device, inputs=[buffer, slots],
                          outputs=[array])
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
