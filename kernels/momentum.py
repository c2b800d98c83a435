"""Momentum balance (docs/theory.md, 'The momentum balance') with the corrected kernel gradient, and artificial
viscosity.

``positions`` and ``densities`` are the configuration the neighbours and gradients live in:
the current one (updated-Lagrangian, stress = Cauchy sigma) or the reference one with rho0
(total-Lagrangian, stress = first Piola-Kirchhoff P); ``current_positions`` are always the
current ones, for the hourglass control.

Three forms of ``rho dv/dt = div sigma``, with ``grad^W_ij = L_i grad W_ij``:

- difference form: ``dv_i/dt = (1/rho_i) sum_j V_j (sigma_j - sigma_i) grad^W_ij``,
  first-order consistent (exact for a linear stress field), not pairwise antisymmetric.
- symmetric form: ``dv_i/dt = sum_j m_j (sigma_i/rho_i^2 + sigma_j/rho_j^2) grad^W_ij``; with the
  corrected gradient it is not pairwise antisymmetric either (``L_i grad W_ij != -L_j grad W_ji``).
- variational form (default): ``dv_i/dt = (1/rho_i) sum_j V_j (sigma_i L_i + sigma_j L_j) grad W_ij``,
  the negative transpose of the strain operator of :mod:`~warpsph.kernels.kinematics`: the force
  is minus the derivative of the discrete elastic energy sum_i V_i eps_i:sigma_i/2, so the pair
  terms are antisymmetric and the scheme cannot gain energy. Momentum is conserved exactly: a free
  bar keeps its momentum to 5e-8 of what its particles exchange, against 2e-3 (symmetric) and
  1e-1 (difference) for the other two (tests/test_conservation.py). With a symmetric Cauchy stress
  (the corotational law) and each particle's correction matrix formed over the pairs its sum runs
  over, it conserves angular momentum too (docs/theory.md, 'Angular momentum').
  The difference form, whose operator is not the transpose of the strain operator near a
  boundary, grows an odd-even instability beside the driven layers of the 3D bar.

Artificial viscosity (Monaghan's linear term), acting on approaching *and* separating pairs so
that it also damps the odd-even mode at a tensile front (docs/theory_bar_problem.md, 'What a 1D prototype of the pipeline
showed'):
``Pi_ij = -alpha c l mu_ij / rho_ij``, ``mu_ij = l v_ij.x_ij / (r^2 + 0.01 l^2)`` with l half the
support radius (Monaghan's smoothing length for this spline, so alpha keeps its usual scale), added as
``-sum_j m_j Pi_ij grad W_ij`` with the uncorrected, antisymmetric gradient so it conserves
momentum. It is scaled by the pair's remaining stiffness ``min(E(D_i)/E0_i, E(D_j)/E0_j)`` (eq. 9):
an open crack transmits no viscous tension, and the two damage models, whose E(D(eps)) are equal,
get the same stabilisation.

Hourglass control (Ganzenmueller, CMAME 286, 2015), adapted to the updated-Lagrangian form:
the corrected gradient cannot see a non-affine (odd-even, zero-energy) displacement, and under
tension the geometric stiffness of updated-Lagrangian SPH makes such a mode grow (the tensile
instability). For each pair the separation that F predicts is compared with the actual one,
``delta_ij = ((F_i + F_j) X_ji / 2 - x_ji) . x_ji / |x_ji|`` with ``X_ji = X_j - X_i``,
``x_ji = x_j - x_i``, and a central pair force
``f_i = -gamma E0 sum_j V_i V_j w_ij delta_ij / |X_ji|^2 * x_ji / |x_ji|`` restores the affine
motion. The weight ``w_ij = 2 W_ij / (N_i + N_j)`` is the kernel normalised by the neighbours'
share of the Shepard sum, ``N_i = S_i - V_i W(0)``, so that gamma means the same stiffness
whether the support holds 6 neighbours (support/dx = 1.26, where sum_j V_j W_ij is 0.14) or 60
(0.84). It vanishes for any linear displacement field (so it keeps first-order consistency),
is pairwise antisymmetric (momentum is conserved) and scaled by the same remaining stiffness.
Its mismatch is a difference of two separations of about dx: in float32 each carries the
rounding of the particles' coordinates, ~1e-7 |x|, which at small strain is not small beside the
strain's own share eps dx (a 40-voxel box at eps = 1e-4: 5%). ``hourglass_from_displacements``
forms it as ((F_i + F_j)/2 - I) X_ji - (u_j - u_i) from the displacements integrated on their own,
the same quantity without the cancellation (off by default: the bar keeps its arithmetic).

Two materials in one pair (:func:`pair_constants`): the viscosity takes the mean of the two P-wave
speeds, ``c_ij = (c_i + c_j) / 2`` (Monaghan's pair mean), and the hourglass force the harmonic
mean of the two moduli, ``E_ij = 2 E_i E_j / (E_i + E_j)``, the stiffness of a bond whose halves lie
in either material, springs in series: a stiff inclusion does not stiffen the soft side's bonds.
A pair with a rigid side (kernels.bodies; a rigid row has E = c = 0) takes the deformable side's
c and E: the bond's only compliance is the matrix half's. Both rules are symmetric in i and j, so
the pair terms stay antisymmetric, and a pair of one material
takes that material's own value by a branch, not through the formula, which float32 need not
round back to it: a one-material body is bit for bit what it was before the table.
"""

