"""Momentum pass: consistency of the difference form, conservation by the antisymmetric forms,
and hourglass control that leaves affine motion alone."""

import numpy as np
import pytest
import warp as wp

from conftest import jittered_lattice
from reference import cubic_spline, pair_geometry
from test_correction import DENSITY, SPACING, SUPPORT, launch_correction, launch_volumes
from warpsph.kernels.momentum import (compute_acceleration, compute_acceleration_collocated,
                                     compute_acceleration_separated)
from dataclasses import replace

from warpsph.kernels.damage import MaterialParams
from warpsph.kernels.momentum import MomentumParams
from warpsph.core.model import kernel_params, material_params
from warpsph.core.neighbours import NeighbourSearch
from warpsph.io.params import Material

FORMS = {"difference": 0, "symmetric": 1, "variational": 2}


def stiffness_input(damage, damage_model="1", table=None, material_id=None):
    """E(D)/E0 per particle (eq. 9), the damage pass's output the momentum pass reads [-]."""
    rows = table if table is not None else [replace(Material(), damage_model=damage_model)]
    ids = np.zeros(len(damage), int) if material_id is None else np.asarray(material_id)
    beta = np.array([m.critical_failure_strain / m.initial_failure_strain - 1.0 if m.damage_model == "2" else 0.0
                     for m in rows])[ids]
    return (1.0 - damage) / (1.0 + beta * damage)


def material_table(device, n, damage_model="1", table=None, material_id=None):
    """(material_id, materials) device arrays: one Table 1 material with this damage law (its
    P-wave speed is 6758.5 m/s, its E0 70.8 GPa), or the list ``table`` indexed by material_id."""
    rows = [material_params(m) for m in table] if table is not None else \
        [material_params(replace(Material(), damage_model=damage_model))]
    ids = np.zeros(n) if material_id is None else material_id
    return (wp.array(np.asarray(ids, np.int32), dtype=wp.int32, device=device),
            wp.array(rows, dtype=MaterialParams, device=device))


def accelerations(device, x, stress, *, form, velocities=None, damage=None, deformation=None, reference=None,
                  viscosity=0.0, hourglass=0.0):
    n = x.shape[0]
    search, positions, masses, densities, shepard, correction, _ = launch_correction(device, x)
    params = MomentumParams()
    params.form = FORMS[form]
    params.viscosity_alpha = viscosity
    params.hourglass_coefficient = hourglass
    params.wave_speed, params.youngs_modulus = Material().p_wave_speed, Material().youngs_modulus  # the table's row
    material_id, materials = material_table(device, n)

    def vec(a):
        return wp.array(np.asarray(a, np.float32), dtype=wp.vec3, device=device)

    def mat(a):
        return wp.array(np.asarray(a, np.float32), dtype=wp.mat33, device=device)

    out = wp.zeros(n, dtype=wp.vec3, device=device)
    kernel = compute_acceleration if form == "variational" else compute_acceleration_collocated
    wp.launch(kernel, dim=n, device=device,
              inputs=[search.neighbours, positions, positions, vec(x if reference is None else reference),
                      vec(np.zeros((n, 3)) if velocities is None else velocities), masses, densities,
                      *launch_volumes(device, masses, densities, shepard), correction,
                      mat(np.broadcast_to(np.eye(3), (n, 3, 3)) if deformation is None else deformation), mat(stress),
                      mat(np.einsum("iab,ibc->iac", np.asarray(stress, np.float64), correction.numpy())),
                      wp.array(stiffness_input(np.zeros(n) if damage is None else damage), dtype=wp.float32,
                               device=device),
                      material_id, wp.full(n, -1, dtype=wp.int32, device=device), kernel_params(SUPPORT), materials,
                      params],
              outputs=[out])
    return out.numpy().astype(np.float64), masses.numpy().astype(np.float64)


