"""Kinematics pass (kernels/kinematics.py) against float64 NumPy references: the XSPH velocity,
F of an affine motion at every particle, and the Mazars equivalent strain's eigenvalues."""

import numpy as np
import warp as wp

from conftest import jittered_lattice
from reference import pair_geometry
from test_correction import DENSITY, SPACING, SUPPORT, launch_kinematics
from warpsph.kernels.kinematics import symmetric_eigenvalues, tensile_equivalent_strain


def kinematics(device, x, *, masses, densities, displacements=None, velocities=None, xsph=0.0):
    """compute_deformation on positions x [m] (the current configuration) with the given per-particle
    masses and densities: its outputs by name, as float64."""
    _, outputs = launch_kinematics(device, x, np.zeros_like(x) if displacements is None else displacements,
                                   masses=masses, densities=densities, velocities=velocities, xsph=xsph)
    return {name: out.numpy().astype(np.float64) for name, out in outputs.items()}


def as_float32(a):
    """What the device holds of a float64 array, back in float64: the reference starts from it."""
    return np.asarray(a, np.float32).astype(np.float64)


def unequal_particles(rng):
    """A jittered block whose masses and densities differ from particle to particle (+-25%), so
    that a term with the wrong particle's mass, density or volume shows."""
    x = as_float32(jittered_lattice(rng, spacing=SPACING))
    n = x.shape[0]
    densities = as_float32(DENSITY * rng.uniform(0.8, 1.25, n))
    masses = as_float32(DENSITY * SPACING**3 * rng.uniform(0.8, 1.25, n))
    return x, masses, densities


def test_xsph_velocity_matches_a_float64_reference(device, rng):
    """xsph_i = eps_X sum_j (2 m_j / (rho_i + rho_j)) W_ij (v_j - v_i), the plain kernel (neither
    Shepard-normalised nor corrected), over the support, self included (its term is zero)."""
    x, masses, densities = unequal_particles(rng)
    n = x.shape[0]
    velocities = as_float32(rng.normal(size=(n, 3)) * 10.0)
    eps = 0.5
    out = kinematics(device, x, masses=masses, densities=densities, velocities=velocities, xsph=eps)

    _, _, _, w, _ = pair_geometry(x, SUPPORT)
    weight = 2.0 * masses[None, :] / (densities[:, None] + densities[None, :]) * w
    expected = eps * np.einsum("ij,ija->ia", weight, velocities[None, :, :] - velocities[:, None, :])

    scale = np.abs(expected).max()
    assert scale > 1.0  # of the order eps |v| sum_j V_j W_ij ~ 5 m/s: the test sees the term
    # float32 sums of ~30 terms of |v| ~ 10 m/s: measured 2.2e-7 of the largest XSPH velocity
    np.testing.assert_allclose(out["xsph"], expected, rtol=0, atol=5e-6 * scale)
    # with eps_X = 0 it is off
    assert np.all(kinematics(device, x, masses=masses, densities=densities, velocities=velocities)["xsph"] == 0.0)


def test_affine_motion_gives_f_equal_i_plus_a_at_every_particle(device, rng):
    """Reference positions X, current x = (I + A) X, displacement u = A X: in the current
    configuration u = A (I + A)^-1 x, so the corrected gradient (first-order consistent at every
    particle, surfaces and corners included, for any particle volumes) gives H = A (I + A)^-1,
    and F = (I - H)^-1 = I + A; the stretch strain V - I (V = sqrt(F F^T)) and the density
    rho0 / det F follow."""
    reference, masses, densities = unequal_particles(rng)
    n = reference.shape[0]
    a = rng.normal(size=(3, 3)) * 2e-2
    f = np.eye(3) + a
    x = reference @ f.T
    out = kinematics(device, x, masses=masses, densities=densities, displacements=reference @ a.T)

    # float32: positions carry ~5e-10 m against offsets of 1e-3 m, displacements ~1e-7 relative,
    # L ~1e-6 relative (cond(L) ~ 10 at corners): measured 1.6e-6 of max|A| at the worst particle
    np.testing.assert_allclose(out["deformation_gradient"], np.broadcast_to(f, (n, 3, 3)), rtol=0,
                               atol=2e-5 * np.abs(a).max())
    from reference import stretch_strain

    np.testing.assert_allclose(out["strain"], np.broadcast_to(stretch_strain(f), (n, 3, 3)), rtol=0,
                               atol=2e-5 * np.abs(a).max())  # V - I of the F above, the same round-off
    # rho0 / det F in float32 from the F above: measured 8.7e-8 relative
    np.testing.assert_allclose(out["density"], DENSITY / np.linalg.det(f), rtol=1e-6)