import warp as wp

from warpsph.kernels.damage import MaterialParams
from warpsph.kernels.neighbours import GRID_WALK, TABLE_WALK, Neighbours, listed_in_table
from warpsph.kernels.spline import KernelParams, cubic_spline_pair, pair_distance

# explicit dynamics never differentiates a step: no adjoint kernels (compiles ~2x faster).
# fast_math: the CUDA build's divisions and square roots approximate (2 ulp, flushed subnormals),
# which this instruction-bound loop spends most of its time on; the CPU build ignores it, and
# the CPU/CUDA comparison of docs/benchmarks.md measures what it changes.
wp.set_module_options({"enable_backward": False, "fast_math": True})


MOMENTUM_DIFFERENCE = wp.constant(0)
MOMENTUM_SYMMETRIC = wp.constant(1)
MOMENTUM_VARIATIONAL = wp.constant(2)


@wp.struct
class MomentumParams:
    """Constants of the momentum pass."""

    form: wp.int32
    """0: difference form, 1: symmetric form, 2: variational form."""
    viscosity_alpha: wp.float32
    """Linear artificial-viscosity coefficient alpha [-]; 0 switches it off."""
    hourglass_coefficient: wp.float32
    """Hourglass-control strength gamma [-]; 0 switches it off."""
    wave_speed: wp.float32
    """P-wave speed of the table's first material [m/s]: a one-material body's c, uniform."""
    youngs_modulus: wp.float32
    """E0 of the table's first material [Pa]: a one-material body's hourglass modulus, uniform."""
    hourglass_from_displacements: wp.int32
    """1: the hourglass mismatch from displacements, ((F_i + F_j)/2 - I) X_ji - (u_j - u_i), and the
    kernels' ``current_positions`` argument holds u; 0: from positions (module docstring)."""


@wp.func
def row_pair_constants(
    material_id_i: wp.int32,
    j: wp.int32,
    material_id: wp.array(dtype=wp.int32),
    materials: wp.array(dtype=MaterialParams),
):
    """(c_ij [m/s], E_ij [Pa]) of particle i and neighbour j from the rows of the material
    table (module docstring); i's own values where j is of i's material."""
    material_id_j = material_id[j]
    c_i = materials[material_id_i].wave_speed
    e_i = materials[material_id_i].youngs_modulus
    constants = wp.vec2(c_i, e_i)
    if material_id_j != material_id_i:
        e_j = materials[material_id_j].youngs_modulus
        c_j = materials[material_id_j].wave_speed
        if e_i == 0.0:  # i rigid (a rigid row has E = c = 0): the deformable side's values
            constants = wp.vec2(c_j, e_j)
        elif e_j != 0.0:
            constants = wp.vec2(0.5 * (c_i + c_j), 2.0 * e_i * e_j / (e_i + e_j))
    return constants


