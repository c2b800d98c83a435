"""Rigid bodies: the force and torque the deformable particles exert on each body, and its motion
with six degrees of freedom (docs/theory_specimens.md, 'Several materials and rigid grains in one particle set').

A rigid particle p of body b follows the body exactly:
``x_p = X_p + u_p``, ``u_p = d_b + (R_b r0_p - r0_p)``, ``v_p = V_b + w_b x R_b r0_p``, with
``r0_p = X_p - X_b`` its reference offset from the body's centre of mass X_b, d_b the body's
translation, R_b its rotation (a unit quaternion q_b), V_b and w_b its velocity and angular
velocity. Its material has no law (a rigid row of the table has zero moduli); it carries the
matrix's law at the matrix's strain where the two meet (:func:`extrapolate_rigid_stress`), and
the pair accelerations the momentum pass leaves on the rigid particles are the reaction of the
matrix on the body, ``f_p = m_p a_p``, acting at x_p: the momentum pass takes the plain
correction matrices, whose identity sum_j V_j L_p grad W_pj (x) (x_j - x_p) = I makes the pair
forces' torques cancel (docs/theory_specimens.md, 'Where the interface lies'). Pairs of two
particles of one body keep their stress terms: they add no force to the body but the torque that
balances the non-central pairs across its surface, so angular momentum is conserved
(docs/theory.md, 'Rigid bodies'); their viscous and hourglass terms are central and antisymmetric,
so they would cancel in the body's force and torque, and are not formed.

The reduction is gather-style and in a fixed order, so reruns are identical: each chunk of at
most BODY_CHUNK consecutive entries of the body-sorted particle list is summed by one thread
(:func:`sum_body_chunks`), then one thread per body sums its chunks in order
(:func:`sum_bodies`), in float64.

The motion (:func:`advance_bodies`), symplectic Euler like the particles: ``V += F dt / M``,
``L = R I0 R^T w + T dt`` (angular momentum), ``w = R I0^-1 R^T L`` with R of the step's start,
``q <- exp(w dt / 2) q``, ``d += V dt``, and the stored w is then ``R' I0^-1 R'^T L`` with the
rotation R' the step ends at, so the next step's ``R' I0 R'^T w`` is L again. Mass-proportional
damping (dynamic relaxation) damps V and L with the particles' trapezoidal rule. I0 is the
inertia tensor about X_b of the particles as point masses plus each particle's own as a cube of
side dx, ``m dx^2 / 6``, which keeps a body of one particle or a line of particles invertible.
"""

import warp as wp

from warpsph.kernels.damage import MaterialParams, corotational_stresses, variational_factor
from warpsph.kernels.kinematics import stretch_strain
from warpsph.kernels.neighbours import Neighbours
from warpsph.kernels.rigid_motion import interface_offset, rotated_offset
from warpsph.kernels.spline import KernelParams, cubic_spline

# explicit dynamics never differentiates a step: no adjoint kernels (compiles ~2x faster)
wp.set_module_options({"enable_backward": False})


@wp.kernel
def sum_body_chunks(
    chunk_start: wp.array(dtype=wp.int32),
    chunk_body: wp.array(dtype=wp.int32),
    body_particles: wp.array(dtype=wp.int32),
    reference_positions: wp.array(dtype=wp.vec3),
    displacements: wp.array(dtype=wp.vec3),
    masses: wp.array(dtype=wp.float32),
    acceleration: wp.array(dtype=wp.vec3),
    body_reference_centre: wp.array(dtype=wp.vec3),
    body_translation: wp.array(dtype=wp.vec3),
    # outputs
    chunk_force: wp.array(dtype=wp.vec3d),
    chunk_torque: wp.array(dtype=wp.vec3d),
):
    """Force sum m_p a_p [N] and torque sum (x_p - x_b) x m_p a_p [N m] of one chunk of a body's
    particles (entries chunk_start[k] to chunk_start[k + 1] of ``body_particles``), in order. The
    lever arm is r0_p + (u_p - d_b), free of the float32 rounding of x_p - x_b."""
    k = wp.tid()
    b = chunk_body[k]
    centre = body_reference_centre[b]
    translation = body_translation[b]
    force = wp.vec3d(0.0, 0.0, 0.0)
    torque = wp.vec3d(0.0, 0.0, 0.0)
    for entry in range(chunk_start[k], chunk_start[k + 1]):
        p = body_particles[entry]
        f = masses[p] * acceleration[p]
        arm = (reference_positions[p] - centre) + (displacements[p] - translation)
        force += wp.vec3d(f)
        torque += wp.vec3d(wp.cross(arm, f))
    chunk_force[k] = force
    chunk_torque[k] = torque


