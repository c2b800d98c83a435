"""Host side of the neighbour search: the hash grid and the neighbour table (kernels/neighbours.py)."""

from __future__ import annotations

import math

import numpy as np
import warp as wp

import warpsph.kernels.neighbours as neighbours_kernels

MAX_GRID_CELLS = 1 << 26
"""Hash-grid cells at most (two int32 per cell: 512 MiB); beyond it cells alias (still correct,
every query tests the distance, but slower)."""

TABLE_MARGIN = 1.1
"""Table rows hold this many times the most neighbours any particle has at set-up [-]. An elastic
solid's neighbourhoods barely change (at R = 2.5 the next lattice shell lies 13% beyond the
support), and a particle that outgrows its row is still served, by the grid; 1.1 keeps the
99.6M bar's table within an 80 GB card."""


def grid_dims(positions: np.ndarray, cell: float) -> tuple[int, int, int]:
    """Hash-grid resolution covering the body with a margin for its stretching, shrunk evenly
    if it would exceed MAX_GRID_CELLS."""
    extent = positions.max(axis=0) - positions.min(axis=0)
    dims = np.array([max(4, math.ceil(1.5 * e / cell) + 3) for e in extent], dtype=np.float64)
    if dims.prod() > MAX_GRID_CELLS:
        dims = np.maximum(4, np.floor(dims * (MAX_GRID_CELLS / dims.prod()) ** (1.0 / 3.0)))
    return tuple(int(d) for d in dims)


class NeighbourSearch:
    """A hash grid of cell width = support radius and, with ``table``, a neighbour table whose
    rows hold ``TABLE_MARGIN`` times the largest neighbourhood of ``positions``.

    ``build(positions)`` rebuilds both on new positions; ``neighbours`` is the struct the
    neighbour passes take. Without a table every pass walks the grid (``warpsph bench
    --neighbour-search grid``, and the fallback for a particle whose neighbourhood outgrows its row).
    """

    def __init__(self, positions: wp.array, support_radius: float, table: bool = True, capacity: int | None = None):
        """positions: the configuration the passes search in [m]; support_radius [m]; capacity:
        entries per table row (None: TABLE_MARGIN times the largest neighbourhood)."""
        self.device = positions.device
        self.support_radius = float(support_radius)
        self.particle_count = positions.shape[0]
        dims = grid_dims(positions.numpy(), self.support_radius)
        self.grid = wp.HashGrid(*dims, device=self.device)
        self.neighbours = neighbours_kernels.Neighbours()
        self.neighbours.grid = self.grid.id
        self.neighbours.count = wp.zeros(self.particle_count, dtype=wp.int32, device=self.device)
        self.neighbours.table = self._allocate_table(0)
        if table and capacity is None:
            self.grid.build(positions, self.support_radius)
            self._fill(positions)  # counts only: a table of capacity 0 lists nobody
            capacity = math.ceil(TABLE_MARGIN * int(self.neighbours.count.numpy().max()))
        if table:
            self.neighbours.table = self._allocate_table(capacity)
        self.build(positions)

    @property
    def capacity(self) -> int:
        """Entries per table row (0: no table)."""
        return self.neighbours.table.shape[0]

    def _allocate_table(self, capacity: int) -> wp.array:
        """A [capacity, particles] table stored as the GPU reads it best: entry k of consecutive
        particles contiguous (a warp's loads coalesce); on a CPU, whose one thread reads a whole
        row before the next, each row contiguous instead (a transposed view, same indexing)."""
        if self.device.is_cuda or capacity == 0:
            return wp.zeros((capacity, self.particle_count), dtype=wp.int32, device=self.device)
        return wp.zeros((self.particle_count, capacity), dtype=wp.int32, device=self.device).transpose()

    def build(self, positions: wp.array) -> None:
        """Rebuild the grid on positions [m] and, if there is a table, fill it."""
        self.grid.build(positions, self.support_radius)
        if self.capacity > 0:
            self._fill(positions)

    def _fill(self, positions: wp.array) -> None:
        wp.launch(neighbours_kernels.build_neighbour_table, dim=self.particle_count, device=self.device,
                  inputs=[self.neighbours, positions, self.support_radius])