@wp.func
def pair_constants(
    material_id_i: wp.int32,
    j: wp.int32,
    material_id: wp.array(dtype=wp.int32),
    materials: wp.array(dtype=MaterialParams),
    momentum: MomentumParams,
):
    """(c_ij [m/s], E_ij [Pa]) of particle i and neighbour j: the viscosity's wave speed and the
    hourglass modulus (module docstring). A one-material table's values are the uniform ones of
    ``momentum``: no row is loaded, and no per-particle value lives in a register through the
    loop."""
    constants = wp.vec2(momentum.wave_speed, momentum.youngs_modulus)
    if materials.shape[0] > 1:
        constants = row_pair_constants(material_id_i, j, material_id, materials)
    return constants


@wp.func
def pair_stabilisation(
    x_ij: wp.vec3,
    r: wp.float32,
    inverse_r: wp.float32,
    w: wp.float32,
    grad_w: wp.vec3,
    v_ij: wp.vec3,
    m_j: wp.float32,
    density_sum: wp.float32,
    volume_j: wp.float32,
    inverse_rho_i: wp.float32,
    intact: wp.float32,
    constants: wp.vec2,
    ref_ji: wp.vec3,
    x_ji: wp.vec3,
    deformation_sum: wp.mat33,
    share_sum: wp.float32,
    bond_from_pair: wp.int32,
    kernel: KernelParams,
    momentum: MomentumParams,
):
    """Viscous plus hourglass acceleration of particle i from neighbour j [m/s^2]; both scaled
    by the pair's remaining stiffness ``intact``. ``r`` = |x_ij| and ``inverse_r`` its reciprocal
    [1/m], ``w`` = W_ij, ``v_ij`` = v_i - v_j, ``density_sum`` = rho_i + rho_j, ``volume_j`` =
    m_j / rho_j; ``constants`` are the pair's (c_ij, E_ij), ``x_ji`` is x_j - x_i, or u_j - u_i
    with ``momentum.hourglass_from_displacements``; ``bond_from_pair`` = 1 when the configuration
    of the pairs is the hourglass's (updated-Lagrangian, mismatch from positions): then x_ji =
    -x_ij, of length r, and ``x_ji`` is unused. ``deformation_sum`` is F_i + F_j and
    ``share_sum`` N_i + N_j (module docstring). Each term takes one division: its factors are
    gathered over a common denominator."""
    force = wp.vec3(0.0)
    if momentum.viscosity_alpha > 0.0:
        # -m_j Pi_ij grad W with mu_ij and the mean density over one denominator
        length = 0.5 * kernel.support_radius
        force += (intact * m_j * momentum.viscosity_alpha * constants[0] * length * wp.dot(v_ij, x_ij)
                  / ((r * r + 0.01 * length * length) * (0.5 * density_sum))) * grad_w
    if momentum.hourglass_coefficient > 0.0:
        bond = wp.vec3(0.0)
        delta = wp.float32(0.0)
        if bond_from_pair != 0:
            # the separation is the pair's own, x_ji = -x_ij, whose length is r
            bond = x_ij * (-inverse_r)
            delta = wp.dot(0.5 * (deformation_sum * ref_ji) + x_ij, bond)
        elif momentum.hourglass_from_displacements != 0:
            # x_ji holds u_j - u_i: the mismatch without the cancellation of two separations
            separation = ref_ji + x_ji
            bond = separation * (1.0 / wp.length(separation))
            delta = wp.dot(0.5 * ((deformation_sum - 2.0 * wp.identity(n=3, dtype=wp.float32)) * ref_ji) - x_ji, bond)
        else:
            bond = x_ji * (1.0 / wp.length(x_ji))
            delta = wp.dot(0.5 * (deformation_sum * ref_ji) - x_ji, bond)
        # gamma E_ij V_i V_j w_ij delta / |X_ji|^2 over m_i, w_ij = 2 W_ij / (N_i + N_j)
        force -= (intact * momentum.hourglass_coefficient * constants[1] * volume_j * inverse_rho_i * 2.0 * w * delta
                  / (share_sum * wp.dot(ref_ji, ref_ji))) * bond
    return force


