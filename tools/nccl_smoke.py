"""One GPU, one process: warpsph.parallel.nccl_transport's path from Warp arrays through NCCL and back
checked where a machine of several GPUs is not at hand. A communicator of one rank
sends a round's packed buffers to itself (NCCL serves a send and a receive to self in one group);
the ghost rows unpacked must equal what the MPI transport through the host gives, and what numpy
indexing gives.

    python tools/nccl_smoke.py [ROWS]
"""

from __future__ import annotations

import sys
from types import SimpleNamespace

import numpy as np
import warp as wp


class OneRank:
    """The calls of an mpi4py communicator that a one-rank transport makes."""

    def Get_rank(self):
        return 0

    def Get_size(self):
        return 1

    def bcast(self, value, root=0):
        return value

    def allgather(self, value):
        return [value]

    def alltoall(self, values):
        return values


def main() -> int:
    from warpsph.parallel.halo import HaloExchange
    from warpsph.parallel.nccl_transport import NcclTransport

    rows = int(sys.argv[1]) if sys.argv[1:] else 100_000
    wp.init()
    device = "cuda:0"
    rng = np.random.default_rng(17)
    send = rng.choice(rows, rows // 10, replace=False).astype(np.int32)
    receive = np.setdiff1d(np.arange(rows), send)[: send.size].astype(np.int32)
    layout = SimpleNamespace(send={0: send}, receive={0: receive})
    values = {name: rng.standard_normal((rows, 3)).astype(np.float32) for name in ("positions", "displacements",
                                                                                  "velocities")}
    results = {}
    for name, transport in (("nccl", NcclTransport(OneRank(), device)), ("mpi", None)):
        state = SimpleNamespace(**{k: wp.array(v, dtype=wp.vec3, device=device) for k, v in values.items()})
        exchange = HaloExchange(OneRank(), layout, transport)
        exchange.exchange("integration", state, None)
        wp.synchronize_device(device)
        results[name] = {k: getattr(state, k).numpy() for k in values}
    ok = True
    for key, original in values.items():
        expected = original.copy()
        expected[receive] = original[send]
        same = np.array_equal(results["nccl"][key], expected) and np.array_equal(results["mpi"][key], expected)
        print(f"{key}: nccl and mpi rows as numpy indexes them: {same}")
        ok &= same
    print("nccl smoke:", "passed" if ok else "FAILED", f"({send.size} rows of {rows}, {wp.get_device(device).name})")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
