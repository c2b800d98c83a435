"""Halo buffers between GPUs over NCCL, through nccl4py, NVIDIA's light binding: it
takes Warp arrays (their CUDA array interface) and Warp's stream, so a round's packing, transfer
and unpacking queue on one stream and the host never waits between them (warpsph.parallel.halo).

One GPU a rank: NCCL refuses two ranks on one card, so a job that puts two ranks on one GPU
stops here with a clear message (the MPI transport serves it). NVLink multicast stays off
(NCCL_NVLS_ENABLE=0 unless the job set it): the halo is point-to-point traffic, which NVLink
multicast does not serve, and its buffers would only take memory (docs/theory_parallel.md,
"Domain decomposition and the halo").

Chosen with WARPSPH_HALO_TRANSPORT=nccl; the MPI transport (warpsph.parallel.halo.HostStaged) stays the
default until this one has run on a machine of several GPUs (docs/benchmarks.md says where).
"""

from __future__ import annotations

import importlib
import os
import socket

import warp as wp

from warpsph.io.params import ParameterError

NCCL4PY_VERSION = "0.7.0"
"""The nccl4py release this module is written against (the ``nccl`` extra pins it)."""

TRANSPORTS = ("mpi", "nccl")
"""Values of WARPSPH_HALO_TRANSPORT."""


def transport_name(device: str) -> str:
    """The transport WARPSPH_HALO_TRANSPORT names (default mpi), checked, without a collective
    call, for a rank on ``device``: ParameterError for a name it does not know, NCCL off a GPU,
    or NCCL not installed."""
    name = os.environ.get("WARPSPH_HALO_TRANSPORT", "mpi")
    if name not in TRANSPORTS:
        raise ParameterError("WARPSPH_HALO_TRANSPORT", name, " or ".join(TRANSPORTS))
    if name == "nccl":
        if not wp.get_device(device).is_cuda:
            raise ParameterError("WARPSPH_HALO_TRANSPORT", name, f"mpi on the {device} device (NCCL moves GPU "
                                 "buffers)")
        try:
            importlib.import_module("nccl.core")
        except ImportError:
            raise ParameterError("WARPSPH_HALO_TRANSPORT", name, "mpi, or install the nccl extra "
                                 "(pip install 'warpsph[nccl]')") from None
    return name


def transport_for(comm, device: str):
    """The transport of transport_name for a rank of comm on ``device`` (None: warpsph.parallel.halo's
    default, MPI through the host); collective."""
    return NcclTransport(comm, device) if transport_name(device) == "nccl" else None


class NcclTransport:
    """Each rank's packed buffers sent to, and received from, its neighbours in one NCCL group."""

    name = "nccl"

    def __init__(self, comm, device):
        from nccl.core import Communicator, get_unique_id

        device = wp.get_device(device)
        cards = comm.allgather((socket.gethostname(), device.ordinal))
        if len(set(cards)) < len(cards):  # every rank sees the same list, so every rank stops
            raise ParameterError("WARPSPH_HALO_TRANSPORT", "nccl", "one GPU a rank (NCCL refuses two ranks on one "
                                 "card), or mpi")
        os.environ.setdefault("NCCL_NVLS_ENABLE", "0")
        unique_id = comm.bcast(get_unique_id() if comm.Get_rank() == 0 else None, root=0)
        with wp.ScopedDevice(device):  # NCCL binds its communicator to the current card
            self.nccl = Communicator.init(comm.Get_size(), comm.Get_rank(), unique_id)
        self.stream = wp.get_stream(device).cuda_stream

    def exchange(self, outgoing: dict, incoming: dict) -> None:
        """As warpsph.parallel.halo.HostStaged.exchange, device to device, on Warp's stream."""
        from nccl.core import group

        with group():
            for rank, buffers in outgoing.items():
                for buffer in buffers:
                    self.nccl.send(buffer, rank, stream=self.stream)
            for rank, buffers in incoming.items():
                for buffer in buffers:
                    self.nccl.recv(buffer, rank, stream=self.stream)