@wp.struct
class MomentumParticle:
    """What the variational pair loop keeps of particle i (the thread's own), loaded once."""

    position: wp.vec3
    """x_i in the configuration the pairs are found in [m]."""
    reference_position: wp.vec3
    """X_i [m]."""
    current_position: wp.vec3
    """x_i, or u_i with ``momentum.hourglass_from_displacements`` [m]."""
    deformation_gradient: wp.mat33
    """F_i [-]."""
    velocity: wp.vec3
    """v_i [m/s]."""
    density: wp.float32
    """rho_i [kg/m^3]."""
    inverse_density: wp.float32
    """1 / rho_i [m^3/kg]."""
    stress_correction: wp.mat33
    """sigma_i L_i [Pa]."""
    material_id: wp.int32
    """Row of the material table."""
    body_id: wp.int32
    """Rigid body of i (-1: deformable)."""
    remaining_stiffness: wp.float32
    """E(D_i)/E0 [-]."""
    neighbour_share: wp.float32
    """N_i = S_i - V_i W(0) [-]."""


@wp.func
def load_momentum_particle(
    i: wp.int32,
    positions: wp.array(dtype=wp.vec3),
    current_positions: wp.array(dtype=wp.vec3),
    reference_positions: wp.array(dtype=wp.vec3),
    velocities: wp.array(dtype=wp.vec3),
    densities: wp.array(dtype=wp.float32),
    neighbour_share: wp.array(dtype=wp.float32),
    deformation_gradient: wp.array(dtype=wp.mat33),
    stress_correction: wp.array(dtype=wp.mat33),
    remaining_stiffness: wp.array(dtype=wp.float32),
    material_id: wp.array(dtype=wp.int32),
    body_id: wp.array(dtype=wp.int32),
):
    """Particle i's side of the variational pair terms."""
    p = MomentumParticle()
    p.position = positions[i]
    p.reference_position = reference_positions[i]
    p.current_position = current_positions[i]
    p.deformation_gradient = deformation_gradient[i]
    p.velocity = velocities[i]
    p.density = densities[i]
    p.inverse_density = 1.0 / p.density
    p.stress_correction = stress_correction[i]
    p.material_id = material_id[i]
    p.body_id = body_id[i]
    p.remaining_stiffness = remaining_stiffness[i]
    p.neighbour_share = neighbour_share[i]
    return p


