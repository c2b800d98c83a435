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
solid's neighbourhoods barely change, and a particle that outgrows its row is still served, by
the grid; 1.1 keeps the 99.6M bar's table within an 80 GB card."""

TABLE_SKIN = 0.05
"""Skin of the updated-Lagrangian table, as a fraction of the support radius [-]: the table
stands until some particle has moved 2.5% of the support (0.06 dx at support 2.5 dx, which the
bar's driven ends, at 111 m/s, cover in about 20 steps). On the bar's lattice it adds no entry: the
next lattice shell lies 13% beyond a support of 2.5 dx and 5% beyond one of 1.89 dx."""


def grid_dims(positions: np.ndarray, cell: float) -> tuple[int, int, int]:
    """Hash-grid resolution covering the body with a margin for its stretching, shrunk evenly
    if it would exceed MAX_GRID_CELLS."""
    extent = positions.max(axis=0) - positions.min(axis=0)
    dims = np.array([max(4, math.ceil(1.5 * e / cell) + 3) for e in extent], dtype=np.float64)
    if dims.prod() > MAX_GRID_CELLS:
        dims = np.maximum(4, np.floor(dims * (MAX_GRID_CELLS / dims.prod()) ** (1.0 / 3.0)))
    return tuple(int(d) for d in dims)


