"""Shepard sum and corrected gradient against brute-force float64 references (docs/theory.md, 'Shepard normalisation
and the corrected gradient'; docs/theory.md, 'Kinematics')."""

import numpy as np
import warp as wp

from conftest import jittered_lattice
from reference import shepard_and_correction
from warpsph.kernels.kinematics import compute_deformation, compute_volumes
from warpsph.core.model import kernel_params
from warpsph.core.neighbours import NeighbourSearch

SPACING = 1.0e-3
SUPPORT = 2.1 * SPACING
DENSITY = 1550.0


def no_bodies(n, device):
    """The kinematics pass's interface arguments for n particles of one deformable material: body
    ids -1, material ids 0, interface distances (unread), no body rotations and no one-sided
    gradients."""
    return (wp.full(n, -1, dtype=wp.int32, device=device), wp.zeros(n, dtype=wp.int32, device=device),
            wp.zeros(n, dtype=wp.float32, device=device), wp.zeros(0, dtype=wp.quat, device=device),
            wp.zeros(0, dtype=wp.mat33, device=device))


def launch_volumes(device, masses, densities, shepard=None):
    """(V = m / rho, N = S - V W(0)) by the solver's compute_volumes, the per-particle inputs of
    the kinematics and momentum passes (S = 0 if not given: the volumes alone)."""
    volumes = wp.zeros_like(masses)
    share = wp.zeros_like(masses)
    wp.launch(compute_volumes, dim=masses.shape[0], device=masses.device,
              inputs=[masses, densities, wp.zeros_like(masses) if shepard is None else shepard, kernel_params(SUPPORT)],
              outputs=[volumes, share])
    return volumes, share


def launch_kinematics(device, x, displacements, total_lagrangian=False, *, masses=None, densities=None,
                      velocities=None, xsph=0.0):
    """The solver's kinematics pass on positions x [m] with displacements u [m] (and velocities
    [m/s], per-particle masses [kg] and densities [kg/m^3]; by default at rest, uniform, a
    spacing's cube of the reference density each): (neighbour search, device inputs, host
    outputs by name)."""
    n = x.shape[0]

    def array(a, dtype):
        return wp.array(np.asarray(a, np.float32), dtype=dtype, device=device)

    positions = array(x, wp.vec3)
    masses = array(np.full(n, DENSITY * SPACING**3) if masses is None else masses, wp.float32)
    densities = array(np.full(n, DENSITY) if densities is None else densities, wp.float32)
    search = NeighbourSearch(positions, SUPPORT)
    names = ["shepard_sum", "correction", "interface_correction", "neighbour_count", "deformation_gradient", "strain",
             "equivalent_strain", "density", "xsph"]
    dtypes = [wp.float32, wp.mat33, wp.mat33, wp.int32, wp.mat33, wp.mat33, wp.float32, wp.float32, wp.vec3]
    outputs = [wp.zeros(n, dtype=t, device=device) for t in dtypes]
    wp.launch(compute_deformation, dim=n, device=device,
              inputs=[search.neighbours, positions, array(displacements, wp.vec3),
                      array(np.zeros((n, 3)) if velocities is None else velocities, wp.vec3), masses, densities,
                      launch_volumes(device, masses, densities)[0], array(np.full(n, DENSITY), wp.float32),
                      *no_bodies(n, device), kernel_params(SUPPORT), xsph, int(total_lagrangian), 0],
              outputs=outputs)
    return (search, positions, masses, densities), dict(zip(names, outputs))


def launch_correction(device, x):
    """Shepard sums, correction matrices and neighbour counts of particles at rest, with the
    device inputs the other passes' tests reuse."""
    (search, positions, masses, densities), out = launch_kinematics(device, x, np.zeros_like(x))
    return search, positions, masses, densities, out["shepard_sum"], out["correction"], out["neighbour_count"]


def test_shepard_and_correction_match_reference(device, rng):
    x = jittered_lattice(rng, spacing=SPACING)
    volumes = np.full(x.shape[0], SPACING**3)
    _, _, _, _, shepard, correction, count = launch_correction(device, x)
    ref_shepard, ref_correction, ref_count = shepard_and_correction(x, volumes, SUPPORT)
    np.testing.assert_array_equal(count.numpy(), ref_count)
    np.testing.assert_allclose(shepard.numpy(), ref_shepard, rtol=2e-5)  # float32 sums of ~30 terms
    # L has entries of O(1); corner particles have cond(L) ~ 10, hence a few ulp times that
    np.testing.assert_allclose(correction.numpy(), ref_correction, rtol=0, atol=5e-5 * np.abs(ref_correction).max())