def variational_pair_function(bond_from_pair: bool, constants_from_rows: bool = False):
    """The variational form's pair function for one hourglass separation (see
    :func:`variational_kernel`). ``constants_from_rows``: the pair's c and E always from the
    material table's rows, never from the uniforms of MomentumParams, whose by-value fields a
    differentiable build cannot carry a gradient back to (kernels.differentiable)."""

    @wp.func
    def variational_pair(
        i: wp.int32,
        j: wp.int32,
        p: MomentumParticle,
        positions: wp.array(dtype=wp.vec3),
        current_positions: wp.array(dtype=wp.vec3),
        reference_positions: wp.array(dtype=wp.vec3),
        velocities: wp.array(dtype=wp.vec3),
        masses: wp.array(dtype=wp.float32),
        densities: wp.array(dtype=wp.float32),
        volumes: wp.array(dtype=wp.float32),
        neighbour_share: wp.array(dtype=wp.float32),
        deformation_gradient: wp.array(dtype=wp.mat33),
        stress_correction: wp.array(dtype=wp.mat33),
        remaining_stiffness: wp.array(dtype=wp.float32),
        material_id: wp.array(dtype=wp.int32),
        body_id: wp.array(dtype=wp.int32),
        kernel: KernelParams,
        materials: wp.array(dtype=MaterialParams),
        momentum: MomentumParams,
    ):
        """Neighbour j's terms of dv_i/dt: (V_j (sigma_i L_i + sigma_j L_j) grad W_ij [Pa/m^4 m^3],
        to be divided by rho_i; the viscous and hourglass acceleration [m/s^2]), both zero for j
        outside the support or j = i, the second also for j in i's rigid body.

        The pair takes one square root and one reciprocal for r; everything that depends on one
        particle only (V, N, 1/rho_i, sigma L) is computed once per particle, not once per pair (the
        IEEE divisions and square roots of the pair were most of its instructions)."""
        stress_term = wp.vec3(0.0)
        stabilisation = wp.vec3(0.0)
        x_ij = p.position - positions[j]
        r = pair_distance(x_ij)
        if r < kernel.support_radius and j != i:
            inverse_r = 1.0 / r
            spline = cubic_spline_pair(r, inverse_r, kernel)
            grad_w = x_ij * spline[1]
            volume_j = volumes[j]
            # sigma L stored once per particle; kept for a pair inside one rigid body, whose
            # stress terms carry the torque that balances the non-central pairs across its surface
            stress_term = volume_j * ((p.stress_correction + stress_correction[j]) * grad_w)
            if p.body_id < 0 or body_id[j] != p.body_id:
                # central and antisymmetric: inside one body they cancel, so they are not formed
                intact = wp.min(p.remaining_stiffness, remaining_stiffness[j])
                constants = wp.vec2(0.0)
                if wp.static(constants_from_rows):
                    constants = row_pair_constants(p.material_id, j, material_id, materials)
                else:
                    constants = pair_constants(p.material_id, j, material_id, materials, momentum)
                ref_ji = reference_positions[j] - p.reference_position
                x_ji = wp.vec3(0.0)
                if wp.static(not bond_from_pair):
                    x_ji = current_positions[j] - p.current_position
                stabilisation = pair_stabilisation(x_ij, r, inverse_r, spline[0], grad_w, p.velocity - velocities[j],
                                                   masses[j], p.density + densities[j], volume_j, p.inverse_density,
                                                   intact, constants, ref_ji, x_ji,
                                                   p.deformation_gradient + deformation_gradient[j],
                                                   p.neighbour_share + neighbour_share[j],
                                                   wp.static(int(bond_from_pair)), kernel, momentum)
        return stress_term, stabilisation

    return variational_pair