@wp.kernel
def sum_bodies(
    body_chunk_start: wp.array(dtype=wp.int32),
    chunk_force: wp.array(dtype=wp.vec3d),
    chunk_torque: wp.array(dtype=wp.vec3d),
    # outputs
    body_force: wp.array(dtype=wp.vec3d),
    body_torque: wp.array(dtype=wp.vec3d),
):
    """One body's force [N] and torque [N m]: its chunks summed in order. A rank of a decomposed
    run sums the chunks of its own particles; the ranks' sums are then added in rank order
    (warpsph.core.bodies.RigidBodies.reduce) before the motion."""
    b = wp.tid()
    force = wp.vec3d(0.0, 0.0, 0.0)
    torque = wp.vec3d(0.0, 0.0, 0.0)
    for k in range(body_chunk_start[b], body_chunk_start[b + 1]):
        force += chunk_force[k]
        torque += chunk_torque[k]
    body_force[b] = force
    body_torque[b] = torque


@wp.kernel
def advance_bodies(
    body_force: wp.array(dtype=wp.vec3d),
    body_torque: wp.array(dtype=wp.vec3d),
    body_mass: wp.array(dtype=wp.float64),
    body_inertia: wp.array(dtype=wp.mat33d),
    translation: wp.array(dtype=wp.vec3),
    velocity: wp.array(dtype=wp.vec3),
    rotation: wp.array(dtype=wp.quat),
    angular_velocity: wp.array(dtype=wp.vec3),
    dt: wp.float32,
    damping: wp.float32,
    # outputs
    new_translation: wp.array(dtype=wp.vec3),
    new_velocity: wp.array(dtype=wp.vec3),
    new_rotation: wp.array(dtype=wp.quat),
    new_angular_velocity: wp.array(dtype=wp.vec3),
):
    """One body's motion over dt [s] under its force [N] and torque [N m] (module docstring);
    ``damping`` [1/s] as for the particles (0: none)."""
    b = wp.tid()
    force = body_force[b]
    torque = body_torque[b]
    step = wp.float64(dt)
    keep = wp.float64(1.0)
    scale = wp.float64(1.0)
    if damping > 0.0:
        keep = wp.float64(1.0 - 0.5 * damping * dt)
        scale = wp.float64(1.0) / wp.float64(1.0 + 0.5 * damping * dt)
    q = rotation[b]
    r = wp.mat33d(wp.quat_to_matrix(q))
    inertia = r * body_inertia[b] * wp.transpose(r)  # about the centre, in the current frame
    momentum = inertia * wp.vec3d(angular_velocity[b])
    momentum = scale * (keep * momentum + torque * step)
    omega = wp.inverse(inertia) * momentum
    v = scale * (keep * wp.vec3d(velocity[b]) + force * (step / body_mass[b]))

    w = wp.vec3(omega)
    angle = wp.length(w) * dt
    turned = q
    if angle > 0.0:
        turned = wp.normalize(wp.quat_from_axis_angle(wp.normalize(w), angle) * q)
    # the angular velocity of L with the rotation it ends at, so that the next step's
    # R I0 R^T w is this L again: a torque-free body keeps its angular momentum exactly
    turned_matrix = wp.mat33d(wp.quat_to_matrix(turned))
    omega = wp.inverse(turned_matrix * body_inertia[b] * wp.transpose(turned_matrix)) * momentum
    new_velocity[b] = wp.vec3(v)
    new_angular_velocity[b] = wp.vec3(omega)
    new_rotation[b] = turned
    new_translation[b] = translation[b] + wp.vec3(v) * dt


MIN_SPREAD = wp.constant(1.0e-2)
"""det B / (tr B / 3)^3 of a rigid particle's matrix neighbours (:func:`extrapolate_rigid_stress`)
below which they do not span three directions well enough for a strain: an edge or a corner of a
body touching one or two matrix particles; its stress is then their kernel average."""


