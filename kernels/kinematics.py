"""Kinematics: deformation gradient, strain, density and the XSPH velocity (docs/theory.md, 'Kinematics';
docs/theory.md, 'Density, volume and the XSPH velocity').

Updated-Lagrangian (the paper's formulation): gradients are taken in the current configuration
x with the corrected kernel gradient of :mod:`~warpsph.kernels.correction`. Total-Lagrangian (the
reference study's): the same loop over the reference configuration X gives du/dX, F = I + du/dX. The displacement
gradient
``H_i = sum_j V_j (u_j - u_i) (x) grad^W_ij`` is ``du/dx = I - F^-1``, so ``F = (I - H)^-1``.
Displacements are carried as their own field (not x - X) to keep float32 digits in u_j - u_i.
The strain is the stretch strain V - I of the polar decomposition F = V R (:func:`stretch_strain`,
docs/theory.md, 'The objective strain'): the paper's sym(F) - I where F has no rotation, and
zero under a rigid rotation.
"""

import warp as wp

from warpsph.kernels.correction import invert_moment
from warpsph.kernels.neighbours import GRID_WALK, TABLE_WALK, Neighbours, listed_in_table
from warpsph.kernels.rigid_motion import interface_offset
from warpsph.kernels.spline import KernelParams, cubic_spline, cubic_spline_pair, inverse_distance, pair_distance

# explicit dynamics never differentiates a step: no adjoint kernels (compiles ~2x faster)
wp.set_module_options({"enable_backward": False})


MIN_JACOBIAN = wp.constant(1.0e-3)
"""det(I - H) below this means an inverted or torn neighbourhood; F is then left at I."""


STRETCH_ITERATIONS = 6
"""Newton iterations of :func:`stretch_strain`: from its start they reach float32 round-off for
every principal stretch between 0.1 and 15 (docs/theory.md, 'The objective strain')."""


@wp.func
def stretch_strain(displacement_gradient: wp.mat33):
    """The corotational strain V - I [-] of F = I + G (G the ``displacement_gradient`` F - I),
    with V the left stretch of the polar decomposition F = V R: symmetric, rotation-invariant in
    its principal values, and sym(F) - I to first order (the paper's small strain) wherever F has
    no rotation, as in the uniaxial bar, where it is exact.

    V - I = B solves (I + B)^2 = F F^T = I + C with C = G + G^T + G G^T, formed from G without the
    cancellation of F F^T - I; Newton's iteration B <- (B^2 + C)(2 (I + B))^-1 from B = C/2 keeps
    every iterate a function of C (so they commute, and B stays symmetric up to the rounding that
    each step's symmetrisation removes) and converges quadratically from above to the positive root
    of each principal value, a fixed number of steps (no data-dependent loop, so its adjoint is
    exact)."""
    identity = wp.identity(n=3, dtype=wp.float32)
    c = displacement_gradient + wp.transpose(displacement_gradient) \
        + displacement_gradient * wp.transpose(displacement_gradient)
    b = 0.5 * c
    for _ in range(STRETCH_ITERATIONS):
        b = (b * b + c) * wp.inverse(2.0 * (identity + b))
        b = 0.5 * (b + wp.transpose(b))
    return b


@wp.func
def symmetric_eigenvalues(a: wp.mat33):
    """Eigenvalues of a symmetric 3x3 matrix in closed form (the trigonometric solution of the
    characteristic cubic, Smith 1961): no iteration, unlike a Jacobi sweep."""
    p1 = a[0, 1] * a[0, 1] + a[0, 2] * a[0, 2] + a[1, 2] * a[1, 2]
    q = (a[0, 0] + a[1, 1] + a[2, 2]) / 3.0
    d0 = a[0, 0] - q
    d1 = a[1, 1] - q
    d2 = a[2, 2] - q
    p2 = d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1
    result = wp.vec3(a[0, 0], a[1, 1], a[2, 2])
    if p2 > 1.0e-30:
        p = wp.sqrt(p2 / 6.0)
        b = (a - q * wp.identity(n=3, dtype=wp.float32)) / p
        r = wp.clamp(0.5 * wp.determinant(b), -1.0, 1.0)
        phi = wp.acos(r) / 3.0
        e0 = q + 2.0 * p * wp.cos(phi)
        e2 = q + 2.0 * p * wp.cos(phi + 2.0943951023931953)
        result = wp.vec3(e0, 3.0 * q - e0 - e2, e2)
    return result


