"""The 3D bar against the exact solution of docs/theory_bar_problem.md, 'The 1D bar and its exact solution', and the damaged
bar's shape.

Small bars (101 x 3 x 3 particles) keep each run to a few seconds on the CPU, in both support
conventions with h = 2.5 mm: eq. (4) as written (support 2.5 mm = 1.26 dx, the default, only the
six face neighbours) and the reference study's 2h (support 5 mm = 2.5 dx). Every test runs on
each device."""

import numpy as np
import pytest

from warpsph.io.params import Material, Numerics
from warpsph.scenarios.bar import BarParameters, profile_columns, simulate_bar

L = 0.1  # half length [m]


CONVENTIONS = ("h", "2h")


def elastic_setup(convention="2h", formulation="ulsph", **numerics):
    return BarParameters(particles=101, layers=3, velocity=7.0, frames=6, material=Material(damage_model="none"),
                    numerics=Numerics(kernel_support=convention, formulation=formulation, **numerics))


def profiles(geometry, state, fields):
    x, d, ux, vx, exx, sxx = profile_columns(geometry, state.damage.numpy(), state.displacements.numpy(),
                                             state.velocities.numpy(), fields.strain.numpy()[:, 0, 0],
                                             fields.stress_pk1.numpy()[:, 0, 0])
    return dict(time=state.time, x=x, damage=d, u=ux, v=vx, strain=exx, stress=sxx)


def run_with_snapshots(setup, device):
    snapshots = []
    geometry, result = simulate_bar(setup, device,
                                    on_frame=lambda s, f: snapshots.append(profiles(geometry_box[0], s, f)))
    return geometry, result, snapshots


geometry_box = [None]


DEVICE_CONVENTIONS = [pytest.param((d, c), id=f"{d}-support-{c}") for d in __import__("conftest").DEVICES
                      for c in CONVENTIONS]
ELASTIC_CASES = [pytest.param((d, c, f), id=f"{d}-support-{c}-{f}") for d in __import__("conftest").DEVICES
                 for c in CONVENTIONS for f in ("ulsph", "tlsph")]


@pytest.fixture(scope="module", params=ELASTIC_CASES)
def elastic_run(request):
    device, convention, formulation = request.param
    setup = elastic_setup(convention, formulation)
    from warpsph.scenarios.bar import build_geometry

    geometry_box[0] = build_geometry(setup)
    geometry, result, snapshots = run_with_snapshots(setup, device)
    assert result.failure is None
    return setup, geometry, result, snapshots


def left_front(snapshot, level, driven_layers):
    """x [m] where the left wave's strain, read from the left end inward, first falls below level."""
    x, e = snapshot["x"], snapshot["strain"]
    left = x < 0
    xs, es = x[left], e[left]
    skip = driven_layers + 1  # the grip and the first free layer, where the strain steps up
    below = np.flatnonzero(es[skip:] < level) + skip
    k = below[0]
    # linear interpolation between stations k-1 (above) and k (below)
    return xs[k - 1] + (es[k - 1] - level) / (es[k - 1] - es[k]) * (xs[k] - xs[k - 1])


def test_wave_front_moves_at_the_wave_speed(elastic_run):
    setup, _, _, snaps = elastic_run
    eps0, c = setup.wave_strain, setup.material.wave_speed
    # frames at t = k/6 * 1.5 L/c: k = 1, 2, 3 are before the fronts meet (t < L/c)
    t = np.array([snaps[k]["time"] for k in (1, 2, 3)])
    fronts = np.array([left_front(snaps[k], 0.5 * eps0, setup.driven_layers) for k in (1, 2, 3)])
    speed = np.polyfit(t, fronts, 1)[0]
    assert speed == pytest.approx(c, rel=0.02)  # the 2%: the front is smeared over a few h


