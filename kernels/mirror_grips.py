"""The grips' mirror image (docs/theory_specimens.md, 'The grips: a cut held along the axis').

A specimen is cut at the plane through the innermost grip layer, held there along the loading
axis and free across it. The particles beyond that plane only complete the kernel support of the
particles near it; each of them (a *ghost* g) is the mirror image of its *partner* m, the particle
at its reflection in the plane, and its *foot* p is the plane's particle in its column. With
M = I - 2 e e^T the reflection along the axis e:

- motion: ``u_g = M u_m + 2 (u_p . e) e``, ``v_g = M v_m + 2 (v_p . e) e``, ``x_g = X_g + u_g``:
  the axial displacement odd about the plane's, the lateral ones even;
- fields: every tensor T of the partner as M T M (F, the stresses, the correction matrix and
  sigma L), every scalar as it is (density, volume, the neighbours' share, the remaining
  stiffness).

The extended field is then the symmetric continuation of the specimen's: its shear strains
across the plane vanish there and its axial displacement is the plane's, so the plane carries
exactly the conditions of a cut held along the axis, and a linear field is continued linearly
(the corrected gradients near the plane see a full support). Each thread writes its ghost's slot
only and reads its partner's and foot's, which are never ghosts.
"""

import warp as wp

# explicit dynamics never differentiates a step: no adjoint kernels
wp.set_module_options({"enable_backward": False})


@wp.func
def reflection(axis: wp.int32):
    """M = I - 2 e e^T for the unit vector e of ``axis`` (0, 1, 2)."""
    m = wp.identity(n=3, dtype=wp.float32)
    m[axis, axis] = -1.0
    return m


@wp.func
def mirrored_vector(axis: wp.int32, partner: wp.vec3, foot: wp.vec3):
    """M a_m + 2 (a_p . e) e: a displacement or velocity reflected about the plane's."""
    a = reflection(axis) * partner
    a[axis] = a[axis] + 2.0 * foot[axis]
    return a


@wp.kernel
def mirror_motion(
    ghost: wp.array(dtype=wp.int32),
    foot: wp.array(dtype=wp.int32),
    partner: wp.array(dtype=wp.int32),
    axis: wp.array(dtype=wp.int32),
    reference_positions: wp.array(dtype=wp.vec3),
    # in and out: the ghosts' slots are written, the partners' and feet's read
    positions: wp.array(dtype=wp.vec3),
    displacements: wp.array(dtype=wp.vec3),
    velocities: wp.array(dtype=wp.vec3),
):
    """Ghost k's displacement [m], velocity [m/s] and position [m] from its partner's and foot's
    (module docstring)."""
    k = wp.tid()
    g, m, p, a = ghost[k], partner[k], foot[k], axis[k]
    u = mirrored_vector(a, displacements[m], displacements[p])
    displacements[g] = u
    velocities[g] = mirrored_vector(a, velocities[m], velocities[p])
    positions[g] = reference_positions[g] + u


@wp.kernel
def mirror_kinematics(
    ghost: wp.array(dtype=wp.int32),
    partner: wp.array(dtype=wp.int32),
    axis: wp.array(dtype=wp.int32),
    # in and out: the ghosts' slots are written, the partners' read
    densities: wp.array(dtype=wp.float32),
    shepard_sum: wp.array(dtype=wp.float32),
    equivalent_strain: wp.array(dtype=wp.float32),
    correction: wp.array(dtype=wp.mat33),
    deformation_gradient: wp.array(dtype=wp.mat33),
    strain: wp.array(dtype=wp.mat33),
):
    """Ghost k's kinematics as its partner's reflected (module docstring): the density and Shepard
    sum its volume and neighbours' share come from, and F with its strains."""
    k = wp.tid()
    g, m = ghost[k], partner[k]
    r = reflection(axis[k])
    densities[g] = densities[m]
    shepard_sum[g] = shepard_sum[m]
    equivalent_strain[g] = equivalent_strain[m]
    correction[g] = r * correction[m] * r
    deformation_gradient[g] = r * deformation_gradient[m] * r
    strain[g] = r * strain[m] * r


@wp.kernel
def mirror_stresses(
    ghost: wp.array(dtype=wp.int32),
    partner: wp.array(dtype=wp.int32),
    axis: wp.array(dtype=wp.int32),
    # in and out: the ghosts' slots are written, the partners' read
    remaining_stiffness: wp.array(dtype=wp.float32),
    stress_pk1: wp.array(dtype=wp.mat33),
    stress_cauchy: wp.array(dtype=wp.mat33),
    stress_correction: wp.array(dtype=wp.mat33),
):
    """Ghost k's stresses [Pa], sigma L [Pa] and remaining stiffness as its partner's reflected."""
    k = wp.tid()
    g, m = ghost[k], partner[k]
    r = reflection(axis[k])
    remaining_stiffness[g] = remaining_stiffness[m]
    stress_pk1[g] = r * stress_pk1[m] * r
    stress_cauchy[g] = r * stress_cauchy[m] * r
    stress_correction[g] = r * stress_correction[m] * r