def test_corrected_gradient_reproduces_identity_and_linear_fields(device, rng):
    """sum_j V_j (x_j - x_i) (x) L_i gradW_ij = I, and grad(A x + b) = A exactly, at every particle."""
    x = jittered_lattice(rng, spacing=SPACING)
    n = x.shape[0]
    a = rng.normal(size=(3, 3)) * 1e-2
    b = rng.normal(size=3) * 1e-4
    out = {k: v.numpy() for k, v in launch_kinematics(device, x, x @ a.T + b)[1].items()}

    # the device's L applied to the float64 pair sums reproduces I at every particle
    from reference import pair_geometry

    x_ij, _, _, _, grad = pair_geometry(x, SUPPORT)
    corrected = np.einsum("iab,ijb->ija", out["correction"].astype(np.float64), grad)
    identity = np.einsum("j,ija,ijb->iab", np.full(n, SPACING**3), -x_ij, corrected)
    np.testing.assert_allclose(identity, np.broadcast_to(np.eye(3), (n, 3, 3)), atol=2e-5)  # float32 L entries

    # F = (I - H)^-1, so H = I - F^-1: every particle, corners included; float32 positions
    # carry ~1e-7 relative error per offset
    gradient = np.eye(3) - np.linalg.inv(out["deformation_gradient"].astype(np.float64))
    np.testing.assert_allclose(gradient, np.broadcast_to(a, (n, 3, 3)), rtol=0, atol=2e-4 * np.abs(a).max())
    np.testing.assert_allclose(out["density"], DENSITY / np.linalg.det(np.linalg.inv(np.eye(3) - a)),
                               rtol=1e-5)  # rho0/det F for the affine field, float32


def test_uniform_lattice_interior_is_symmetric(device):
    """On a perfect lattice an interior particle's correction matrix is isotropic (c I)."""
    g = np.stack(np.meshgrid(*[np.arange(7)] * 3, indexing="ij"), axis=-1).reshape(-1, 3) * SPACING
    _, _, _, _, shepard, correction, count = launch_correction(device, g.astype(np.float64))
    centre = 3 * 49 + 3 * 7 + 3
    l_centre = correction.numpy()[centre]
    assert count.numpy()[centre] == 32  # 6 faces, 12 edges, 8 corners, 6 at distance 2 dx < 2.1 dx
    np.testing.assert_allclose(l_centre, l_centre[0, 0] * np.eye(3), atol=1e-6 * l_centre[0, 0])  # round-off


def test_strain_and_tension_only_equivalent_strain(device, rng):
    """For an affine motion the kinematics pass gives the stretch strain V - I of F = V R and the
    Mazars equivalent strain sqrt(sum <e_k>+^2) of its principal strains: zero under pure
    compression."""
    from reference import stretch_strain

    x = jittered_lattice(rng, spacing=SPACING)
    n = x.shape[0]
    for a in (np.diag([-0.01, -0.004, -0.002]), np.diag([0.012, -0.005, 0.003]), rng.normal(size=(3, 3)) * 5e-3,
              np.zeros((3, 3))):
        f = np.eye(3) + a  # reference X = x, current positions F X
        current = x @ f.T
        out = {k: v.numpy() for k, v in launch_kinematics(device, current, current - x)[1].items()}
        strain = stretch_strain(f)
        principal = np.linalg.eigvalsh(strain)
        expected = np.sqrt(np.sum(np.clip(principal, 0, None) ** 2))
        np.testing.assert_allclose(out["strain"], np.broadcast_to(strain, (n, 3, 3)), atol=2e-5)  # float32
        np.testing.assert_allclose(out["equivalent_strain"], expected, atol=3e-5)  # float32 closed-form eigenvalues


def test_total_lagrangian_kinematics_gives_f_equal_i_plus_du_dx(device, rng):
    """Over the reference configuration, u = A X gives F = I + A at every particle."""
    x = jittered_lattice(rng, spacing=SPACING)
    a = rng.normal(size=(3, 3)) * 1e-2
    out = {k: v.numpy() for k, v in launch_kinematics(device, x, x @ a.T, total_lagrangian=True)[1].items()}
    np.testing.assert_allclose(out["deformation_gradient"], np.broadcast_to(np.eye(3) + a, (x.shape[0], 3, 3)),
                               rtol=0, atol=2e-4 * np.abs(a).max())  # float32 offsets, as the UL test