def test_plateau_strain_behind_the_front_is_v_over_c(elastic_run):
    setup, _, _, snaps = elastic_run
    eps0 = setup.wave_strain
    snap = snaps[3]  # t = 0.75 L/c: the front is at |x| = 0.25 L
    behind = (np.abs(snap["x"]) > 0.45 * L) & (np.abs(snap["x"]) < 0.85 * L)
    assert snap["strain"][behind].mean() == pytest.approx(eps0, rel=0.03)  # the 3%
    # the particle velocity behind the front is the end velocity (docs/theory_bar_problem.md, 'The 1D bar and its exact
    # solution')
    assert np.abs(snap["v"][behind]).mean() == pytest.approx(setup.resolved_velocity, rel=0.03)  # same bound
    ahead = np.abs(snap["x"]) < 0.05 * L
    # the front has not reached the centre: only its precursor, smeared over ~3 supports (15 mm)
    assert np.abs(snap["strain"][ahead]).max() < 0.1 * eps0


def test_centre_strain_doubles_after_the_waves_meet(elastic_run):
    setup, _, result, snaps = elastic_run
    eps0 = setup.wave_strain
    final = snaps[-1]  # t = 1.5 L/c
    inner = np.abs(final["x"]) < 0.3 * L
    np.testing.assert_allclose(final["strain"][inner], 2 * eps0, rtol=0.05)  # the 5%, every station
    np.testing.assert_allclose(final["v"][inner], 0.0, atol=0.05 * setup.resolved_velocity)  # at rest, same 5%
    # the centre history: ~0 well before the fronts meet, 2 eps0 at the end
    t_meet = L / setup.material.wave_speed
    early = result.history_time < 0.7 * t_meet
    assert np.abs(result.history[early, 0]).max() < 0.1 * eps0  # only the smeared precursor, as above
    assert result.history[-1, 0] == pytest.approx(2 * eps0, rel=0.05)


def test_strain_integral_equals_end_separation(elastic_run):
    """Always: int eps dx = 2 v t (the ends moved apart by 2 v t); here over the stations."""
    setup, _, _, snaps = elastic_run
    for snap in snaps[1:]:
        integral = snap["strain"].sum() * setup.spacing
        assert integral == pytest.approx(2 * setup.resolved_velocity * snap["time"], rel=0.02)  # grip stations' share


@pytest.fixture(scope="module", params=DEVICE_CONVENTIONS)
def damaged_run(request):
    device, convention = request.param
    setup = BarParameters(particles=101, layers=3, frames=2, numerics=Numerics(kernel_support=convention))
    geometry, result = simulate_bar(setup, device)
    assert result.failure is None
    return setup, geometry, result


def test_damage_localises_symmetrically_at_the_centre(damaged_run):
    setup, geometry, result = damaged_run
    final = profiles(geometry, result.state, result.fields)
    x, d = final["x"], final["damage"]
    assert d.max() > 0.5  # the doubled wave (1.5 eps_t0) damages the centre
    centre = int(np.argmin(np.abs(x)))
    assert d[centre] == d.max()  # peak at the centre station
    # and D falls off monotonically on each side (a peak off the centre would break this)
    assert np.all(np.diff(d[: centre + 1]) >= 0) and np.all(np.diff(d[centre:]) <= 0)
    assert np.all(d[np.abs(x) > 0.25 * L] == 0.0)  # no damage away from the centre, ends included
    np.testing.assert_allclose(d, d[::-1], atol=1e-4)  # mirror symmetry x -> -x up to float32 sums


def test_damage_never_decreases_and_stays_in_bounds(damaged_run):
    _, _, result = damaged_run
    centre = result.history[:, 2]
    assert np.all(np.diff(centre) >= 0.0)
    assert np.all((centre >= 0.0) & (centre <= 1.0))
    assert centre[0] == 0.0 and centre[-1] > 0.5


