"""Momentum pass: consistency of the difference form, conservation by the antisymmetric forms,
and hourglass control that leaves affine motion alone."""

import numpy as np
import pytest
import warp as wp

from conftest import jittered_lattice
from test_correction import DENSITY, SPACING, SUPPORT, launch_correction
from warpsph.kernels.momentum import compute_acceleration, compute_acceleration_collocated
from warpsph.model import damage_params, kernel_params
from warpsph.params import Material
from warpsph.kernels.momentum import MomentumParams

FORMS = {"difference": 0, "symmetric": 1, "variational": 2}


def accelerations(device, x, stress, *, form, velocities=None, damage=None, deformation=None, reference=None,
                  viscosity=0.0, hourglass=0.0):
    n = x.shape[0]
    search, positions, masses, densities, shepard, correction, _ = launch_correction(device, x)
    params = MomentumParams()
    params.form = FORMS[form]
    params.viscosity_alpha = viscosity
    params.wave_speed = 6758.5
    params.hourglass_coefficient = hourglass
    params.youngs_modulus = 70.8e9

    def vec(a):
        return wp.array(np.asarray(a, np.float32), dtype=wp.vec3, device=device)

    def mat(a):
        return wp.array(np.asarray(a, np.float32), dtype=wp.mat33, device=device)

    out = wp.zeros(n, dtype=wp.vec3, device=device)
    kernel = compute_acceleration if form == "variational" else compute_acceleration_collocated
    wp.launch(kernel, dim=n, device=device,
              inputs=[search.neighbours, positions, positions, vec(x if reference is None else reference),
                      vec(np.zeros((n, 3)) if velocities is None else velocities), masses, densities, correction,
                      shepard,
                      mat(np.broadcast_to(np.eye(3), (n, 3, 3)) if deformation is None else deformation), mat(stress),
                      mat(np.einsum("iab,ibc->iac", np.asarray(stress, np.float64), correction.numpy())),
                      wp.array(np.zeros(n) if damage is None else damage, dtype=wp.float32, device=device),
                      kernel_params(SUPPORT), params, damage_params(Material(), "1")],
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
