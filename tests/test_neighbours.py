"""The neighbour table against a brute-force search, and whole runs that must not depend on
where the passes find their neighbours (kernels/neighbours.py)."""

import numpy as np
import pytest
import warp as wp

from conftest import DEVICES, free_body_model, jittered_lattice
from warpsph.core.neighbours import NeighbourSearch
from warpsph.io.params import Numerics
from warpsph.scenarios.bar import BarParameters, build_geometry
from warpsph.core.solver import Solver

SPACING = 1.0e-3
SUPPORT = 2.1 * SPACING


def brute_force_neighbours(x: np.ndarray, support: float):
    """(inside, ambiguous): per particle the set of j with |x_i - x_j| < support (itself
    included), in float64, and the pairs too close to the support's edge to decide in float32."""
    distance = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2)
    near_edge = np.abs(distance - support) < 1e-5 * support  # float32 positions: ~1e-7 relative
    inside = [set(np.flatnonzero(row < support)) for row in distance]
    return inside, [set(np.flatnonzero(row)) for row in near_edge]


def test_table_rows_hold_exactly_the_particles_inside_the_support(device, rng):
    x = jittered_lattice(rng, spacing=SPACING)
    search = NeighbourSearch(wp.array(x.astype(np.float32), dtype=wp.vec3, device=device), SUPPORT)
    table, count = search.neighbours.table.numpy(), search.neighbours.count.numpy()
    inside, ambiguous = brute_force_neighbours(x, SUPPORT)
    assert search.capacity >= count.max() > 0
    for i in range(x.shape[0]):
        row = table[: count[i], i]
        assert len(set(row)) == count[i]  # no particle listed twice
        assert set(row) ^ inside[i] <= ambiguous[i]
        assert i in row


def test_a_full_row_keeps_the_true_count_and_no_table_lists_nobody(device, rng):
    x = jittered_lattice(rng, spacing=SPACING)
    positions = wp.array(x.astype(np.float32), dtype=wp.vec3, device=device)
    inside, ambiguous = brute_force_neighbours(x, SUPPORT)
    small = NeighbourSearch(positions, SUPPORT, capacity=5)
    count = small.neighbours.count.numpy()
    for i in range(x.shape[0]):
        assert abs(count[i] - len(inside[i])) <= len(ambiguous[i])
        assert set(small.neighbours.table.numpy()[:, i][: min(count[i], 5)]) <= inside[i] | ambiguous[i]
    assert (count > 5).any()  # the test does overflow rows
    none = NeighbourSearch(positions, SUPPORT, table=False)
    assert none.capacity == 0 and not none.neighbours.count.numpy().any()  # count 0: every pass walks the grid