def test_exact_solution_outside_the_damaged_zone(damaged_run):
    """Softening bar at 1.5 L/c (docs/theory_bar_problem.md, 'The 1D bar and its exact solution'): beyond L/2 the single wave
    (eps0, v); inside, the
    unloaded bar moves at 2v with nearly zero stress, away from the damaged zone and the fronts."""
    setup, geometry, result = damaged_run
    final = profiles(geometry, result.state, result.fields)
    x, v = final["x"], setup.resolved_velocity
    sigma0 = setup.material.density * setup.material.wave_speed * v
    outer = (np.abs(x) > 0.75 * L) & (np.abs(x) < 0.9 * L)  # 3 supports beyond the unloading front
    inner = (np.abs(x) > 0.15 * L) & (np.abs(x) < 0.3 * L)  # 3 supports from the crack and from the front
    assert final["strain"][outer].mean() == pytest.approx(setup.wave_strain, rel=0.03)  # as the elastic plateau
    assert np.abs(final["v"][inner]).mean() == pytest.approx(2 * v, rel=0.1)  # the front's ringing, see README
    # unloaded: a bar that had not unloaded would sit near 2 sigma0. On average the stress is ~0;
    # the 2 sigma0 unloading step rings around it (measured: 0.10 sigma0 at support 2.5 dx, 0.24
    # sigma0 with the six-neighbour support of 1.26 dx)
    assert abs(final["stress"][inner].mean()) < 0.1 * sigma0  # measured -0.065 sigma0 at 1.26 dx: rebound
    assert np.abs(final["stress"][inner]).max() < 0.3 * sigma0


@pytest.mark.parametrize("device", __import__("conftest").DEVICES)
def test_variational_form_conserves_energy_without_viscosity(device):
    """With viscosity and XSPH off, the variational momentum form is the exact negative gradient
    of the discrete elastic energy: work in = kinetic + elastic energy, to the integrator's error."""
    setup = elastic_setup(viscosity_alpha=0.0, xsph=0.0)
    _, result = simulate_bar(setup, device)
    t, work, kinetic, elastic, dissipated = result.energy.T
    assert work[-1] > 0.0
    # symplectic Euler at C = 0.2 and the one-step lag of the volumes: measured 0.12% of the work
    assert np.abs(dissipated).max() < 5e-3 * work[-1]
    # and with viscosity on, energy only leaves the bar (dissipated grows above round-off)
    _, viscous = simulate_bar(elastic_setup(), device)
    assert viscous.energy[-1, 4] > 5e-3 * viscous.energy[-1, 1]


def odd_even_norm(setup, geometry, result):
    """rms of the second difference of the section displacement along x, in units of dx v/c:
    the particle-to-particle (zero-energy) mode the corrected gradient cannot see."""
    ux = profiles(geometry, result.state, result.fields)["u"]
    second = ux[2:] - 2.0 * ux[1:-1] + ux[:-2]
    return float(np.sqrt(np.mean(second**2)) / (setup.spacing * setup.wave_strain))


@pytest.mark.parametrize("device", __import__("conftest").DEVICES)
def test_hourglass_control_suppresses_the_zero_energy_mode_in_tlsph(device):
    """101 x 3 x 3 at the literal support (1.26 dx: only face neighbours, where the odd-even
    mode is freest): without control the TLSPH bar rings particle to particle (measured norm
    0.89), with gamma = 1 it does not (0.21, what the smooth fronts' curvature leaves)."""
    norms = {}
    for gamma in (0.0, 1.0):
        setup = BarParameters(particles=101, layers=3, velocity=7.0, frames=1,
                         material=Material(damage_model="none"),
                         numerics=Numerics(formulation="tlsph", hourglass=gamma))
        geometry, result = simulate_bar(setup, device)
        assert result.failure is None
        norms[gamma] = odd_even_norm(setup, geometry, result)
    assert norms[0.0] > 3.0 * norms[1.0]  # measured 4.2x
    assert norms[1.0] < 0.3  # the controlled bar's whole second difference, fronts included


def test_cell_order_groups_each_grid_cell_and_keeps_the_lattice_order_inside_it(rng):
    from warpsph.core.model import cell_order

    x = rng.uniform(-1.0, 1.0, size=(500, 3))
    order = cell_order(x, 0.5)
    cells = np.floor(x[order] / 0.5).astype(int)
    keys = [tuple(c) for c in cells]
    runs = [k for n, k in enumerate(keys) if n == 0 or k != keys[n - 1]]
    assert sorted(order) == list(range(500))  # a permutation
    assert len(runs) == len(set(keys))  # each cell's particles are contiguous
    for cell in set(keys):
        members = order[[k == cell for k in keys]]
        assert np.all(np.diff(members) > 0)  # given order kept within a cell