@wp.kernel
def evaluate_equivalent_strain(strains: wp.array(dtype=wp.mat33), principal: wp.array(dtype=wp.vec3),
                               equivalent: wp.array(dtype=wp.float32)):
    tid = wp.tid()
    principal[tid] = symmetric_eigenvalues(strains[tid])
    equivalent[tid] = tensile_equivalent_strain(strains[tid])


def random_rotations(rng, n):
    q, r = np.linalg.qr(rng.normal(size=(n, 3, 3)))
    return q * np.sign(np.diagonal(r, axis1=1, axis2=2))[:, None, :]


def test_mazars_equivalent_strain_matches_eigvalsh(device, rng):
    """sqrt(sum <e_k>+^2) over the principal strains e_k, with the closed-form eigenvalues against
    numpy.linalg.eigvalsh on random symmetric strains: general ones, all-tensile, all-compressive,
    and ones with a repeated eigenvalue (uniaxial, two equal, hydrostatic; rotated and not), where
    the trigonometric solution's acos argument sits at +-1."""
    n = 400
    general = rng.normal(size=(n, 3, 3)) * 1e-2
    general = 0.5 * (general + np.swapaxes(general, 1, 2))
    q = random_rotations(rng, 5 * n)
    spectra = np.concatenate([
        rng.uniform(0.0, 3e-2, (n, 3)),  # all tensile
        -rng.uniform(0.0, 3e-2, (n, 3)),  # all compressive: equivalent strain 0
        np.repeat(rng.uniform(-3e-2, 3e-2, (n, 1)), 3, axis=1) * [1.0, 0.0, 0.0],  # uniaxial
        np.repeat(rng.uniform(-3e-2, 3e-2, (n, 2)), [2, 1], axis=1),  # two equal principal strains
        np.repeat(rng.uniform(-3e-2, 3e-2, (n, 1)), 3, axis=1),  # hydrostatic
    ])
    rotated = np.einsum("nab,nb,ncb->nac", q, spectra, q)
    # unrotated diagonal ones, as the bar's nearly uniaxial strain: in float32 about a third of
    # them put acos' argument beyond +-1 (by up to 4e-5), which the closed form clamps
    diagonal = np.einsum("nb,ab->nab", spectra[2 * n:4 * n], np.eye(3))
    strains = as_float32(np.concatenate([general, rotated, diagonal, np.zeros((1, 3, 3))]))
    principal = wp.zeros(strains.shape[0], dtype=wp.vec3, device=device)
    equivalent = wp.zeros(strains.shape[0], dtype=wp.float32, device=device)
    wp.launch(evaluate_equivalent_strain, dim=strains.shape[0], device=device,
              inputs=[wp.array(strains.astype(np.float32), dtype=wp.mat33, device=device)],
              outputs=[principal, equivalent])

    exact = np.linalg.eigvalsh(strains)  # ascending, float64
    size = np.abs(exact).max(axis=1) + 1e-30
    repeated = np.zeros(strains.shape[0], dtype=bool)
    repeated[3 * n:8 * n] = True  # all after the general, tensile and compressive ones
    error = np.abs(np.sort(principal.numpy().astype(np.float64), axis=1) - exact).max(axis=1) / size
    # float32 closed form with distinct eigenvalues: measured 3.5e-6 of the largest |principal
    # strain| (6e-7 for the general strains)
    assert error[~repeated].max() < 1e-4
    # next to a repeated eigenvalue acos' argument is within float32 round-off of +-1, and
    # acos(1 - 6e-8) = 3.5e-4 splits the pair by that fraction of the spread: measured 2.7e-4
    assert error[repeated].max() < 1e-3
    expected = np.sqrt(np.sum(np.clip(exact, 0.0, None) ** 2, axis=1))
    equivalent_error = np.abs(equivalent.numpy() - expected) / size
    # sqrt(sum e+^2) of the eigenvalues above, whose error it does not amplify (gradient norm <= 1);
    # measured 2.8e-7, and 1.8e-4 under uniaxial compression, where the split zero pair's
    # positive half counts
    assert equivalent_error[~repeated].max() < 1e-5
    assert equivalent_error[repeated].max() < 1e-3
    assert np.all(equivalent.numpy()[2 * n:3 * n] == 0.0)  # pure compression drives no damage