@wp.func
def tensile_equivalent_strain(strain: wp.mat33):
    """Mazars equivalent strain sqrt(sum <e_k>+^2) over the principal strains e_k [-].

    Only the tensile principal strains count, so compression never drives damage; in the
    uniaxial bar it is the axial strain when that is tensile.
    """
    principal = symmetric_eigenvalues(strain)
    total = wp.float32(0.0)
    for k in range(3):
        e = wp.max(principal[k], 0.0)
        total += e * e
    return wp.sqrt(total)


@wp.func
def jacobi_rotation(a: wp.mat33, v: wp.mat33, p: wp.int32, q: wp.int32):
    """One Jacobi rotation that zeroes a[p, q] of a symmetric a, with v's columns rotated alike:
    (a', v') = (J^T a J, v J) (Golub & Van Loan, algorithm 8.4.1)."""
    apq = a[p, q]
    result_a = a
    result_v = v
    if wp.abs(apq) > 1.0e-12 * (wp.abs(a[p, p]) + wp.abs(a[q, q])) + 1.0e-30:
        theta = (a[q, q] - a[p, p]) / (2.0 * apq)
        t = wp.sign(theta) / (wp.abs(theta) + wp.sqrt(theta * theta + 1.0))
        if theta == 0.0:
            t = 1.0
        c = 1.0 / wp.sqrt(t * t + 1.0)
        s = t * c
        rotation = wp.identity(n=3, dtype=wp.float32)
        rotation[p, p] = c
        rotation[q, q] = c
        rotation[p, q] = s
        rotation[q, p] = -s
        result_a = wp.transpose(rotation) * a * rotation
        result_v = v * rotation
    return result_a, result_v


@wp.func
def tensile_part(strain: wp.mat33):
    """The tensile part eps_+ = sum_k <e_k>+ n_k (x) n_k of a symmetric strain [-], with the
    principal directions n_k of cyclic Jacobi sweeps: unlike the closed-form eigenvalues'
    derivatives it is defined where principal strains coincide, as e_yy = e_zz everywhere in
    the nu = 0 bar."""
    a = strain
    v = wp.identity(n=3, dtype=wp.float32)
    for sweep in range(6):  # quadratic convergence: float32 is exhausted after three or four
        a, v = jacobi_rotation(a, v, 0, 1)
        a, v = jacobi_rotation(a, v, 0, 2)
        a, v = jacobi_rotation(a, v, 1, 2)
    positive = wp.mat33(0.0)
    for k in range(3):
        n_k = wp.vec3(v[0, k], v[1, k], v[2, k])
        positive += wp.max(a[k, k], 0.0) * wp.outer(n_k, n_k)
    return positive


@wp.func_grad(tensile_equivalent_strain)
def adjoint_tensile_equivalent_strain(strain: wp.mat33, adj_equivalent: wp.float32):
    """d eps_eq / d eps = eps_+ / eps_eq (the gradient of a spectral function: each principal
    strain's derivative is its direction's projector), 0 where no principal strain is tensile.
    Replaces the adjoint of the closed-form eigenvalues, whose acos is singular at coinciding
    principal strains (only differentiable builds compile it, warpsph.calibration.adjoint)."""
    positive = tensile_part(strain)
    norm = wp.sqrt(wp.ddot(positive, positive))
    if norm > 0.0:
        wp.adjoint[strain] += positive * (adj_equivalent / norm)


@wp.kernel
def compute_volumes(
    masses: wp.array(dtype=wp.float32),
    densities: wp.array(dtype=wp.float32),
    shepard_sum: wp.array(dtype=wp.float32),
    kernel: KernelParams,
    # outputs
    volumes: wp.array(dtype=wp.float32),
    neighbour_share: wp.array(dtype=wp.float32),
):
    """V_i = m_i / rho_i [m^3] and the neighbours' share of the Shepard sum N_i = S_i - V_i W(0)
    [-]: the per-particle factors of the kinematics and momentum pair loops, computed once per
    particle rather than once per pair (in the updated-Lagrangian step both passes take the
    volumes of the step's starting densities)."""
    i = wp.tid()
    volume = masses[i] / densities[i]
    volumes[i] = volume
    neighbour_share[i] = shepard_sum[i] - volume * cubic_spline(0.0, kernel)


