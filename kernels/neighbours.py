"""Neighbour search: the hash grid, and a neighbour table filled from it.

Every neighbour pass (kinematics, damage, momentum) needs the particles j within the support
radius of particle i. A hash-grid query returns the candidates of the 27 cells around i, about
27 / (4 pi / 3) = 6.4 times more than lie inside the support, so walking the grid in each of the
three passes tests every candidate three times. :func:`build_neighbour_table` walks the grid once
and writes, for each i, the indices of the particles within the search radius, itself included,
in the order the grid returns them; the passes read that row and keep the j inside the support.

The search radius is the support radius plus a skin (Verlet's device): while no particle has
moved more than half the skin since the table was filled, no pair has closed by more than the
skin, so every pair now inside the support is in the table and the table stands. Each step
:func:`mark_stale_table` checks that on the device; the host reads its flag and only then
rebuilds the grid and refills the table (warpsph.core.neighbours). With a skin of 0 the table is
refilled whenever anything moved, and the sums are bit-identical to a grid walk, since the
terms come in the same order.

A row holds at most ``capacity`` entries (the table's first dimension). A particle with more
neighbours than that (a compressed region beyond the solver's margin) keeps ``count`` at its true
value and walks the grid instead: always correct, slower only there. ``count[i] = 0`` means "not
listed", which is how a solver without a table runs. Between fills the grid is the one the table
was filled from, its points where the particles were then, so a grid walk queries within the
support plus the skin (``query_radius``).

Each pass is two kernels built from one body, a compile-time choice of walk (TABLE_WALK,
GRID_WALK; kernels.momentum.variational_kernel): the table's, for the particles
:func:`listed_in_table`, and the grid's, for the others, which the solver launches only where a
row may overflow. One kernel for both walks would hold the grid query's state in registers
through the table's loop, and registers are what limits the threads a GPU's SM holds. The
distance test stays in both: the grid's candidates and the skin's need it.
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
    """[capacity, particles]: table[k, i] is the k-th particle within the search radius of i
    (itself included), k < count[i]; entry k of consecutive particles is contiguous, so a GPU warp's
    reads of it coalesce. Capacity 0: no table."""
    count: wp.array(dtype=wp.int32)
    """Particles within the search radius of i, itself included; 0: not listed (walk the grid)."""
    query_radius: wp.float32
    """Radius [m] of a pass's grid walk (a row that overflows, or no table): the support radius
    plus the distance the grid's points may lie from the particles' present positions."""


TABLE_WALK = "table"
"""A pass kernel for the particles the table lists (a compile-time choice: kernels.momentum)."""
GRID_WALK = "grid"
"""A pass kernel for the other particles, through the hash grid."""


@wp.func
def listed_in_table(neighbours: Neighbours, i: wp.int32):
    """Whether particle i's neighbours are all in its table row (else, count 0 or a row that
    overflowed, the grid serves it)."""
    listed = neighbours.count[i]
    return listed > 0 and listed <= neighbours.table.shape[0]


@wp.kernel
def mark_stale_table(
    positions: wp.array(dtype=wp.vec3),
    filled_positions: wp.array(dtype=wp.vec3),
    half_skin: wp.float32,
    # outputs
    stale: wp.array(dtype=wp.int32),
):
    """stale[0] = 1 if particle i has moved more than half_skin [m] since the table was filled
    (every writer writes the same 1: no atomics, the same result on every device)."""
    i = wp.tid()
    if wp.length(positions[i] - filled_positions[i]) > half_skin:
        stale[0] = 1


@wp.kernel
def build_neighbour_table(
    neighbours: Neighbours,
    positions: wp.array(dtype=wp.vec3),
    search_radius: wp.float32,
    stale: wp.array(dtype=wp.int32),
    # outputs (neighbours.table, neighbours.count)
    filled_positions: wp.array(dtype=wp.vec3),
    overflow: wp.array(dtype=wp.int32),
):
    """If stale[0]: row i of the table, the particles j with |x_i - x_j| < search_radius [m]
    in the grid's order, as many as fit; count[i] gets their true number, and
    filled_positions[i] the position it was filled at [m]; overflow[0] = 1 if the row did not
    fit (every writer writes the same 1)."""
    i = wp.tid()
    if stale[0] == 0:
        return
    x_i = positions[i]
    capacity = neighbours.table.shape[0]
    found = int(0)
    query = wp.hash_grid_query(neighbours.grid, x_i, search_radius)
    j = int(0)
    while wp.hash_grid_query_next(query, j):
        if wp.length(x_i - positions[j]) < search_radius:
            if found < capacity:
                neighbours.table[found, i] = j
            found += 1
    neighbours.count[i] = found
    filled_positions[i] = x_i
    if found > capacity:
        overflow[0] = 1


@wp.kernel
def finish_table_fill(
    # outputs
    stale: wp.array(dtype=wp.int32),
    fills: wp.array(dtype=wp.int32),
):
    """One thread: count a fill that took place and clear the flag for the next step."""
    if stale[0] != 0:
        fills[0] += 1
        stale[0] = 0