def variational_kernel(bond_from_pair: bool, walk: str):
    """A kernel of the variational momentum form, built for one hourglass separation and one
    neighbour walk (both compile-time choices, not branches: a GPU thread holds the registers of
    every branch, and registers are what limits the threads an SM holds).

    ``bond_from_pair``: the separation is the pairs' own (updated-Lagrangian, mismatch from
    positions: x_ji = -x_ij), else ``current_positions``' (total-Lagrangian, or the mismatch from
    displacements); the other separations' code cost the loop 18 registers for sm_90 (114
    against 96, ``tools/kernel_sass.py``). ``walk``: TABLE_WALK serves the particles the
    neighbour table lists, GRID_WALK the others (a row that overflows the table, or every
    particle where there is none) through the hash grid, whose query state would cost the table
    loop registers for a rare case. The solver launches the table kernel and, where a row may
    overflow, the grid kernel (:func:`acceleration_kernels`)."""

    variational_pair = variational_pair_function(bond_from_pair)

    @wp.kernel
    def compute(
        neighbours: Neighbours,
        positions: wp.array(dtype=wp.vec3),
        current_positions: wp.array(dtype=wp.vec3),
        reference_positions: wp.array(dtype=wp.vec3),
        velocities: wp.array(dtype=wp.vec3),
        masses: wp.array(dtype=wp.float32),
        densities: wp.array(dtype=wp.float32),
        volumes: wp.array(dtype=wp.float32),
        neighbour_share: wp.array(dtype=wp.float32),
        correction: wp.array(dtype=wp.mat33),
        deformation_gradient: wp.array(dtype=wp.mat33),
        stress_cauchy: wp.array(dtype=wp.mat33),
        stress_correction: wp.array(dtype=wp.mat33),
        remaining_stiffness: wp.array(dtype=wp.float32),
        material_id: wp.array(dtype=wp.int32),
        body_id: wp.array(dtype=wp.int32),
        kernel: KernelParams,
        materials: wp.array(dtype=MaterialParams),
        momentum: MomentumParams,
        # outputs
        acceleration: wp.array(dtype=wp.vec3),
    ):
        """dv_i/dt [m/s^2] of the variational form, artificial viscosity and hourglass control
        (``variational_pair``) for the particles of this kernel's walk (:func:`variational_kernel`).

        ``volumes`` (V = m / rho of ``densities``) and ``neighbour_share`` (N = S - V W(0)) come
        from :func:`~warpsph.kernels.kinematics.compute_volumes`.

        The form is its own kernel, not a branch of one kernel for all three: a GPU thread holds
        the registers of every branch (152 registers per thread for sm_90 for all three forms in
        one kernel, 118 for this one when it was split), which doubles the threads an SM can
        hold. ``correction`` and ``stress_cauchy`` are unused here; the signature is shared with
        :func:`compute_acceleration_collocated`."""
        i = wp.tid()
        if listed_in_table(neighbours, i) != wp.static(walk == TABLE_WALK):
            return
        p = load_momentum_particle(i, positions, current_positions, reference_positions, velocities, densities,
                                   neighbour_share, deformation_gradient, stress_correction, remaining_stiffness,
                                   material_id, body_id)
        stress_sum = wp.vec3(0.0)
        total = wp.vec3(0.0)
        if wp.static(walk == TABLE_WALK):
            for k in range(neighbours.count[i]):
                j = neighbours.table[k, i]
                stress_term, stabilisation = variational_pair(
                    i, j, p, positions, current_positions, reference_positions, velocities, masses, densities,
                    volumes, neighbour_share, deformation_gradient, stress_correction, remaining_stiffness,
                    material_id, body_id, kernel, materials, momentum)
                stress_sum += stress_term
                total += stabilisation
        else:
            query = wp.hash_grid_query(neighbours.grid, p.position, neighbours.query_radius)
            j = int(0)
            while wp.hash_grid_query_next(query, j):  # in the grid's order
                stress_term, stabilisation = variational_pair(
                    i, j, p, positions, current_positions, reference_positions, velocities, masses, densities,
                    volumes, neighbour_share, deformation_gradient, stress_correction, remaining_stiffness,
                    material_id, body_id, kernel, materials, momentum)
                stress_sum += stress_term
                total += stabilisation
        acceleration[i] = stress_sum * p.inverse_density + total

    return compute


compute_acceleration = variational_kernel(True, TABLE_WALK)
"""The variational form where the hourglass bond is the pair's own (the default physics), the table's particles."""
compute_acceleration_from_grid = variational_kernel(True, GRID_WALK)
"""The same for the particles the table does not list."""
compute_acceleration_separated = variational_kernel(False, TABLE_WALK)
"""The variational form that takes the hourglass separation from ``current_positions``, the table's particles."""
compute_acceleration_separated_from_grid = variational_kernel(False, GRID_WALK)
"""The same for the particles the table does not list."""


def acceleration_kernels(form: str, bond_from_pair: bool) -> tuple:
    """The momentum kernels a solver launches, in order, for a momentum form ("variational",
    "symmetric", "difference") and hourglass separation (see :func:`variational_kernel`)."""
    if form != "variational":
        return (compute_acceleration_collocated,)
    if bond_from_pair:
        return compute_acceleration, compute_acceleration_from_grid
    return compute_acceleration_separated, compute_acceleration_separated_from_grid