@wp.struct
class DeformationSums:
    """The kinematics loop's sums over the neighbours of one particle."""

    shepard_sum: wp.float32
    """S_i = sum_j V_j W_ij [-]."""
    moment: wp.mat33
    """sum_j V_j grad W_ij (x) (x_j - x_i) [-], whose inverse is L_i."""
    moment_deficit: wp.mat33
    """sum_j t_j V_j grad W_ij (x) (x_j - x_i) over the neighbours seen at an interface crossing
    [-]: what ``moment`` lacks of the plain moment over the neighbours' own centres, whose
    inverse the momentum pass takes (docs/theory_specimens.md, 'Where the interface lies')."""
    raw_gradient: wp.mat33
    """sum_j V_j (u_j - u_i) (x) grad W_ij [-], the displacement gradient before L_i."""
    smoothing: wp.vec3
    """sum_j (2 m_j / (rho_i + rho_j)) W_ij (v_j - v_i) [m/s], the XSPH sum."""
    count: wp.int32
    """Neighbours inside the support, self excluded."""


@wp.func
def add_deformation_pair(
    sums: DeformationSums,
    i: wp.int32,
    j: wp.int32,
    x_i: wp.vec3,
    u_i: wp.vec3,
    v_i: wp.vec3,
    rho_i: wp.float32,
    material_i: wp.int32,
    sees_bodies: wp.bool,
    sees_materials: wp.bool,
    reuse: wp.bool,
    total_lagrangian: wp.int32,
    positions: wp.array(dtype=wp.vec3),
    displacements: wp.array(dtype=wp.vec3),
    velocities: wp.array(dtype=wp.vec3),
    masses: wp.array(dtype=wp.float32),
    densities: wp.array(dtype=wp.float32),
    volumes: wp.array(dtype=wp.float32),
    body_id: wp.array(dtype=wp.int32),
    material_id: wp.array(dtype=wp.int32),
    interface_distance: wp.array(dtype=wp.float32),
    body_rotation: wp.array(dtype=wp.quat),
    one_sided_gradient: wp.array(dtype=wp.mat33),
    kernel: KernelParams,
):
    """``sums`` with neighbour j's terms added if j lies inside the support (with ``reuse``, the
    normalisation's are left out: they are read back). A rigid neighbour j of a deformable i
    enters the displacement gradient where the segment from x_j to x_i crosses the interface,
    at y = x_j + t x_ij with t = d_j / (d_i + d_j) of the two interface distances, with the
    body's displacement there (docs/theory_specimens.md, 'Where the interface lies'): its
    moment term is (1 - t) times the plain one, its displacement u_j + u(y) - u(x_j). A deformable
    neighbour j of another material than i's (``material_i``) is seen at its crossing likewise,
    with the displacement its own material's field gives there, u_j + H_j (y - x_j) with H_j its
    one-sided gradient (kernels.interfaces.compute_one_sided_gradients; docs/theory_specimens.md,
    'Between two deformable materials'). ``sees_bodies``, ``sees_materials``: i is deformable
    and the model has bodies, materials that meet (a compile-time False in the kernels of a model
    without, so that their loop keeps its registers)."""
    x_ij = x_i - positions[j]
    r = pair_distance(x_ij)
    if r < kernel.support_radius:
        rho_j = densities[j]
        volume_j = volumes[j]
        # the self pair (r = 0) has a zero gradient: the spline is flat there
        spline = cubic_spline_pair(r, inverse_distance(r), kernel)
        w = spline[0]
        grad_w = x_ij * spline[1]
        u_j = displacements[j]
        seen_at = wp.float32(1.0)  # the share of x_j - x_i up to where j is seen from i
        if sees_bodies:
            body_j = body_id[j]
            if body_j >= 0:
                d_j = interface_distance[j]
                t = d_j / (interface_distance[i] + d_j)
                seen_at = 1.0 - t
                u_j = u_j + interface_offset(body_rotation[body_j], t * x_ij, total_lagrangian)
            elif sees_materials:
                if material_id[j] != material_i:
                    d_j = interface_distance[j]
                    t = d_j / (interface_distance[i] + d_j)
                    seen_at = 1.0 - t
                    u_j = u_j + one_sided_gradient[j] * (t * x_ij)
        if not reuse:
            sums.shepard_sum += volume_j * w
            sums.moment += (seen_at * volume_j) * wp.outer(grad_w, -x_ij)  # grad W_ij (x) (y_j - x_i)
            if seen_at < 1.0:  # a pair seen at an interface crossing
                sums.moment_deficit += ((1.0 - seen_at) * volume_j) * wp.outer(grad_w, -x_ij)
            if j != i:
                sums.count += 1
        sums.raw_gradient += volume_j * wp.outer(u_j - u_i, grad_w)
        sums.smoothing += (2.0 * masses[j] / (rho_i + rho_j)) * w * (velocities[j] - v_i)
    return sums


