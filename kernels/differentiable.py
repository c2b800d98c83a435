"""Differentiable forms of the three neighbour passes, for the adjoint runs of ``warpsph calibrate``.

Warp's reverse mode replays a dynamic loop's body with the loop-carried values of the last
iteration, so the adjoint of ``sums = add_pair(sums, ...)`` over a table row is wrong (a sum
carried through the loop and then inverted, say: tests/test_adjoint.py shows it on four terms). Here each pass
is split in two, with the physics of the passes' own functions:

- a pair kernel, whose loop carries nothing: each pair's terms, ``add_pair`` of empty sums, are
  added to particle i's slot of a sums array (``wp.atomic_add`` by thread i alone, so the
  forward order is the table's, as in the normal pass);
- a finish kernel with no loop: the passes' per-particle step (the moment matrix's inverse, F,
  the strain, the damage law, the stresses) on those sums.

Only the table walk is served (the adjoint run refuses a row that overflows the table). The
adjoints of the neighbours' reads add into their slots from many threads, so on a GPU a
gradient is reproducible to round-off, not bit for bit; the forward values are not affected.
The normal passes (kernels.kinematics, kernels.damage, kernels.momentum) stay as they are, built
without adjoints.
"""

import warp as wp

from warpsph.kernels.damage import (
    DAMAGE_NONE,
    NONLOCAL_NONE,
    MaterialParams,
    NonlocalSums,
    add_nonlocal_pair,
    finish_damage_and_stress,
    nonlocal_strain_from,
    pcw_beta,
)
from warpsph.kernels.kinematics import DeformationSums, add_deformation_pair, finish_deformation
from warpsph.kernels.momentum import MomentumParams, load_momentum_particle, variational_pair_function
from warpsph.kernels.neighbours import Neighbours
from warpsph.kernels.spline import KernelParams

wp.set_module_options({"enable_backward": True})


@wp.kernel
def deformation_pairs(
    neighbours: Neighbours,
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
    # outputs, zeroed by the caller
    shepard_sum: wp.array(dtype=wp.float32),
    moment: wp.array(dtype=wp.mat33),
    raw_gradient: wp.array(dtype=wp.mat33),
    smoothing: wp.array(dtype=wp.vec3),
    count: wp.array(dtype=wp.int32),
):
    """The kinematics pass's sums (kernels.kinematics.DeformationSums) of particle i over its
    table row, updated-Lagrangian."""
    i = wp.tid()
    x_i = positions[i]
    u_i = displacements[i]
    v_i = velocities[i]
    rho_i = densities[i]
    for k in range(neighbours.count[i]):
        j = neighbours.table[k, i]
        term = add_deformation_pair(DeformationSums(), i, j, x_i, u_i, v_i, rho_i, 0, False, False, False, 0,
                                    positions, displacements, velocities, masses, densities, volumes, body_id,
                                    material_id, interface_distance, body_rotation, one_sided_gradient, kernel)
        wp.atomic_add(shepard_sum, i, term.shepard_sum)
        wp.atomic_add(moment, i, term.moment)
        wp.atomic_add(raw_gradient, i, term.raw_gradient)
        wp.atomic_add(smoothing, i, term.smoothing)
        wp.atomic_add(count, i, term.count)


@wp.kernel
def deformation_finish(
    shepard_sums: wp.array(dtype=wp.float32),
    moments: wp.array(dtype=wp.mat33),
    raw_gradients: wp.array(dtype=wp.mat33),
    smoothings: wp.array(dtype=wp.vec3),
    counts: wp.array(dtype=wp.int32),
    xsph_coefficient: wp.float32,
    reference_densities: wp.array(dtype=wp.float32),
    body_id: wp.array(dtype=wp.int32),
    body_rotation: wp.array(dtype=wp.quat),
    # outputs
    shepard_sum: wp.array(dtype=wp.float32),
    correction: wp.array(dtype=wp.mat33),
    neighbour_count: wp.array(dtype=wp.int32),
    deformation_gradient: wp.array(dtype=wp.mat33),
    strain: wp.array(dtype=wp.mat33),
    equivalent_strain: wp.array(dtype=wp.float32),
    new_densities: wp.array(dtype=wp.float32),
    xsph_velocity: wp.array(dtype=wp.vec3),
):
    """Particle i's kinematic fields from its sums (kernels.kinematics.finish_deformation)."""
    i = wp.tid()
    sums = DeformationSums()
    sums.shepard_sum = shepard_sums[i]
    sums.moment = moments[i]
    sums.raw_gradient = raw_gradients[i]
    sums.smoothing = smoothings[i]
    sums.count = counts[i]
    finish_deformation(i, sums, False, 0, xsph_coefficient, reference_densities, shepard_sum, correction,
                       neighbour_count, deformation_gradient, strain, equivalent_strain, new_densities, xsph_velocity,
                       False, body_id, body_rotation, False, correction)