@pytest.mark.parametrize("device", __import__("conftest").DEVICES)
def test_particle_numbering_changes_the_bar_only_by_round_off(device):
    """Cell order (the default) against lattice order on the damaged bar: the neighbour sums run
    in another order, nothing else changes."""
    setup = BarParameters(particles=101, layers=3, frames=1, numerics=Numerics(kernel_support="2h"))
    results = {}
    for order in ("cell", "lattice"):
        geometry, result = simulate_bar(setup, device, particle_order=order)
        assert result.failure is None
        results[order] = profiles(geometry, result.state, result.fields)
    assert results["cell"]["damage"].max() > 0.5  # the bar did damage: the test covers the softening
    for name in ("damage", "u", "v", "strain", "stress"):
        a, b = results["cell"][name], results["lattice"][name]
        # float32 sums in another order through the softening branch: measured up to 5e-5 (stress)
        assert np.abs(a - b).max() <= 1e-3 * np.abs(b).max(), name


def plateau_strains(setup, geometry, result):
    """Mean section strain [v/c] at the end time over the exact solution's two regions of
    :func:`warpsph.core.analysis.exact_solution_errors` (clear of the fronts by FRONT_CLEARANCE L, of
    the grip by three supports): (single wave, exact v/c; doubled, exact 2 v/c)."""
    from warpsph.core.analysis import BarRun, exact_solution_errors

    p = profiles(geometry, result.state, result.fields)
    run = BarRun(profile=dict(x=p["x"], damage=p["damage"], u_x=p["u"], v_x=p["v"], strain_xx=p["strain"],
                              stress_xx=p["stress"]),
                 centre={}, energy={},
                 parameters=dict(end_time=p["time"], length=setup.length, velocity=setup.resolved_velocity,
                                 material=dict(density=setup.material.density)),
                 derived=dict(wave_speed=setup.material.wave_speed, support_radius=setup.numerics.support_radius,
                              driven_layers_each_end=setup.driven_layers, spacing=setup.spacing))
    regions = exact_solution_errors(run)
    ax = np.abs(p["x"])
    means = []
    for name in ("outer_region", "inner_region"):
        lo, hi = regions[name]
        inside = (ax > lo) & (ax < hi)
        assert inside.sum() >= 20  # whole plateaus, not a station or two (30 and 34 stations here)
        means.append(float(p["strain"][inside].mean() / setup.wave_strain))
    return means


@pytest.mark.parametrize("device", __import__("conftest").DEVICES)
def test_hourglass_control_is_what_gives_the_ulsph_bar_its_exact_plateaus(device):
    """The README's claim: the elastic bar at the default 111.5 m/s (N = 151, 3 x 3 layers,
    updated-Lagrangian) has the exact plateau strains v/c and 2 v/c with hourglass control and is
    far off without it, where the tensile instability grows the odd-even mode the corrected
    gradient cannot see. Measured on the CPU: with gamma = 1, 1.0012 and 1.9989 v/c; with
    gamma = 0, 0.51 and 0.82 v/c."""
    measured = {}
    for gamma in (1.0, 0.0):
        setup = BarParameters(particles=151, layers=3, frames=1, material=Material(damage_model="none"),
                                numerics=Numerics(hourglass=gamma))
        geometry, result = simulate_bar(setup, device)
        assert result.failure is None
        measured[gamma] = plateau_strains(setup, geometry, result)
    single, doubled = measured[1.0]
    # the fronts' ringing left inside the regions, with viscosity 0.5: measured +1.2e-3 and
    # -1.1e-3 v/c; a tenth of the 5% that test_centre_strain_doubles_after_the_waves_meet allows
    assert single == pytest.approx(1.0, abs=5e-3)
    assert doubled == pytest.approx(2.0, abs=5e-3)
    single, doubled = measured[0.0]
    # without control both plateaus are far low (measured 0.49 and 1.18 v/c below the exact
    # values); the grown mode depends on round-off, so the bound is only 50 times the one above
    assert abs(single - 1.0) > 0.25
    assert abs(doubled - 2.0) > 0.25