@wp.func
def finish_deformation(
    i: wp.int32,
    sums: DeformationSums,
    reuse: wp.bool,
    total_lagrangian: wp.int32,
    xsph_coefficient: wp.float32,
    reference_densities: wp.array(dtype=wp.float32),
    shepard_sum: wp.array(dtype=wp.float32),
    correction: wp.array(dtype=wp.mat33),
    neighbour_count: wp.array(dtype=wp.int32),
    deformation_gradient: wp.array(dtype=wp.mat33),
    strain: wp.array(dtype=wp.mat33),
    equivalent_strain: wp.array(dtype=wp.float32),
    new_densities: wp.array(dtype=wp.float32),
    xsph_velocity: wp.array(dtype=wp.vec3),
    rigid_i: wp.bool,
    body_id: wp.array(dtype=wp.int32),
    body_rotation: wp.array(dtype=wp.quat),
    with_interfaces: wp.bool,
    interface_correction: wp.array(dtype=wp.mat33),
):
    """Particle i's fields from its sums: L_i (or the stored one with ``reuse``), F_i, the
    strain, the equivalent strain, the density and the XSPH velocity. A rigid particle's F is
    its body's rotation, its strain zero and its density rho0: the body does not deform, whatever
    the matrix beside it (its sums serve its correction matrix only, which its extrapolated
    stress uses). ``with_interfaces``: the gradient takes L~_i of the moment with the pairs seen
    at interface crossings (stored in ``interface_correction``), and ``correction`` holds the
    plain L_i over the neighbours' own centres, which the momentum pass takes
    (docs/theory_specimens.md, 'Where the interface lies')."""
    l_i = wp.mat33(0.0)
    if reuse:
        l_i = correction[i]
        if with_interfaces:
            l_i = interface_correction[i]
    else:
        l_i = invert_moment(sums.moment)
        shepard_sum[i] = sums.shepard_sum
        correction[i] = l_i
        neighbour_count[i] = sums.count
        if with_interfaces:
            interface_correction[i] = l_i
            correction[i] = invert_moment(sums.moment + sums.moment_deficit)
    displacement_gradient = sums.raw_gradient * wp.transpose(l_i)
    identity = wp.identity(n=3, dtype=wp.float32)
    f = identity
    g = wp.mat33(0.0)  # F - I
    if total_lagrangian != 0:
        g = displacement_gradient
        f = identity + g
    else:
        inverse_f = identity - displacement_gradient
        if wp.determinant(inverse_f) > MIN_JACOBIAN:
            f = wp.inverse(inverse_f)
            g = f * displacement_gradient  # F - I = F H exactly, without the cancellation of F - I
    e = wp.mat33(0.0)
    if rigid_i:
        f = wp.quat_to_matrix(body_rotation[body_id[i]])
    else:
        e = stretch_strain(g)

    deformation_gradient[i] = f
    strain[i] = e
    equivalent_strain[i] = tensile_equivalent_strain(e)
    new_densities[i] = reference_densities[i] / wp.determinant(f)
    xsph_velocity[i] = xsph_coefficient * sums.smoothing