class NeighbourSearch:
    """A hash grid (cell width = support radius) and, with ``table``, a neighbour table of
    search radius support + skin whose rows hold ``TABLE_MARGIN`` times the largest
    neighbourhood of ``positions``.

    ``build(positions)`` refills the table, and rebuilds the grid it is filled from, if some
    particle has moved more than skin/2 since its last fill (kernels/neighbours.py);
    ``neighbours`` is the struct the neighbour passes take, and ``overflowing`` says whether
    their grid kernels have particles to serve. Without a table every pass walks the grid
    (``warpsph bench --neighbour-search grid``, and the fallback for a particle whose
    neighbourhood outgrows its row).
    """

    def __init__(self, positions: wp.array, support_radius: float, table: bool = True, capacity: int | None = None,
                 skin: float = 0.0):
        """positions: the configuration the passes search in [m]; support_radius [m]; capacity:
        entries per table row (None: TABLE_MARGIN times the largest neighbourhood); skin [m]:
        0 refills the table whenever a particle has moved, bit-identical to a grid walk."""
        self.device = positions.device
        self.support_radius = float(support_radius)
        self.skin = float(skin)
        self.search_radius = self.support_radius + self.skin
        self.particle_count = positions.shape[0]
        # cells of the support's width: a skinned table lists rows in the same order as a table
        # without skin, the order the particles are numbered in (model.cell_order)
        dims = grid_dims(positions.numpy(), self.support_radius)
        self.grid = wp.HashGrid(*dims, device=self.device)
        self.neighbours = neighbours_kernels.Neighbours()
        self.neighbours.grid = self.grid.id
        # the grid's points may lie up to skin/2 from the present positions (build)
        self.neighbours.query_radius = self.search_radius
        self.neighbours.count = wp.zeros(self.particle_count, dtype=wp.int32, device=self.device)
        self.neighbours.table = self._allocate_table(0)
        self._filled_positions = wp.zeros_like(positions)
        self._stale = wp.ones(1, dtype=wp.int32, device=self.device)
        self._stale_on_host = wp.zeros(1, dtype=wp.int32, device="cpu", pinned=self.device.is_cuda)
        self._overflow = wp.zeros(1, dtype=wp.int32, device=self.device)
        self.overflowing = True
        """False only when the host knows that every row fits the table (the last fill was
        decided on the host and none overflowed): the passes' grid kernels then have nothing to do."""
        self._fills = wp.zeros(1, dtype=wp.int32, device=self.device)
        self.agree = None
        """A decomposed run's vote on a refill, ``agree(stale: int) -> int`` (the ranks' largest,
        warpsph.parallel.distributed): every rank refills when any must; None: one domain decides."""
        if table and capacity is None:
            self.grid.build(positions, self.support_radius)
            self._fill(positions)  # counts only: a table of capacity 0 lists nobody
            capacity = math.ceil(TABLE_MARGIN * int(self.neighbours.count.numpy().max()))
            self._stale.fill_(1)
            self._fills.zero_()
        if table:
            self.neighbours.table = self._allocate_table(capacity)
        self.build(positions)

    @property
    def capacity(self) -> int:
        """Entries per table row (0: no table)."""
        return self.neighbours.table.shape[0]

    @property
    def fills(self) -> int:
        """How many times the table has been filled, the first included (a copy from the device)."""
        return int(self._fills.numpy()[0])

    def _allocate_table(self, capacity: int) -> wp.array:
        """A [capacity, particles] table stored as the GPU reads it best: entry k of consecutive
        particles contiguous (a warp's loads coalesce); on a CPU, whose one thread reads a whole
        row before the next, each row contiguous instead (a transposed view, same indexing)."""
        if self.device.is_cuda or capacity == 0:
            self._table_storage = wp.zeros((capacity, self.particle_count), dtype=wp.int32, device=self.device)
            return self._table_storage
        self._table_storage = wp.zeros((self.particle_count, capacity), dtype=wp.int32, device=self.device)
        return self._table_storage.transpose()

    def snapshot(self) -> dict[str, np.ndarray]:
        """The table's state, for a checkpoint: a run resumed with :meth:`restore` adds its
        neighbours' terms in the same order as the uninterrupted run (bit-identical)."""
        return {"neighbour_table": self._table_storage.numpy(), "neighbour_table_count": self.neighbours.count.numpy(),
                "neighbour_table_filled_at": self._filled_positions.numpy(), "neighbour_table_fills": self._fills.numpy()}

    def restore(self, arrays: dict) -> None:
        """Take back a :meth:`snapshot` of a search with the same capacity (else keep this one)."""
        if "neighbour_table" not in arrays or tuple(arrays["neighbour_table"].shape) != self._table_storage.shape:
            return
        self._table_storage.assign(arrays["neighbour_table"])
        self.neighbours.count.assign(arrays["neighbour_table_count"])
        self._filled_positions.assign(arrays["neighbour_table_filled_at"])
        self._fills.assign(arrays["neighbour_table_fills"])
        self._stale.zero_()
        self.overflowing = True  # until a fill tells
        # the grid the table was filled from, for the rows that overflow it
        self.grid.build(self._filled_positions, self.support_radius)

    def build(self, positions: wp.array) -> None:
        """Bring the search up to positions [m]: with a skinned table, refill it (and rebuild the
        grid it is filled from) only if some particle has moved more than skin/2 since the last
        fill; otherwise the grid is rebuilt every call, and a table refilled whenever the device
        finds a particle moved.

        With a skin the table's grid stands between fills: the passes walk it only for a row that
        overflows, with the query radius support + skin, which covers every particle now inside
        the support (none has moved more than skin/2 from where the grid holds it). Deciding
        that on the host costs one 4-byte copy from the device per step, and spares the grid's
        rebuild (a radix sort of every particle) on the steps between fills. A CUDA graph
        capture cannot copy to the host: there the grid is rebuilt and the device decides."""
        if self.capacity == 0:
            self.grid.build(positions, self.support_radius)
            return
        wp.launch(neighbours_kernels.mark_stale_table, dim=self.particle_count, device=self.device,
                  inputs=[positions, self._filled_positions, 0.5 * self.skin], outputs=[self._stale])
        on_host = self.skin > 0.0 and not (self.device.is_cuda and self.device.is_capturing)
        if on_host:
            stale = self._read(self._stale)
            if self.agree is not None and self.agree(stale) != stale:
                stale = 1  # another rank's table is stale: all refill at one step, as one domain does
                self._stale.fill_(1)
            if stale == 0:
                return
        self.grid.build(positions, self.support_radius)
        self._overflow.zero_()
        self._fill(positions)
        # a fill the device decided may not have taken place: then nothing is known of the rows
        self.overflowing = self._read(self._overflow) != 0 if on_host else True

    def refill(self, positions: wp.array) -> None:
        """Fill the table (and the grid it is filled from) at positions now, whatever moved: a
        resumed decomposed run refills at its checkpoint's fill positions, the rows it had."""
        self.grid.build(positions, self.support_radius)
        self._stale.fill_(1)
        self._overflow.zero_()
        self._fill(positions)
        self.overflowing = self._read(self._overflow) != 0

    def filled_at(self) -> wp.array:
        """The positions the table was last filled at [m]."""
        return self._filled_positions

    def moved_half_skin(self, positions: wp.array) -> bool:
        """Whether some particle is more than half the skin from where the table was filled (what
        :meth:`build` refills on), without filling: a decomposed run decides its migration on it."""
        if self.capacity == 0 or self.skin <= 0.0:
            return True
        flag = wp.zeros(1, dtype=wp.int32, device=self.device)
        wp.launch(neighbours_kernels.mark_stale_table, dim=self.particle_count, device=self.device,
                  inputs=[positions, self._filled_positions, 0.5 * self.skin], outputs=[flag])
        return self._read(flag) != 0 or self.fills == 0

    def _read(self, flag: wp.array) -> int:
        """A one-int device array's value on the host (a copy through pinned memory and a sync)."""
        wp.copy(self._stale_on_host, flag)
        wp.synchronize_device(self.device)
        return int(self._stale_on_host.numpy()[0])

    def _fill(self, positions: wp.array) -> None:
        wp.launch(neighbours_kernels.build_neighbour_table, dim=self.particle_count, device=self.device,
                  inputs=[self.neighbours, positions, self.search_radius, self._stale],
                  outputs=[self._filled_positions, self._overflow])
        wp.launch(neighbours_kernels.finish_table_fill, dim=1, device=self.device, outputs=[self._stale, self._fills])
