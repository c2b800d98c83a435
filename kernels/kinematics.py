"""Kinematics: deformation gradient, strain, density and the XSPH velocity (BAR.md 3.4, 3.8).

Updated-Lagrangian: gradients are taken in the current configuration x with the corrected
kernel gradient of :mod:`~warpsph.kernels.correction`. The displacement gradient
``H_i = sum_j V_j (u_j - u_i) (x) grad^W_ij`` is ``du/dx = I - F^-1``, so ``F = (I - H)^-1``.
Displacements are carried as their own field (not x - X) to keep float32 digits in u_j - u_i.
"""

import warp as wp

from warpsph.kernels.spline import KernelParams, cubic_spline, cubic_spline_grad

MIN_JACOBIAN = wp.constant(1.0e-3)
"""det(I - H) below this means an inverted or torn neighbourhood; F is then left at I."""


@wp.func
def small_strain(deformation_gradient: wp.mat33):
    """Strain sym(F) - I [-]: the engineering strain of the paper in the uniaxial case."""
    identity = wp.identity(n=3, dtype=wp.float32)
    return 0.5 * (deformation_gradient + wp.transpose(deformation_gradient)) - identity


@wp.func
def tensile_equivalent_strain(strain: wp.mat33):
    """Mazars equivalent strain sqrt(sum <e_k>+^2) over the principal strains e_k [-].

    Only the tensile principal strains count, so compression never drives damage; in the
    uniaxial bar it is the axial strain when that is tensile.
    """
    vectors, principal = wp.eig3(strain)
    total = wp.float32(0.0)
    for k in range(3):
        e = wp.max(principal[k], 0.0)
        total += e * e
    return wp.sqrt(total)


@wp.kernel
def compute_deformation(
    grid: wp.uint64,
    positions: wp.array(dtype=wp.vec3),
    displacements: wp.array(dtype=wp.vec3),
    velocities: wp.array(dtype=wp.vec3),
    masses: wp.array(dtype=wp.float32),
    densities: wp.array(dtype=wp.float32),
    correction: wp.array(dtype=wp.mat33),
    reference_density: wp.float32,
    kernel: KernelParams,
    xsph_coefficient: wp.float32,
    # outputs
    deformation_gradient: wp.array(dtype=wp.mat33),
    strain: wp.array(dtype=wp.mat33),
    equivalent_strain: wp.array(dtype=wp.float32),
    new_densities: wp.array(dtype=wp.float32),
    xsph_velocity: wp.array(dtype=wp.vec3),
):
    """F_i, strain_i, equivalent strain_i, density rho0/det F_i [kg/m^3] and the XSPH term
    ``eps_X sum_j (m_j / rho_ij) (v_j - v_i) W_ij`` [m/s] with rho_ij the pair mean density."""
    i = wp.tid()
    x_i = positions[i]
    u_i = displacements[i]
    v_i = velocities[i]
    rho_i = densities[i]
    raw_gradient = wp.mat33(0.0)
    smoothing = wp.vec3(0.0)

    query = wp.hash_grid_query(grid, x_i, kernel.support_radius)
    j = int(0)
    while wp.hash_grid_query_next(query, j):
        x_ij = x_i - positions[j]
        r = wp.length(x_ij)
        if r < kernel.support_radius:
            rho_j = densities[j]
            raw_gradient += (masses[j] / rho_j) * wp.outer(displacements[j] - u_i, cubic_spline_grad(x_ij, kernel))
            smoothing += (2.0 * masses[j] / (rho_i + rho_j)) * cubic_spline(r, kernel) * (velocities[j] - v_i)

    # (u_j - u_i) (x) (L_i gradW) = [(u_j - u_i) (x) gradW] L_i^T: one matrix product per particle
    displacement_gradient = raw_gradient * wp.transpose(correction[i])
    identity = wp.identity(n=3, dtype=wp.float32)
    inverse_f = identity - displacement_gradient
    f = identity
    if wp.determinant(inverse_f) > MIN_JACOBIAN:
        f = wp.inverse(inverse_f)
    e = small_strain(f)

    deformation_gradient[i] = f
    strain[i] = e
    equivalent_strain[i] = tensile_equivalent_strain(e)
    new_densities[i] = reference_density / wp.determinant(f)
    xsph_velocity[i] = xsph_coefficient * smoothing
