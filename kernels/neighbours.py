"""Neighbour search: the hash grid, and a neighbour table filled from it once per step.

Every neighbour pass (kinematics, damage, momentum) needs the particles j within the support
radius of particle i. A hash-grid query returns the candidates of the 27 cells around i, about
27 / (4 pi / 3) = 6.4 times more than lie inside the support, so walking the grid in each of the
three passes tests every candidate three times. :func:`build_neighbour_table` walks the grid once
and writes, for each i, the indices of the particles inside the support, itself included, in the
order the grid returns them; the passes then read that row. The sums come out bit-identical to
a grid walk, since the order of the terms is the same.

A row holds at most ``capacity`` entries (the table's first dimension). A particle with more
neighbours than that (a compressed region beyond the solver's margin) keeps ``count`` at its true
value and every pass walks the grid for it instead: always correct, slower only there.
``count[i] = 0`` means "not listed", which is how a solver without a table runs.

The passes share one loop head; Warp has no user-defined iterators, so each kernel spells it::

    listed = neighbours.count[i]
    from_table = listed > 0 and listed <= neighbours.table.shape[0]
    query = wp.hash_grid_query(neighbours.grid, x_i, kernel.support_radius)
    k = int(0)
    j = int(0)
    while True:
        if from_table:
            if k == listed:
                break
            j = neighbours.table[k, i]
            k += 1
        elif not wp.hash_grid_query_next(query, j):
            break
        ...  # the distance test stays: the grid's candidates need it
"""

import warp as wp

# explicit dynamics never differentiates a step: no adjoint kernels (compiles ~2x faster)
wp.set_module_options({"enable_backward": False})


@wp.struct
class Neighbours:
    """Where the neighbours of each particle are found."""

    grid: wp.uint64
    """Id of the hash grid built on the positions the passes use (cell width = support radius)."""
    table: wp.array2d(dtype=wp.int32)
    """[capacity, particles]: table[k, i] is the k-th particle within the support of i (itself
    included), k < count[i]; entry k of consecutive particles is contiguous, so a GPU warp's
    reads of it coalesce. Capacity 0: no table."""
    count: wp.array(dtype=wp.int32)
    """Particles within the support of i, itself included; 0: not listed (walk the grid)."""


@wp.kernel
def build_neighbour_table(
    neighbours: Neighbours,
    positions: wp.array(dtype=wp.vec3),
    support_radius: wp.float32,
    # outputs (neighbours.table and neighbours.count)
):
    """Row i of the table: the particles j with |x_i - x_j| < support_radius [m], in the grid's
    order, as many as fit; count[i] gets their true number."""
    i = wp.tid()
    x_i = positions[i]
    capacity = neighbours.table.shape[0]
    found = int(0)
    query = wp.hash_grid_query(neighbours.grid, x_i, support_radius)
    j = int(0)
    while wp.hash_grid_query_next(query, j):
        if wp.length(x_i - positions[j]) < support_radius:
            if found < capacity:
                neighbours.table[found, i] = j
            found += 1
    neighbours.count[i] = found