def damaged_bar_run(device, formulation: str, search: str, skin: float = 0.0, steps: int = 40) -> dict:
    """Final state of a free 61 x 3 x 3 bar stretched until it damages, with the neighbours from
    the table ("table", of this skin over the support), from the grid ("grid"), or from a table
    too small for half the rows ("overflow": those particles walk the grid)."""
    setup = BarParameters(particles=61, layers=3, velocity=0.0,
                          numerics=Numerics(formulation=formulation, kernel_support="2h", viscosity_alpha=1.0))
    setup.validate()
    x = build_geometry(setup).positions
    n = x.shape[0]
    model = free_body_model(x, setup.spacing, setup.material, setup.numerics, device)
    solver = Solver(model, neighbour_table=search != "grid", table_skin=skin)
    if search == "overflow":
        counts = solver.search.neighbours.count.numpy()
        solver.search = NeighbourSearch(model.reference_positions, setup.numerics.support_radius,
                                        capacity=int(np.median(counts)), skin=skin * setup.numerics.support_radius)
    v0 = np.zeros((n, 3))
    stretch = 6.0 * setup.material.initial_failure_strain * setup.material.wave_speed
    v0[:, 0] = stretch * x[:, 0] / setup.half_length
    v0[:, 1] = 0.2 * stretch * np.cos(np.pi * x[:, 0] / setup.length)  # bending: some pairs close in
    state, spare = model.state(), model.state()
    state.velocities.assign(v0.astype(np.float32))
    solver.initialise(state)
    for _ in range(steps):
        solver.step(state, spare, setup.time_step_cfl)
        state, spare = spare, state
    result = {name: getattr(state, name).numpy() for name in ("positions", "velocities", "damage")}
    result["stress"] = solver.fields.stress_cauchy.numpy()
    result["fills"] = solver.search.fills
    if search == "overflow":
        assert (solver.search.neighbours.count.numpy() > solver.search.capacity).any()
    return result


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("formulation", ["ulsph", "tlsph"])
def test_table_grid_walk_and_overflowing_rows_give_bit_identical_runs(device, formulation):
    """Without a skin the table lists the neighbours in the grid's order, so every sum adds the
    same terms in the same order: equal to the last bit, not just to round-off."""
    runs = {search: damaged_bar_run(device, formulation, search) for search in ("table", "grid", "overflow")}
    assert runs["table"]["damage"].max() > 0.1  # the damage pass and the stiffness scaling take part
    assert runs["table"]["fills"] == (41 if formulation == "ulsph" else 1)  # refilled whenever anything moved
    for search in ("grid", "overflow"):
        for name in ("positions", "velocities", "damage", "stress"):
            np.testing.assert_array_equal(runs[search][name], runs["table"][name], err_msg=f"{search}: {name}")


def test_a_table_stands_until_some_particle_has_moved_half_its_skin(device, rng):
    """Verlet's criterion: a block compressed towards its centre until its corners have moved
    0.9 skin/2 keeps its table, and the table still lists every pair now inside the support
    (pairs that were outside it at the fill included); compressed on to 1.2 skin/2, it is refilled."""
    x = jittered_lattice(rng, spacing=SPACING)
    skin = 0.2 * SUPPORT
    search = NeighbourSearch(wp.array(x.astype(np.float32), dtype=wp.vec3, device=device), SUPPORT, skin=skin)
    centre = x.mean(axis=0)
    reach = np.linalg.norm(x - centre, axis=1).max()
    filled_inside, _ = brute_force_neighbours(x, SUPPORT)

    moved = centre + (x - centre) * (1.0 - 0.9 * 0.5 * skin / reach)
    search.build(wp.array(moved.astype(np.float32), dtype=wp.vec3, device=device))
    assert search.fills == 1
    assert not search.overflowing  # every row fits: the solver skips the passes' grid kernels
    inside, ambiguous = brute_force_neighbours(moved, SUPPORT)
    assert any(inside[i] - filled_inside[i] for i in range(x.shape[0]))  # pairs did close in
    table, count = search.neighbours.table.numpy(), search.neighbours.count.numpy()
    for i in range(x.shape[0]):
        assert inside[i] - ambiguous[i] <= set(table[: count[i], i])

    moved = centre + (x - centre) * (1.0 - 1.2 * 0.5 * skin / reach)
    search.build(wp.array(moved.astype(np.float32), dtype=wp.vec3, device=device))
    assert search.fills == 2
    listed, ambiguous = brute_force_neighbours(moved, SUPPORT + skin)
    table, count = search.neighbours.table.numpy(), search.neighbours.count.numpy()
    for i in range(x.shape[0]):
        assert abs(count[i] - len(listed[i])) <= len(ambiguous[i])
        if count[i] <= search.capacity:  # compressed rows may outgrow the table: the grid serves those
            assert set(table[: count[i], i]) ^ listed[i] <= ambiguous[i]