@wp.kernel
def extrapolate_rigid_stress(
    neighbours: Neighbours,
    positions: wp.array(dtype=wp.vec3),
    displacements: wp.array(dtype=wp.vec3),
    masses: wp.array(dtype=wp.float32),
    densities: wp.array(dtype=wp.float32),
    damage: wp.array(dtype=wp.float32),
    body_id: wp.array(dtype=wp.int32),
    interface_distance: wp.array(dtype=wp.float32),
    body_rotation: wp.array(dtype=wp.quat),
    material_id: wp.array(dtype=wp.int32),
    materials: wp.array(dtype=MaterialParams),
    rigid_particles: wp.array(dtype=wp.int32),
    correction: wp.array(dtype=wp.mat33),
    kernel: KernelParams,
    total_lagrangian: wp.int32,
    # outputs (the rigid particles' slots only; the deformable ones are read)
    stress_pk1: wp.array(dtype=wp.mat33),
    stress_cauchy: wp.array(dtype=wp.mat33),
    stress_correction: wp.array(dtype=wp.mat33),
):
    """A rigid particle p's stress [Pa]: its matrix neighbours' law applied to their strain where
    they meet the body, and its variational factor sigma_p L_p (P_p L_p total-Lagrangian). The
    stress a rigid body carries is a reaction, not a law of its own; the matrix beside it needs
    a partner whose stress follows the matrix's motion against the body, else every other matrix
    particle beside the body is held by it only through the hourglass control
    (docs/theory_specimens.md, 'Where the interface lies').

    The matrix's displacement gradient at the interface, seen from p: each matrix neighbour j is
    compared with the body's displacement where the segment from x_p to x_j crosses the interface,
    y_j = x_p + t_j (x_j - x_p), t_j = d_p / (d_p + d_j) of the interface distances, and
    ``H = A B^-1`` with ``A = sum_j (u_j - u(y_j)) (x) g_j``, ``B = sum_j (x_j - y_j) (x) g_j``,
    g_j = (1 - r/R) (x_j - x_p) / R dimensionless weights (R the support radius): exact for a
    matrix field affine up to a flat face of the body. F and the stretch strain follow from H
    as in the kinematics pass, and the corotational law of the nearest matrix neighbour's
    material with its neighbours' kernel-averaged damage gives P_p and sigma_p. Where the
    neighbours do not span three directions (``MIN_SPREAD``), the stress is their kernel
    average, ``sum_j V_j sigma_j W_pj / sum_j V_j W_pj`` (zero with none), the stress
    extrapolation of SPH wall particles (Adami, Hu & Adams, J. Comput. Phys. 231, 2012)."""
    k = wp.tid()
    i = rigid_particles[k]
    x_i = positions[i]
    u_i = displacements[i]
    d_i = interface_distance[i]
    rotation = body_rotation[body_id[i]]
    inverse_support = 1.0 / kernel.support_radius
    total_pk1 = wp.mat33(0.0)
    total_cauchy = wp.mat33(0.0)
    weight = wp.float32(0.0)
    total_damage = wp.float32(0.0)
    a = wp.mat33(0.0)
    b = wp.mat33(0.0)
    nearest = kernel.support_radius
    nearest_material = int(0)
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
        x_ji = positions[j] - x_i
        r = wp.length(x_ji)
        if r < kernel.support_radius and body_id[j] < 0:
            w = (masses[j] / densities[j]) * cubic_spline(r, kernel)
            total_pk1 += w * stress_pk1[j]
            total_cauchy += w * stress_cauchy[j]
            total_damage += w * damage[j]
            weight += w
            t = d_i / (d_i + interface_distance[j])
            g = ((1.0 - r * inverse_support) * inverse_support) * x_ji
            u_y = u_i + interface_offset(rotation, t * x_ji, total_lagrangian)
            a += wp.outer(inverse_support * (displacements[j] - u_y), g)
            b += wp.outer(((1.0 - t) * inverse_support) * x_ji, g)
            if r < nearest:  # the first of equals in the walk's order: reruns agree
                nearest = r
                nearest_material = material_id[j]
    p = wp.mat33(0.0)
    sigma = wp.mat33(0.0)
    if weight > 0.0:
        p = total_pk1 / weight
        sigma = total_cauchy / weight
        spread = wp.trace(b) / 3.0
        if wp.abs(wp.determinant(b)) > MIN_SPREAD * spread * spread * spread:
            h = a * wp.inverse(b)
            f = wp.identity(n=3, dtype=wp.float32) + h
            g_f = h  # F - I
            if total_lagrangian == 0:  # h is du/dx: F = (I - H)^-1, F - I = F H
                f = wp.inverse(wp.identity(n=3, dtype=wp.float32) - h)
                g_f = f * h
            p, sigma = corotational_stresses(stretch_strain(g_f), f, total_damage / weight,
                                             materials[nearest_material])
    stress_pk1[i] = p
    stress_cauchy[i] = sigma
    stress_correction[i] = variational_factor(p, sigma, correction[i], total_lagrangian)