def deformation_kernel(walk: str, with_interfaces: bool):
    """The kinematics pass for the particles the neighbour table lists (TABLE_WALK) or for the
    others (GRID_WALK: a row that overflows the table, or every particle where there is none),
    through the hash grid, whose query state would cost the table loop registers, threads per
    SM, for a rare case; a compile-time choice (kernels.momentum.variational_kernel), as is
    ``with_interfaces``, the interface terms of rigid bodies and of materials that meet
    (:func:`add_deformation_pair`), whose registers the table loop of a one-material model need
    not hold (``tools/kernel_registers.py``)."""

    @wp.kernel
    def compute(
        neighbours: Neighbours,
        positions: wp.array(dtype=wp.vec3),
        displacements: wp.array(dtype=wp.vec3),
        velocities: wp.array(dtype=wp.vec3),
        masses: wp.array(dtype=wp.float32),
        densities: wp.array(dtype=wp.float32),
        volumes: wp.array(dtype=wp.float32),
        reference_densities: wp.array(dtype=wp.float32),
        body_id: wp.array(dtype=wp.int32),
        material_id: wp.array(dtype=wp.int32),
        interface_distance: wp.array(dtype=wp.float32),
        body_rotation: wp.array(dtype=wp.quat),
        one_sided_gradient: wp.array(dtype=wp.mat33),
        kernel: KernelParams,
        xsph_coefficient: wp.float32,
        total_lagrangian: wp.int32,
        reuse_normalisation: wp.int32,
        # outputs (shepard_sum, correction, interface_correction and neighbour_count are inputs when
        # reuse_normalisation = 1)
        shepard_sum: wp.array(dtype=wp.float32),
        correction: wp.array(dtype=wp.mat33),
        interface_correction: wp.array(dtype=wp.mat33),
        neighbour_count: wp.array(dtype=wp.int32),
        deformation_gradient: wp.array(dtype=wp.mat33),
        strain: wp.array(dtype=wp.mat33),
        equivalent_strain: wp.array(dtype=wp.float32),
        new_densities: wp.array(dtype=wp.float32),
        xsph_velocity: wp.array(dtype=wp.vec3),
    ):
        """One neighbour loop for the Shepard sum S_i, the correction matrix L_i and the neighbour
        count (:mod:`~warpsph.kernels.correction`, self excluded from the count), then F_i,
        strain_i, equivalent strain_i, density rho0_i/det F_i [kg/m^3] (rho0_i of i's material) and the XSPH term
        ``eps_X sum_j (m_j / rho_ij) (v_j - v_i) W_ij`` [m/s] with rho_ij the pair mean density.
        ``volumes`` are m / rho of ``densities`` (:func:`compute_volumes`).

        Updated-Lagrangian (``total_lagrangian`` = 0): positions and densities are the current
        ones, the gradient is du/dx and F = (I - H)^-1. Total-Lagrangian (1): positions are the
        reference ones and densities rho0, the gradient is du/dX and F = I + H. Its S_i, L_i and
        neighbour count never change, so after the first evaluation the solver passes
        ``reuse_normalisation`` = 1: they are read back instead of summed again.

        The displacement gradient needs L_i, which needs the whole loop: but
        ``(u_j - u_i) (x) (L_i gradW) = [(u_j - u_i) (x) gradW] L_i^T``, so the loop sums the raw
        gradient and one matrix product per particle applies L_i afterwards.

        For the particles of this kernel's walk (:func:`deformation_kernel`)."""
        i = wp.tid()
        if listed_in_table(neighbours, i) != wp.static(walk == TABLE_WALK):
            return
        x_i = positions[i]
        u_i = displacements[i]
        v_i = velocities[i]
        rho_i = densities[i]
        reuse = reuse_normalisation != 0
        rigid_i = False
        sees_interfaces = False
        material_i = int(0)
        if wp.static(with_interfaces):
            rigid_i = body_id[i] >= 0
            sees_interfaces = not rigid_i
            material_i = material_id[i]
        sums = DeformationSums()
        if wp.static(walk == TABLE_WALK):
            for k in range(neighbours.count[i]):
                j = neighbours.table[k, i]
                sums = add_deformation_pair(sums, i, j, x_i, u_i, v_i, rho_i, material_i, sees_interfaces,
                                            sees_interfaces, reuse, total_lagrangian, positions, displacements,
                                            velocities, masses, densities, volumes, body_id, material_id,
                                            interface_distance, body_rotation, one_sided_gradient, kernel)
        else:
            query = wp.hash_grid_query(neighbours.grid, x_i, neighbours.query_radius)
            j = int(0)
            while wp.hash_grid_query_next(query, j):  # in the grid's order
                sums = add_deformation_pair(sums, i, j, x_i, u_i, v_i, rho_i, material_i, sees_interfaces,
                                            sees_interfaces, reuse, total_lagrangian, positions, displacements,
                                            velocities, masses, densities, volumes, body_id, material_id,
                                            interface_distance, body_rotation, one_sided_gradient, kernel)
        finish_deformation(i, sums, reuse, total_lagrangian, xsph_coefficient, reference_densities, shepard_sum,
                           correction, neighbour_count, deformation_gradient, strain, equivalent_strain, new_densities,
                           xsph_velocity, rigid_i, body_id, body_rotation, wp.static(with_interfaces),
                           interface_correction)

    return compute


compute_deformation = deformation_kernel(TABLE_WALK, False)
"""The kinematics pass for the particles the neighbour table lists, in a model without rigid bodies."""
compute_deformation_from_grid = deformation_kernel(GRID_WALK, False)
"""The same for the others, through the hash grid."""
compute_deformation_with_interfaces = deformation_kernel(TABLE_WALK, True)
"""The kinematics pass for the particles the neighbour table lists, in a model with rigid bodies or
materials that meet."""
compute_deformation_with_interfaces_from_grid = deformation_kernel(GRID_WALK, True)
"""The same for the others, through the hash grid."""
