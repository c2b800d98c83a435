"""Domain decomposition's device code: which particles a rank must hold as ghosts
(warpsph.parallel.decomposition), and the packing of the rows a ghost exchange sends (warpsph.parallel.halo)."""

from typing import Any

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def mark_ghosts(
    grid: wp.uint64,
    positions: wp.array(dtype=wp.vec3),
    owner: wp.array(dtype=wp.int32),
    rank: wp.int32,
    halo: wp.float32,
    # outputs
    ghost: wp.array(dtype=wp.int32),
):
    """ghost[j] = 1 if particle j belongs to another rank and lies within ``halo`` [m] of one
    of ``rank``'s particles: what the rank's passes read of its neighbours (gather: thread j
    walks its own neighbourhood and writes only slot j)."""
    j = wp.tid()
    if owner[j] == rank:
        return
    x_j = positions[j]
    query = wp.hash_grid_query(grid, x_j, halo)
    i = int(0)
    found = int(0)
    while wp.hash_grid_query_next(query, i):
        if owner[i] == rank and wp.length(x_j - positions[i]) < halo:
            found = 1
    ghost[j] = found


@wp.kernel
def pack_rows(values: wp.array(dtype=Any), slots: wp.array(dtype=wp.int32), packed: wp.array(dtype=Any)):
    """packed[k] = values[slots[k]]: the rows a rank sends, contiguous, so that only they cross
    to the host or the network (any element type: float32, vec3, mat33, ...)."""
    k = wp.tid()
    packed[k] = values[slots[k]]


@wp.kernel
def unpack_rows(packed: wp.array(dtype=Any), slots: wp.array(dtype=wp.int32), values: wp.array(dtype=Any)):
    """values[slots[k]] = packed[k]: the ghosts' rows as their owner sent them (each slot listed
    once, so no two threads write one row)."""
    k = wp.tid()
    values[slots[k]] = packed[k]