@pytest.mark.parametrize("device", DEVICES)
def test_a_run_with_a_skinned_table_equals_the_grid_walk_to_round_off(device):
    """This bar's particles move about 1% of the support per step: a table with a skin of 5% or
    10% of the support is refilled about every second or fourth step, and the passes, which skip
    the entries beyond the support, give the grid walk's run to round-off (the terms come in
    another order), also when rows overflow the table and walk the grid of its last fill."""
    grid = damaged_bar_run(device, "ulsph", "grid")
    # "overflow": half the rows too long for the table walk the grid, which between fills is the
    # grid of the last fill (the particles have moved since: the query radius covers it)
    for search, skin, fills in (("table", 0.05, (12, 30)), ("table", 0.1, (6, 16)), ("overflow", 0.05, (12, 30))):
        run = damaged_bar_run(device, "ulsph", search, skin=skin)
        assert fills[0] <= run["fills"] < fills[1], (skin, run["fills"])
        for name in ("positions", "velocities", "damage", "stress"):
            scale = np.abs(grid[name]).max()
            # float32 sums in another order, grown by the softening over 40 steps: measured up to
            # 5e-5 of the stress scale, as particle renumbering gives (test_bar_verification)
            np.testing.assert_allclose(run[name], grid[name], rtol=0, atol=1e-4 * scale, err_msg=f"skin {skin}: {name}")


def pass_neighbour_counts(search: NeighbourSearch, positions: wp.array) -> np.ndarray:
    """Neighbours inside the support, self excluded, as the kinematics pass counts them with
    this search (the grid walk where a row overflows)."""
    from test_correction import DENSITY, launch_volumes, no_bodies
    from warpsph.kernels.kinematics import compute_deformation, compute_deformation_from_grid
    from warpsph.core.model import kernel_params

    n, device = positions.shape[0], positions.device
    masses = wp.full(n, DENSITY * SPACING**3, dtype=wp.float32, device=device)
    densities = wp.full(n, DENSITY, dtype=wp.float32, device=device)
    zeros3 = wp.zeros(n, dtype=wp.vec3, device=device)
    outputs = [wp.zeros(n, dtype=t, device=device)
               for t in (wp.float32, wp.mat33, wp.mat33, wp.int32, wp.mat33, wp.mat33, wp.float32, wp.float32, wp.vec3)]
    volumes = launch_volumes(device, masses, densities)[0]
    for kernel in (compute_deformation, compute_deformation_from_grid):  # the table's rows, the others
        wp.launch(kernel, dim=n, device=device,
                  inputs=[search.neighbours, positions, zeros3, zeros3, masses, densities, volumes, densities,
                          *no_bodies(n, device), kernel_params(SUPPORT), 0.0, 0, 0],
                  outputs=outputs)
    return outputs[3].numpy()


def test_overflowing_rows_find_every_neighbour_in_the_grid_of_the_last_fill(device, rng):
    """A skinned table keeps the grid of its last fill until it is refilled. A block moved by
    0.9 skin/2 (no refill) whose rows all overflow the table: the passes walk that grid, whose
    points lie where the particles were, and must still count exactly the pairs now inside the
    support; moved on to 4 skin/2, beyond what the old grid can serve, the table and its grid are
    rebuilt, and again."""
    x = jittered_lattice(rng, spacing=SPACING)
    skin = 0.2 * SUPPORT
    search = NeighbourSearch(wp.array(x.astype(np.float32), dtype=wp.vec3, device=device), SUPPORT, capacity=3,
                             skin=skin)
    direction = np.array([1.0, 0.7, -0.4]) / np.linalg.norm([1.0, 0.7, -0.4])
    for fraction, fills in ((0.9, 1), (4.0, 2)):
        moved = (x + fraction * 0.5 * skin * direction).astype(np.float32)
        positions = wp.array(moved, dtype=wp.vec3, device=device)
        search.build(positions)
        assert search.fills == fills
        assert search.overflowing  # so the solver launches the passes' grid kernels
        counts = pass_neighbour_counts(search, positions)
        inside, ambiguous = brute_force_neighbours(moved.astype(np.float64), SUPPORT)
        assert (counts > 3).all()  # every row overflows: the grid serves them all
        for i in range(x.shape[0]):
            assert abs(counts[i] - (len(inside[i]) - 1)) <= len(ambiguous[i]), (fraction, i)