@wp.kernel
def compute_acceleration_collocated(
    neighbours: Neighbours,
    positions: wp.array(dtype=wp.vec3),
    current_positions: wp.array(dtype=wp.vec3),
    reference_positions: wp.array(dtype=wp.vec3),
    velocities: wp.array(dtype=wp.vec3),
    masses: wp.array(dtype=wp.float32),
    densities: wp.array(dtype=wp.float32),
    volumes: wp.array(dtype=wp.float32),
    neighbour_share: wp.array(dtype=wp.float32),
    correction: wp.array(dtype=wp.mat33),
    deformation_gradient: wp.array(dtype=wp.mat33),
    stress_cauchy: wp.array(dtype=wp.mat33),
    stress_correction: wp.array(dtype=wp.mat33),
    remaining_stiffness: wp.array(dtype=wp.float32),
    material_id: wp.array(dtype=wp.int32),
    body_id: wp.array(dtype=wp.int32),
    kernel: KernelParams,
    materials: wp.array(dtype=MaterialParams),
    momentum: MomentumParams,
    # outputs
    acceleration: wp.array(dtype=wp.vec3),
):
    """dv_i/dt [m/s^2] of the difference or the symmetric form (``momentum.form``), both with the
    corrected gradient L_i grad W_ij, plus viscosity and hourglass control."""
    i = wp.tid()
    x_i = positions[i]
    ref_i = reference_positions[i]
    cur_i = current_positions[i]
    f_i = deformation_gradient[i]
    v_i = velocities[i]
    rho_i = densities[i]
    inverse_rho_i = 1.0 / rho_i
    sigma_i = stress_cauchy[i]
    l_i = correction[i]
    material_id_i = material_id[i]
    body_i = body_id[i]
    stiffness_i = remaining_stiffness[i]
    share_i = neighbour_share[i]
    h = kernel.support_radius
    total = wp.vec3(0.0)

    listed = neighbours.count[i]
    from_table = listed > 0 and listed <= neighbours.table.shape[0]
    query = wp.hash_grid_query(neighbours.grid, x_i, neighbours.query_radius)
    k = int(0)
    j = int(0)
    while True:  # the loop head of kernels/neighbours.py: the table's row, or the grid
        if from_table:
            if k == listed:
                break
            j = neighbours.table[k, i]
            k += 1
        elif not wp.hash_grid_query_next(query, j):
            break
        x_ij = x_i - positions[j]
        r = wp.sqrt(wp.dot(x_ij, x_ij))
        # a pair inside one rigid body moves nothing: its stress terms would torque the body
        if r < h and j != i and (body_i < 0 or body_id[j] != body_i):
            inverse_r = 1.0 / r
            spline = cubic_spline_pair(r, inverse_r, kernel)
            grad_w = x_ij * spline[1]
            corrected = l_i * grad_w
            volume_j = volumes[j]
            rho_j = densities[j]
            intact = wp.min(stiffness_i, remaining_stiffness[j])
            constants = pair_constants(material_id_i, j, material_id, materials, momentum)
            if momentum.form == MOMENTUM_DIFFERENCE:
                total += (volume_j * inverse_rho_i) * ((stress_cauchy[j] - sigma_i) * corrected)
            else:
                total += masses[j] * ((sigma_i * (inverse_rho_i * inverse_rho_i) + stress_cauchy[j] / (rho_j * rho_j))
                                      * corrected)
            ref_ji = reference_positions[j] - ref_i
            x_ji = current_positions[j] - cur_i
            total += pair_stabilisation(x_ij, r, inverse_r, spline[0], grad_w, v_i - velocities[j], masses[j],
                                        rho_i + rho_j, volume_j, inverse_rho_i, intact, constants, ref_ji,
                                        x_ji, f_i + deformation_gradient[j], share_i + neighbour_share[j], 0,
                                        kernel, momentum)

    acceleration[i] = total
