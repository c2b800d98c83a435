"""Domain decomposition (warpsph.parallel.decomposition): the bisection's balance and the ghosts against
brute force, on lattices with ties and on a porous block."""

from __future__ import annotations

import numpy as np
import pytest

from warpsph.parallel.decomposition import bisect, decompose
from warpsph.io.params import ParameterError


def lattice(nx: int, ny: int, nz: int, spacing: float = 1e-3) -> np.ndarray:
    grid = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"), -1).reshape(-1, 3)
    return grid * spacing


def porous_block() -> np.ndarray:
    """A 24 x 12 x 12 lattice whose left half has lost three quarters of its particles."""
    x = lattice(24, 12, 12)
    keep = (x[:, 0] >= 12e-3) | (np.arange(x.shape[0]) % 4 == 0)
    return x[keep]


@pytest.mark.parametrize("ranks", [1, 2, 3, 4, 7, 8])
def test_bisection_owns_each_particle_once_in_blocks_of_equal_count(ranks):
    x = lattice(20, 9, 9)  # ties everywhere: every cut falls inside a plane of equal coordinates
    owner = bisect(x, ranks)
    counts = np.bincount(owner, minlength=ranks)
    assert counts.sum() == x.shape[0] and counts.min() > 0
    # each of the log2(ranks) levels rounds its cut to a particle
    assert np.abs(counts - x.shape[0] / ranks).max() <= np.ceil(np.log2(ranks)) + 1
    np.testing.assert_array_equal(owner, bisect(x, ranks))  # the same cut every time


def test_bisection_balances_particles_not_volume():
    """Over a porous left half the first cut moves left of the middle: equal counts, not volumes."""
    x = porous_block()
    owner = bisect(x, 2)
    counts = np.bincount(owner)
    assert abs(counts[0] - counts[1]) <= 1
    cut = 0.5 * (x[owner == 0, 0].max() + x[owner == 1, 0].min())
    assert cut > 0.5 * (x[:, 0].min() + x[:, 0].max()) + 3e-3  # the sparse side gets the larger block


@pytest.mark.parametrize("ranks", [2, 4])
def test_ghosts_are_exactly_the_other_ranks_particles_within_the_halo(ranks):
    rng = np.random.default_rng(0)
    x = porous_block() + 1e-5 * rng.standard_normal((porous_block().shape[0], 3))
    halo = 2.6e-3
    layouts = decompose(x, ranks, halo)
    owner = bisect(x, ranks)
    for layout in layouts:
        own = x[layout.owned]
        others = np.flatnonzero(owner != layout.rank)
        distance = np.sqrt(((x[others, None, :] - own[None, :, :]) ** 2).sum(-1)).min(axis=1)
        expected = others[distance < halo]
        np.testing.assert_array_equal(np.sort(layout.ghosts), expected)
        assert np.array_equal(np.sort(layout.local), np.unique(layout.local))  # no slot twice


def test_exchange_lists_pair_each_ghost_with_its_owner():
    x = porous_block()
    layouts = decompose(x, 4, 2.6e-3)
    for receiver in layouts:
        assert np.all(np.diff(receiver.local) > 0)  # one domain's order: the same summation order
        for source, slots in receiver.receive.items():
            sent = layouts[source].local[layouts[source].send[receiver.rank]]
            np.testing.assert_array_equal(sent, receiver.local[slots])
            assert np.isin(sent, layouts[source].owned).all()
    assert sum(len(s) for layout in layouts for s in layout.send.values()) == sum(len(l.ghosts) for l in layouts)


@pytest.mark.parametrize("ranks, halo", [(0, 1e-3), (10**6, 1e-3), (2, 0.0)])
def test_bad_decomposition_is_a_parameter_error(ranks, halo):
    with pytest.raises(ParameterError):
        decompose(lattice(4, 4, 4), ranks, halo)


def test_one_domain_never_starts_mpi(monkeypatch):
    """world() starts MPI only where a launcher names a job of several ranks: an MPI singleton
    started in one process leaves variables its children inherit (this suite's sweep tests once
    failed that way after tests/test_mpi.py imported its scripts). Also that nothing so far in
    this process has started MPI."""
    import sys

    from warpsph.parallel import decomposed_simulation

    for name in decomposed_simulation.LAUNCHER_SIZES:
        monkeypatch.delenv(name, raising=False)
    decomposed_simulation.world.cache_clear()
    try:
        monkeypatch.setenv("PMI_SIZE", "1")  # a singleton's
        assert decomposed_simulation.world() is None
        assert "mpi4py.MPI" not in sys.modules
    finally:
        decomposed_simulation.world.cache_clear()


@pytest.mark.parametrize("dtype, shape", [("float32", ()), ("vec3", (3,)), ("mat33", (3, 3))])
def test_halo_rows_pack_and_unpack_as_numpy_indexes_them(device, rng, dtype, shape):
    """kernels.decomposition.pack_rows gathers the rows a rank sends (values[slots]) and
    unpack_rows writes the ghosts' rows (values[slots] = packed), other rows untouched, for every
    element type a round sends."""
    import warp as wp

    from warpsph.kernels.decomposition import pack_rows, unpack_rows

    kind = {"float32": wp.float32, "vec3": wp.vec3, "mat33": wp.mat33}[dtype]
    values = rng.standard_normal((50, *shape)).astype(np.float32)
    slots = np.array([7, 3, 41, 0, 19], np.int32)  # not sorted, as a layout's need not be
    source = wp.array(values, dtype=kind, device=device)
    packed = wp.empty(slots.size, dtype=kind, device=device)
    on_device = wp.array(slots, dtype=wp.int32, device=device)
    wp.launch(pack_rows, dim=slots.size, device=device, inputs=[source, on_device], outputs=[packed])
    np.testing.assert_array_equal(packed.numpy(), values[slots])
    target = wp.zeros(50, dtype=kind, device=device)
    wp.launch(unpack_rows, dim=slots.size, device=device, inputs=[packed, on_device], outputs=[target])
    expected = np.zeros_like(values)
    expected[slots] = values[slots]
    np.testing.assert_array_equal(target.numpy(), expected)