def test_difference_form_is_exact_for_a_linear_stress_field(device, rng):
    """div sigma of sigma(x) = S0 + x_k S_k is reproduced at every particle, surfaces included."""
    x = jittered_lattice(rng, spacing=SPACING)
    slopes = rng.normal(size=(3, 3, 3)) * 1e9  # d sigma_ab / d x_k [Pa/m]
    stress = 1e6 * rng.normal(size=(3, 3)) + np.einsum("abk,ik->iab", slopes, x)
    divergence = np.einsum("abb->a", slopes)
    a, _ = accelerations(device, x, stress, form="difference")
    # float32 stress differences across ~1 mm at 1e6 Pa offsets: ~1e-6 relative of the field
    np.testing.assert_allclose(a, np.broadcast_to(divergence / DENSITY, a.shape), rtol=0,
                               atol=2e-3 * np.abs(divergence).max() / DENSITY)


@pytest.mark.parametrize("form", ["variational", "difference"])
def test_uniform_stress_in_a_symmetric_interior_gives_no_force(device, form):
    g = np.stack(np.meshgrid(*[np.arange(7)] * 3, indexing="ij"), axis=-1).reshape(-1, 3) * SPACING
    stress = np.broadcast_to(np.diag([1e9, 2e8, -3e8]), (g.shape[0], 3, 3))
    a, _ = accelerations(device, g, stress, form=form)
    centre = 3 * 49 + 3 * 7 + 3
    scale = 1e9 / (DENSITY * SPACING)
    assert np.abs(a[centre]).max() < 1e-5 * scale  # float32 cancellation of symmetric pairs


def test_variational_form_with_viscosity_and_hourglass_conserves_momentum(device, rng):
    x = jittered_lattice(rng, spacing=SPACING)
    n = x.shape[0]
    stress = rng.normal(size=(n, 3, 3)) * 1e9
    velocities = rng.normal(size=(n, 3)) * 10.0
    damage = rng.uniform(0, 1, n) * (rng.uniform(size=n) < 0.3)
    deformation = np.eye(3) + rng.normal(size=(n, 3, 3)) * 1e-2
    reference = x + rng.normal(size=x.shape) * 1e-5
    a, m = accelerations(device, x, stress, form="variational", velocities=velocities, damage=damage,
                         deformation=deformation, reference=reference, viscosity=0.5, hourglass=1.0)
    total = (m[:, None] * a).sum(axis=0)
    gross = (m[:, None] * np.abs(a)).sum(axis=0)
    assert np.all(np.abs(total) < 1e-5 * gross)  # float32 pair terms summed in different orders


def test_difference_form_does_not_conserve_momentum_at_a_free_surface(device, rng):
    """The reason the variational form is the default: with a non-uniform stress the difference
    form's pair terms do not cancel, so a free body would drift."""
    x = jittered_lattice(rng, spacing=SPACING)
    n = x.shape[0]
    stress = rng.normal(size=(n, 3, 3)) * 1e9
    a, m = accelerations(device, x, stress, form="difference")
    total = (m[:, None] * a).sum(axis=0)
    gross = (m[:, None] * np.abs(a)).sum(axis=0)
    assert np.abs(total).max() > 1e-2 * gross.max()  # an O(1) imbalance, far above round-off


def test_hourglass_force_vanishes_for_affine_motion_and_resists_odd_even_modes(device, rng):
    reference = jittered_lattice(rng, spacing=SPACING)
    n = reference.shape[0]
    f = np.eye(3) + rng.normal(size=(3, 3)) * 1e-2
    x = reference @ f.T
    zero_stress = np.zeros((n, 3, 3))
    a, _ = accelerations(device, x, zero_stress, form="variational", deformation=np.broadcast_to(f, (n, 3, 3)),
                         reference=reference, hourglass=1.0)
    scale = 70.8e9 / (DENSITY * SPACING) * 1e-2  # E0 strain / (rho dx) for a 1% non-affine motion
    assert np.abs(a).max() < 1e-3 * scale  # float32 residual of the affine prediction

    # an odd-even displacement along x that the corrected gradient does not see (F stays I)
    parity = (np.round(reference[:, 0] / SPACING).astype(int) % 2) * 2 - 1
    mode = np.zeros_like(reference)
    mode[:, 0] = 1e-2 * SPACING * parity
    a, _ = accelerations(device, reference + mode, zero_stress, form="variational",
                         deformation=np.broadcast_to(np.eye(3), (n, 3, 3)), reference=reference, hourglass=1.0)
    restoring = np.einsum("ia,ia->i", a, mode)
    assert np.mean(restoring < 0) > 0.9  # the force opposes the mode almost everywhere
    assert np.abs(a).max() > 1e-2 * scale  # and is of elastic magnitude, not round-off


