"""Where two deformable materials meet: each side's own displacement gradient, which the other
side's kinematics pass extrapolates to the interface (docs/theory_specimens.md, 'Between two
deformable materials').

The corrected gradient of a particle beside a stiff grain averages the grain's small strain with
the matrix's large one, and a grain particle beside the matrix the other way round: the stiff
side then carries its modulus times the matrix's strain, and a grain specimen comes out too
stiff. Across a flat interface the exact field is affine on each side and continuous, so each
side's field, extrapolated from its own particles, gives the displacement at the interface: the
one-sided gradient H_j of a particle j from the neighbours of its own material (and rigid ones,
seen where their voxels end), from which the kinematics pass
(kernels.kinematics.add_deformation_pair) takes u(y) = u_j + H_j (y - x_j) at the crossing y
of a pair of two materials. Where j's own material does not span three directions around it
(a grain one or two voxels thick) H_j is its plain corrected gradient over all its neighbours.
"""

import warp as wp

from warpsph.kernels.correction import invert_moment
from warpsph.kernels.kinematics import DeformationSums, add_deformation_pair
from warpsph.kernels.neighbours import Neighbours
from warpsph.kernels.spline import KernelParams

# explicit dynamics never differentiates a step: no adjoint kernels (compiles ~2x faster)
wp.set_module_options({"enable_backward": False})


MIN_ONE_SIDED_SPREAD = wp.constant(1.0e-2)
"""det M / (tr M / 3)^3 of the one-sided moment matrix M under which a particle's own material
does not span three directions around it (the measure of kernels.bodies.MIN_SPREAD): its plain
gradient is taken instead."""


@wp.kernel
def compute_one_sided_gradients(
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
    kernel: KernelParams,
    total_lagrangian: wp.int32,
    # output
    one_sided_gradient: wp.array(dtype=wp.mat33),
):
    """H_i [-] of each deformable particle within a support of another phase: du/dx
    updated-Lagrangian, du/dX total-Lagrangian (the kinematics pass's configuration), from its
    own material's neighbours and its rigid ones; zero for the others, which no pair of two
    materials reads. The walk of kernels.bodies.extrapolate_rigid_stress: the table's row, or
    the grid where the row overflowed."""
    i = wp.tid()
    material_i = material_id[i]
    if body_id[i] >= 0 or interface_distance[i] >= kernel.support_radius:
        one_sided_gradient[i] = wp.mat33(0.0)
        return
    x_i = positions[i]
    u_i = displacements[i]
    v_i = velocities[i]
    rho_i = densities[i]
    own = DeformationSums()
    every = DeformationSums()
    listed = neighbours.count[i]
    from_table = listed > 0 and listed <= neighbours.table.shape[0]
    query = wp.hash_grid_query(neighbours.grid, x_i, neighbours.query_radius)
    n = int(0)
    j = int(0)
    while True:  # the loop head of kernels/neighbours.py: the table's row, or the grid
        if from_table:
            if n == listed:
                break
            j = neighbours.table[n, i]
            n += 1
        elif not wp.hash_grid_query_next(query, j):
            break
        every = add_deformation_pair(every, i, j, x_i, u_i, v_i, rho_i, material_i, True, False, False,
                                     total_lagrangian, positions, displacements, velocities, masses, densities,
                                     volumes, body_id, material_id, interface_distance, body_rotation,
                                     one_sided_gradient, kernel)
        if body_id[j] >= 0 or material_id[j] == material_i:
            own = add_deformation_pair(own, i, j, x_i, u_i, v_i, rho_i, material_i, True, False, False,
                                       total_lagrangian, positions, displacements, velocities, masses, densities,
                                       volumes, body_id, material_id, interface_distance, body_rotation,
                                       one_sided_gradient, kernel)
    spread = wp.trace(own.moment) / 3.0
    chosen = every
    if spread > 0.0 and wp.abs(wp.determinant(own.moment)) > MIN_ONE_SIDED_SPREAD * spread * spread * spread:
        chosen = own
    one_sided_gradient[i] = chosen.raw_gradient * wp.transpose(invert_moment(chosen.moment))
