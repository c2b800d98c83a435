"""Momentum balance (BAR.md 3.7) with the corrected kernel gradient, and artificial viscosity.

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
  1e-1 (difference) for the other two (tests/test_conservation.py).
  The difference form, whose operator is not the transpose of the strain operator near a
  boundary, grows an odd-even instability beside the driven layers of the 3D bar.

Artificial viscosity (Monaghan's linear term), acting on approaching *and* separating pairs so
that it also damps the odd-even mode at a tensile front (BAR.md 7):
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
from warpsph.kernels.neighbours import Neighbours
from warpsph.kernels.spline import KernelParams, cubic_spline_pair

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
    hourglass_bond_from_pair: wp.int32
    """1: ``current_positions`` are the ``positions`` the pairs are found in (updated-Lagrangian,
    mismatch from positions), so x_ji = -x_ij and |x_ji| = r: no second gather, no second length."""


@wp.func
def pair_constants(
    material_id_i: wp.int32,
    j: wp.int32,
    material_id: wp.array(dtype=wp.int32),
    materials: wp.array(dtype=MaterialParams),
    momentum: MomentumParams,
):
    """(c_ij [m/s], E_ij [Pa]) of particle i and neighbour j: the viscosity's wave speed and the
    hourglass modulus (module docstring); i's own values where j is of i's material. A
    one-material table's values are the uniform ones of ``momentum``: no row is loaded, and no
    per-particle value lives in a register through the loop."""
    constants = wp.vec2(momentum.wave_speed, momentum.youngs_modulus)
    if materials.shape[0] > 1:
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
    kernel: KernelParams,
    momentum: MomentumParams,
):
    """Viscous plus hourglass acceleration of particle i from neighbour j [m/s^2]; both scaled
    by the pair's remaining stiffness ``intact``. ``r`` = |x_ij| and ``inverse_r`` its reciprocal
    [1/m], ``w`` = W_ij, ``v_ij`` = v_i - v_j, ``density_sum`` = rho_i + rho_j, ``volume_j`` =
    m_j / rho_j; ``constants`` are the pair's (c_ij, E_ij), ``x_ji`` is x_j - x_i, or u_j - u_i
    with ``momentum.hourglass_from_displacements`` (unused when the separation is the pair's own,
    ``momentum.hourglass_bond_from_pair``), ``deformation_sum`` is F_i + F_j and ``share_sum``
    N_i + N_j (module docstring). Each term takes one division: its factors are gathered over a
    common denominator."""
    force = wp.vec3(0.0)
    if momentum.viscosity_alpha > 0.0:
        # -m_j Pi_ij grad W with mu_ij and the mean density over one denominator
        length = 0.5 * kernel.support_radius
        force += (intact * m_j * momentum.viscosity_alpha * constants[0] * length * wp.dot(v_ij, x_ij)
                  / ((r * r + 0.01 * length * length) * (0.5 * density_sum))) * grad_w
    if momentum.hourglass_coefficient > 0.0:
        bond = wp.vec3(0.0)
        delta = wp.float32(0.0)
        if momentum.hourglass_bond_from_pair != 0:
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


@wp.kernel
def compute_acceleration(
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
    """dv_i/dt [m/s^2] of the variational form, artificial viscosity and hourglass control.

    ``volumes`` (V = m / rho of ``densities``) and ``neighbour_share`` (N = S - V W(0)) come from
    :func:`~warpsph.kernels.kinematics.compute_volumes`: what depends on one particle only is
    computed once per particle, not once per pair, and the pair loop takes one square root and
    one reciprocal for r (its IEEE divisions and square roots were most of its instructions).

    The form is its own kernel, not a branch of one kernel for all three: a GPU thread holds the
    registers of every branch (152 registers per thread for sm_90 for all three forms in one
    kernel, 118 for this one when it was split), which doubles the threads an SM can hold.
    ``correction`` and ``stress_cauchy`` are unused here; the signature is shared with
    :func:`compute_acceleration_collocated`."""
    i = wp.tid()
    x_i = positions[i]
    ref_i = reference_positions[i]
    cur_i = current_positions[i]
    f_i = deformation_gradient[i]
    v_i = velocities[i]
    rho_i = densities[i]
    inverse_rho_i = 1.0 / rho_i
    stress_correction_i = stress_correction[i]
    material_id_i = material_id[i]
    body_i = body_id[i]
    stiffness_i = remaining_stiffness[i]
    share_i = neighbour_share[i]
    h = kernel.support_radius
    stress_sum = wp.vec3(0.0)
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
            volume_j = volumes[j]
            intact = wp.min(stiffness_i, remaining_stiffness[j])
            constants = pair_constants(material_id_i, j, material_id, materials, momentum)
            # V_j (sigma_i L_i + sigma_j L_j) grad W, with sigma L stored once per particle; 1/rho_i after the loop
            stress_sum += volume_j * ((stress_correction_i + stress_correction[j]) * grad_w)
            ref_ji = reference_positions[j] - ref_i
            x_ji = wp.vec3(0.0)
            if momentum.hourglass_bond_from_pair == 0:
                x_ji = current_positions[j] - cur_i
            total += pair_stabilisation(x_ij, r, inverse_r, spline[0], grad_w, v_i - velocities[j], masses[j],
                                        rho_i + densities[j], volume_j, inverse_rho_i, intact, constants, ref_ji,
                                        x_ji, f_i + deformation_gradient[j], share_i + neighbour_share[j],
                                        kernel, momentum)

    acceleration[i] = stress_sum * inverse_rho_i + total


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
            x_ji = wp.vec3(0.0)
            if momentum.hourglass_bond_from_pair == 0:
                x_ji = current_positions[j] - cur_i
            total += pair_stabilisation(x_ij, r, inverse_r, spline[0], grad_w, v_i - velocities[j], masses[j],
                                        rho_i + rho_j, volume_j, inverse_rho_i, intact, constants, ref_ji,
                                        x_ji, f_i + deformation_gradient[j], share_i + neighbour_share[j],
                                        kernel, momentum)

    acceleration[i] = total