def test_variational_form_is_exact_for_a_linear_stress_field_in_a_symmetric_interior(device, rng):
    """div sigma of sigma(x) = S0 + x_k S_k at the interior particles of a regular lattice block.

    Write sigma_j = sigma_i + (x_j - x_i)_k S_k. The variational form is
    (1/rho_i) [sigma_i L_i sum_j V_j gradW_ij + sum_j V_j sigma_j L_j gradW_ij]. On a regular
    lattice, where i's neighbourhood is complete it is point-symmetric, so sum_j V_j gradW_ij = 0
    and the first term vanishes; where every neighbour j's neighbourhood is complete as well,
    translation invariance gives L_j = L_i, and the second term is sum_j V_j (sigma_j - sigma_i)
    L_i gradW_ij (the sigma_i part is again zero), the corrected divergence, exact for a linear
    field by first-order consistency (sum_j V_j (x_j - x_i) (x) L_i gradW_ij = I). Both hold from
    2 floor(support/dx) = 4 lattice spacings in from every outer layer (at support 2.1 dx, also
    one support plus a spacing rounded up to whole spacings). Neither holds at a surface: there
    sum_j V_j gradW_ij ~ n/dx, and the form sees the jump from sigma to the zero stress outside (a
    free surface, the weak form's natural boundary condition), O(sigma/(rho dx)) rather than
    div sigma / rho. At 3 spacings in, a neighbour at 2 dx lacks its own
    neighbour at 2 dx beyond it: measured 7.4e-5 of the divergence in float64 (2e-15 from 4 in),
    so the interior starts at 4."""
    shape = np.array([12, 11, 10])
    index = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), axis=-1).reshape(-1, 3)
    x = (index * SPACING).astype(np.float64)
    slopes = rng.normal(size=(3, 3, 3)) * 1e9  # d sigma_ab / d x_k [Pa/m]
    stress = 1e6 * rng.normal(size=(3, 3)) + np.einsum("abk,ik->iab", slopes, x)
    divergence = np.einsum("abb->a", slopes)
    a, _ = accelerations(device, x, stress, form="variational")
    depth = np.minimum(index, shape - 1 - index).min(axis=1)  # lattice spacings in from the nearest outer layer
    interior = depth >= 2 * int(SUPPORT // SPACING)
    assert interior.sum() == 4 * 3 * 2
    scale = np.abs(divergence).max() / DENSITY
    error = np.abs(a - divergence / DENSITY).max(axis=1) / scale
    # float32 sums of ~30 pair terms of sigma ~1e7 Pa: measured 5.7e-6 of the divergence (8.2e-5
    # at 3 spacings in, where the float64 sums themselves are off by 7.4e-5)
    assert error[interior].max() < 5e-5
    # and not at the surface: an O(1) error there (measured 25 times the divergence: the traction)
    assert error[depth == 0].max() > 1.0


def pair_forces(device, x, *, masses, densities, shepard=None, velocities=None, damage=None, deformation=None,
                reference=None, viscosity=0.0, hourglass=0.0, damage_model="1", table=None, material_id=None,
                bond_from_pair=False):
    """The variational kernel's acceleration with zero stress: its viscous and hourglass pair
    terms alone, with every per-particle input given (masses, densities and Shepard sums need
    not be the lattice's); one material, or the list ``table`` indexed by ``material_id``."""
    n = x.shape[0]

    def vec(a):
        return wp.array(np.asarray(a, np.float32), dtype=wp.vec3, device=device)

    def mat(a):
        return wp.array(np.asarray(a, np.float32), dtype=wp.mat33, device=device)

    def scalar(a):
        return wp.array(np.asarray(a, np.float32), dtype=wp.float32, device=device)

    params = MomentumParams()
    params.form = FORMS["variational"]
    params.viscosity_alpha = viscosity
    params.hourglass_coefficient = hourglass
    first = table[0] if table is not None else Material()
    params.wave_speed, params.youngs_modulus = first.p_wave_speed, first.youngs_modulus  # the table's first row
    ids, materials = material_table(device, n, damage_model, table, material_id)
    positions = vec(x)
    search = NeighbourSearch(positions, SUPPORT)
    zero = np.zeros((n, 3, 3))
    identity = np.broadcast_to(np.eye(3), (n, 3, 3))
    out = wp.zeros(n, dtype=wp.vec3, device=device)
    # the positions are passed as both configurations: the bond may be taken from the pair's own x_ij
    wp.launch(compute_acceleration if bond_from_pair else compute_acceleration_separated, dim=n, device=device,
              inputs=[search.neighbours, positions, positions, vec(x if reference is None else reference),
                      vec(np.zeros((n, 3)) if velocities is None else velocities), scalar(masses), scalar(densities),
                      *launch_volumes(device, scalar(masses), scalar(densities),
                                      scalar(np.ones(n) if shepard is None else shepard)),
                      mat(identity), mat(identity if deformation is None else deformation), mat(zero), mat(zero),
                      scalar(stiffness_input(np.zeros(n) if damage is None else damage, damage_model, table,
                                             material_id)),
                      ids, wp.full(n, -1, dtype=wp.int32, device=device), kernel_params(SUPPORT), materials, params],
              outputs=[out])
    return out.numpy().astype(np.float64)


def remaining_stiffness(damage, damage_model):
    """min(E(D_i), E(D_j)) / E0 for every pair (eq. 9, alpha = 1), float64."""
    m = Material()
    beta = 0.0 if damage_model == "1" else m.critical_failure_strain / m.initial_failure_strain - 1.0
    ratio = (1.0 - damage) / (1.0 + beta * damage)
    return np.minimum(ratio[:, None], ratio[None, :])


def random_particles(rng):
    """A jittered block (positions rounded to float32, as the device holds them) with masses and
    densities that differ from particle to particle, so a term with the wrong particle's mass
    or density shows."""
    x = jittered_lattice(rng, spacing=SPACING).astype(np.float32).astype(np.float64)
    n = x.shape[0]
    densities = DENSITY * rng.uniform(0.8, 1.25, n)
    masses = DENSITY * SPACING**3 * rng.uniform(0.8, 1.25, n)
    damage = np.where(rng.uniform(size=n) < 0.4, rng.uniform(0.0, 1.0, n), 0.0)
    damage[:3] = 1.0  # broken particles: no viscous or hourglass force at all to their pairs
    return x, masses.astype(np.float32).astype(np.float64), densities.astype(np.float32).astype(np.float64), \
        damage.astype(np.float32).astype(np.float64)


@pytest.mark.parametrize("damage_model", ["1", "2"])
def test_artificial_viscosity_matches_a_float64_reference(device, rng, damage_model):
    """Monaghan's linear term, kernels/momentum.py: a_i = -sum_j k_ij m_j Pi_ij gradW_ij with
    Pi_ij = -alpha c mu_ij / ((rho_i + rho_j)/2), mu_ij = l v_ij.x_ij / (r^2 + 0.01 l^2), l the
    support over 2, the uncorrected gradient, approaching and separating pairs alike, and k_ij =
    min(E(D_i), E(D_j))/E0 (both damage models: their E(D) differ at a given D)."""
    x, masses, densities, damage = random_particles(rng)
    n = x.shape[0]
    velocities = (rng.normal(size=(n, 3)) * 10.0).astype(np.float32).astype(np.float64)
    alpha, c, length = 0.5, 6758.5, 0.5 * SUPPORT
    a = pair_forces(device, x, masses=masses, densities=densities, velocities=velocities, damage=damage,
                    viscosity=alpha, damage_model=damage_model)

    x_ij, r, inside, _, grad = pair_geometry(x, SUPPORT)
    v_ij = velocities[:, None, :] - velocities[None, :, :]
    mu = length * np.einsum("ija,ija->ij", v_ij, x_ij) / (r**2 + 0.01 * length**2)
    pi = -alpha * c * mu / (0.5 * (densities[:, None] + densities[None, :]))
    pair = remaining_stiffness(damage, damage_model) * masses[None, :] * pi * inside
    expected = -np.einsum("ij,ija->ia", pair, grad)  # grad is zero for j = i

    scale = np.abs(expected).max()
    assert scale > 1e7  # alpha c |v| / l is 5.6e7 m/s^2: the test sees the term
    # float32 pair terms (~30 per particle, each a product of ~8 rounded factors): measured
    # 3.7e-7 (model 1) and 4.9e-7 (model 2) of the largest acceleration
    np.testing.assert_allclose(a, expected, rtol=0, atol=5e-6 * scale)
    # the damaged pairs' share matters: without the stiffness scaling the sums differ at O(1)
    unscaled = -np.einsum("ij,ija->ia", masses[None, :] * pi * inside, grad)
    assert np.abs(unscaled - expected).max() > 0.1 * scale


@pytest.mark.parametrize("bond_from_pair", [False, True])
def test_hourglass_force_matches_a_float64_reference_for_non_affine_motion(device, rng, bond_from_pair):
    """Ganzenmueller's pair force, kernels/momentum.py, for random displacements of 1% dx and
    random F_i: a_i = -sum_j k_ij gamma E0 V_j / rho_i w_ij delta_ij / |X_ji|^2 x_ji/|x_ji| with
    delta_ij = ((F_i + F_j) X_ji / 2 - x_ji) . x_ji/|x_ji|, w_ij = 2 W_ij / (N_i + N_j),
    N_i = S_i - V_i W(0), and k_ij the pair's remaining stiffness."""
    reference, masses, densities, damage = random_particles(rng)
    n = reference.shape[0]
    x = (reference + rng.normal(size=reference.shape) * 1e-2 * SPACING).astype(np.float32).astype(np.float64)
    deformation = (np.eye(3) + rng.normal(size=(n, 3, 3)) * 1e-2).astype(np.float32).astype(np.float64)
    volumes = masses / densities
    x_ij, r, inside, w, _ = pair_geometry(x, SUPPORT)
    shepard = (w * volumes[None, :]).sum(axis=1).astype(np.float32).astype(np.float64)
    gamma, e0 = 1.0, 70.8e9
    a = pair_forces(device, x, masses=masses, densities=densities, shepard=shepard, damage=damage,
                    deformation=deformation, reference=reference, hourglass=gamma, bond_from_pair=bond_from_pair)

    share = shepard - volumes * cubic_spline(0.0, SUPPORT)
    big_x = reference[None, :, :] - reference[:, None, :]  # X_ji = X_j - X_i
    x_ji = -x_ij
    neighbour = inside & ~np.eye(n, dtype=bool)
    with np.errstate(invalid="ignore", divide="ignore"):
        bond = np.where(neighbour[..., None], x_ji / r[..., None], 0.0)
    predicted = 0.5 * np.einsum("ijab,ijb->ija", deformation[:, None] + deformation[None, :], big_x)
    delta = np.einsum("ija,ija->ij", predicted - x_ji, bond)
    weight = 2.0 * w / (share[:, None] + share[None, :])
    stiffness = gamma * e0 / np.maximum(np.einsum("ija,ija->ij", big_x, big_x), 1e-30)
    pair = remaining_stiffness(damage, "1") * stiffness * volumes[None, :] / densities[:, None] * weight * delta
    expected = -np.einsum("ij,ija->ia", pair * neighbour, bond)

    scale = np.abs(expected).max()
    assert scale > 1e8  # E0 * 1% strain / (rho dx) is 4.6e8 m/s^2: the test sees the term
    # float32 delta: a difference of ~1e-3 m offsets that leaves ~1e-5 m, each offset carrying
    # up to ~5e-10 m of position round-off: measured 3.8e-6 of the largest acceleration
    np.testing.assert_allclose(a, expected, rtol=0, atol=5e-5 * scale)
