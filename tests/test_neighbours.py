"""The neighbour table against a brute-force search, and whole runs that must not depend on
where the passes find their neighbours (kernels/neighbours.py)."""

import numpy as np
import pytest
import warp as wp

from conftest import DEVICES, jittered_lattice
from warpsph.model import Model
from warpsph.neighbours import NeighbourSearch
from warpsph.params import BarSetup, Numerics
from warpsph.scenarios.bar import build_geometry
from warpsph.solver import Solver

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


def damaged_bar_run(device, formulation: str, search: str, steps: int = 40) -> dict:
    """Final state of a free 61 x 3 x 3 bar stretched until it damages, with the neighbours from
    the table ("table"), from the grid ("grid"), or from a table too small for half the rows
    ("overflow": those particles walk the grid)."""
    setup = BarSetup(particles=61, layers=3, velocity=0.0,
                     numerics=Numerics(formulation=formulation, kernel_support="2h", viscosity_alpha=1.0))
    setup.validate()
    x = build_geometry(setup).positions
    n = x.shape[0]
    model = Model.from_particles(x, np.full(n, setup.spacing**3), np.zeros(n, np.int32), np.zeros((n, 3)),
                                 np.ones(n, np.int32), setup.spacing, setup.material, setup.numerics, device)
    solver = Solver(model, neighbour_table=search != "grid")
    if search == "overflow":
        counts = solver.search.neighbours.count.numpy()
        solver.search = NeighbourSearch(model.reference_positions, setup.numerics.support_radius,
                                        capacity=int(np.median(counts)))
    v0 = np.zeros((n, 3))
    v0[:, 0] = 6.0 * setup.material.initial_failure_strain * setup.material.wave_speed * x[:, 0] / setup.half_length
    state, spare = model.state(), model.state()
    state.velocities.assign(v0.astype(np.float32))
    solver.initialise(state)
    for _ in range(steps):
        solver.step(state, spare, setup.time_step_cfl)
        state, spare = spare, state
    result = {name: getattr(state, name).numpy() for name in ("positions", "velocities", "damage")}
    result["stress"] = solver.fields.stress_cauchy.numpy()
    if search == "overflow":
        assert (solver.search.neighbours.count.numpy() > solver.search.capacity).any()
    return result


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("formulation", ["ulsph", "tlsph"])
def test_table_grid_walk_and_overflowing_rows_give_bit_identical_runs(device, formulation):
    """The table lists the neighbours in the grid's order, so every sum adds the same terms in
    the same order: equal to the last bit, not just to round-off."""
    runs = {search: damaged_bar_run(device, formulation, search) for search in ("table", "grid", "overflow")}
    assert runs["table"]["damage"].max() > 0.1  # the damage pass and the stiffness scaling take part
    for search in ("grid", "overflow"):
        for name, value in runs["table"].items():
            np.testing.assert_array_equal(runs[search][name], value, err_msg=f"{search}: {name}")