@wp.kernel
def nonlocal_pairs(
    neighbours: Neighbours,
    positions: wp.array(dtype=wp.vec3),
    volumes: wp.array(dtype=wp.float32),
    equivalent_strain: wp.array(dtype=wp.float32),
    old_damage: wp.array(dtype=wp.float32),
    material_id: wp.array(dtype=wp.int32),
    kernel: KernelParams,
    materials: wp.array(dtype=MaterialParams),
    nonlocal_average: wp.int32,
    # outputs, zeroed by the caller
    average: wp.array(dtype=wp.float32),
    damageable_weight: wp.array(dtype=wp.float32),
    excluded: wp.array(dtype=wp.int32),
):
    """The damage pass's sums (kernels.damage.NonlocalSums) of particle i over its table row."""
    i = wp.tid()
    beta_i = pcw_beta(materials[material_id[i]])
    x_i = positions[i]
    for k in range(neighbours.count[i]):
        j = neighbours.table[k, i]
        term = add_nonlocal_pair(NonlocalSums(), j, x_i, beta_i, nonlocal_average, positions, volumes,
                                 equivalent_strain, old_damage, material_id, kernel, materials)
        wp.atomic_add(average, i, term.average)
        wp.atomic_add(damageable_weight, i, term.damageable_weight)
        wp.atomic_add(excluded, i, term.excluded)


@wp.kernel
def damage_finish(
    averages: wp.array(dtype=wp.float32),
    damageable_weights: wp.array(dtype=wp.float32),
    excluded: wp.array(dtype=wp.int32),
    shepard_sum: wp.array(dtype=wp.float32),
    equivalent_strain: wp.array(dtype=wp.float32),
    strain: wp.array(dtype=wp.mat33),
    deformation_gradient: wp.array(dtype=wp.mat33),
    old_damage: wp.array(dtype=wp.float32),
    damage_allowed: wp.array(dtype=wp.int32),
    material_id: wp.array(dtype=wp.int32),
    correction: wp.array(dtype=wp.mat33),
    materials: wp.array(dtype=MaterialParams),
    nonlocal_average: wp.int32,
    # outputs
    nonlocal_strain: wp.array(dtype=wp.float32),
    new_damage: wp.array(dtype=wp.float32),
    remaining_stiffness: wp.array(dtype=wp.float32),
    stress_pk1: wp.array(dtype=wp.mat33),
    stress_cauchy: wp.array(dtype=wp.mat33),
    stress_correction: wp.array(dtype=wp.mat33),
):
    """Particle i's damage and stresses from its sums, as kernels.damage's pass ends
    (updated-Lagrangian)."""
    i = wp.tid()
    id_i = material_id[i]
    average = equivalent_strain[i]
    if nonlocal_average != NONLOCAL_NONE and materials[id_i].damage_model != DAMAGE_NONE:
        sums = NonlocalSums()
        sums.average = averages[i]
        sums.damageable_weight = damageable_weights[i]
        sums.excluded = excluded[i]
        average = nonlocal_strain_from(sums, shepard_sum[i], pcw_beta(materials[id_i]), old_damage[i],
                                       nonlocal_average)
    finish_damage_and_stress(i, average, materials[id_i], strain, deformation_gradient, old_damage, damage_allowed,
                             correction, 0, nonlocal_strain, new_damage, remaining_stiffness, stress_pk1,
                             stress_cauchy, stress_correction)


def acceleration_pairs_kernel(bond_from_pair: bool):
    """The variational momentum pass (kernels.momentum) for one hourglass separation, each pair's
    dv_i/dt added to i's slot; the pair's c and E from the table's rows (a gradient reaches
    them there, not through MomentumParams)."""
    variational_pair = variational_pair_function(bond_from_pair, constants_from_rows=True)

    @wp.kernel
    def accumulate(
        neighbours: Neighbours,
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
        # outputs, zeroed by the caller
        acceleration: wp.array(dtype=wp.vec3),
    ):
        """dv_i/dt [m/s^2] of the variational form, viscosity and hourglass control."""
        i = wp.tid()
        p = load_momentum_particle(i, positions, current_positions, reference_positions, velocities, densities,
                                   neighbour_share, deformation_gradient, stress_correction, remaining_stiffness,
                                   material_id, body_id)
        for k in range(neighbours.count[i]):
            j = neighbours.table[k, i]
            stress_term, stabilisation = variational_pair(
                i, j, p, positions, current_positions, reference_positions, velocities, masses, densities, volumes,
                neighbour_share, deformation_gradient, stress_correction, remaining_stiffness, material_id, body_id,
                kernel, materials, momentum)
            wp.atomic_add(acceleration, i, stress_term * p.inverse_density + stabilisation)

    return accumulate


accumulate_acceleration = acceleration_pairs_kernel(True)
"""The default physics' momentum pass (updated-Lagrangian, hourglass bond from the pair)."""
accumulate_acceleration_separated = acceleration_pairs_kernel(False)
"""The same with the hourglass separation from ``current_positions`` (displacements)."""


@wp.kernel
def group_means(
    members: wp.array(dtype=wp.int32),
    strain: wp.array(dtype=wp.mat33),
    stress_pk1: wp.array(dtype=wp.mat33),
    damage: wp.array(dtype=wp.float32),
    axis: wp.int32,
    # outputs, zeroed by the caller
    means: wp.array(dtype=wp.vec3),
):
    """(strain_aa, P_aa [Pa], D) averaged over a group, a the axis: the columns of a
    GroupHistory file (warpsph.core.recorders), which a calibration's target compares with."""
    k = wp.tid()
    i = members[k]
    scale = 1.0 / float(members.shape[0])
    wp.atomic_add(means, 0, scale * wp.vec3(strain[i][axis, axis], stress_pk1[i][axis, axis], damage[i]))
