"""Diagnostics read by the host: the instability guard, group histories, boundary work, reactions.

Not physics: the guard reduces one flag with an atomic maximum of small integers, which is order
independent, and the sums here run in one thread in a fixed order, so no diagnostic adds a
device-dependent rounding to the physics fields (which themselves agree between CPU and CUDA to
float32 round-off: neighbour order and fused multiply-adds differ).
"""

import warp as wp

GUARD_OK = wp.constant(0)
GUARD_NON_FINITE = wp.constant(1)
GUARD_TOO_FAST = wp.constant(2)
GUARD_BAD_NORMALISATION = wp.constant(3)

# explicit dynamics never differentiates a step: no adjoint kernels (compiles ~2x faster)
wp.set_module_options({"enable_backward": False})


@wp.func
def matrix_is_finite(m: wp.mat33):
    finite = True
    for r in range(3):
        for c in range(3):
            finite = finite and wp.isfinite(m[r, c])
    return finite


@wp.func
def guard_code(x: wp.vec3, v: wp.vec3, s: wp.float32, correction: wp.mat33, speed_limit: wp.float32):
    """GUARD_NON_FINITE (position or velocity), GUARD_BAD_NORMALISATION (a Shepard sum that is not
    positive and finite, or a non-finite correction matrix: the self term alone keeps S_i > 0 for
    any sane state), GUARD_TOO_FAST (|v| > speed_limit [m/s]) or GUARD_OK."""
    code = GUARD_OK
    finite = wp.isfinite(x[0]) and wp.isfinite(x[1]) and wp.isfinite(x[2])
    finite = finite and wp.isfinite(v[0]) and wp.isfinite(v[1]) and wp.isfinite(v[2])
    if not finite:
        code = GUARD_NON_FINITE
    elif not (wp.isfinite(s) and s > 0.0) or not matrix_is_finite(correction):
        code = GUARD_BAD_NORMALISATION
    elif wp.length(v) > speed_limit:
        code = GUARD_TOO_FAST
    return code


@wp.kernel
def check_particles(
    particles: wp.array(dtype=wp.int32),
    positions: wp.array(dtype=wp.vec3),
    velocities: wp.array(dtype=wp.vec3),
    shepard_sum: wp.array(dtype=wp.float32),
    correction: wp.array(dtype=wp.mat33),
    speed_limit: wp.float32,
    # outputs
    status: wp.array(dtype=wp.int32),
    offender: wp.array(dtype=wp.int32),
):
    """Raise status to particle i's guard_code, and offender to the largest i that has one: i
    the thread, or ``particles[thread]`` where the list is not empty (a decomposed rank's own
    particles: its ghosts' correction matrices come from truncated neighbourhoods)."""
    i = wp.tid()
    if particles.shape[0] > 0:
        i = particles[i]
    code = guard_code(positions[i], velocities[i], shepard_sum[i], correction[i], speed_limit)
    if code != GUARD_OK:
        wp.atomic_max(status, 0, code)
        wp.atomic_max(offender, 0, i)


@wp.kernel
def flag_damage(
    damage: wp.array(dtype=wp.float32),
    # outputs
    flag: wp.array(dtype=wp.int32),
):
    """flag[0] = 1 if any particle's D > 0 (an order-independent integer maximum): whether damage
    has started, for one int's copy to the host instead of every particle's D."""
    i = wp.tid()
    if damage[i] > 0.0:
        wp.atomic_max(flag, 0, 1)


@wp.kernel
def record_group_history(
    members: wp.array(dtype=wp.int32),
    strain: wp.array(dtype=wp.mat33),
    stress_pk1: wp.array(dtype=wp.mat33),
    damage: wp.array(dtype=wp.float32),
    axis: wp.int32,
    slot: wp.int32,
    # outputs
    history: wp.array(dtype=wp.vec3, ndim=1),
):
    """history[slot] = (mean strain_aa, mean P_aa [Pa], mean D) over a group's particles, a the axis.

    One thread: a group is a cross-section of particles (tens to thousands), and a single
    sequential sum keeps the result identical on every device."""
    total = wp.vec3(0.0)
    for k in range(members.shape[0]):
        p = members[k]
        total += wp.vec3(strain[p][axis, axis], stress_pk1[p][axis, axis], damage[p])
    history[slot] = total / float(members.shape[0])


@wp.func
def constrained_part(vector: wp.vec3, code: wp.int32):
    """The components of a vector along the particle's prescribed axes (velocity or displacement
    bits of kernels.integration), zeros along its free ones."""
    out = wp.vec3(0.0)
    for a in range(3):
        if (code & ((1 << a) | (8 << a))) != 0:
            out[a] = vector[a]
    return out


@wp.kernel
def boundary_power_partials(
    members: wp.array(dtype=wp.int32),
    masses: wp.array(dtype=wp.float32),
    acceleration: wp.array(dtype=wp.vec3),
    new_velocities: wp.array(dtype=wp.vec3),
    constraint: wp.array(dtype=wp.int32),
    chunk: wp.int32,
    # outputs
    partials: wp.array(dtype=wp.float64),
):
    """partials[c] = sum over chunk c of the members of (-m_k a_k) . v_k on the constrained axes
    [W]: the power of the forces that hold the prescribed axes.

    a_k is the acceleration the body's forces would give particle k; the condition overrides it,
    which takes the opposite force (plus m dv/dt while a ramp changes the velocity: the host adds
    the constrained particles' kinetic energy). One thread per chunk of ``chunk`` members, each in
    member order, float64: the same sums on every device, and a boundary of a million particles
    is not one thread's loop."""
    c = wp.tid()
    start = c * chunk
    total = wp.float64(0.0)
    for k in range(start, wp.min(start + chunk, members.shape[0])):
        p = members[k]
        total += wp.float64(-masses[p] * wp.dot(constrained_part(acceleration[p], constraint[p]), new_velocities[p]))
    partials[c] = total


@wp.kernel
def accumulate_boundary_work(
    partials: wp.array(dtype=wp.float64),
    dt: wp.float32,
    # outputs
    work: wp.array(dtype=wp.float64),
):
    """work[0] += dt * the sum of the chunks' powers, in chunk order [J]. One thread."""
    total = wp.float64(0.0)
    for c in range(partials.shape[0]):
        total += partials[c]
    work[0] = work[0] + total * wp.float64(dt)


@wp.kernel
def reaction_partials(
    members: wp.array(dtype=wp.int32),
    masses: wp.array(dtype=wp.float32),
    acceleration: wp.array(dtype=wp.vec3),
    old_velocities: wp.array(dtype=wp.vec3),
    new_velocities: wp.array(dtype=wp.vec3),
    constraint: wp.array(dtype=wp.int32),
    dt: wp.float32,
    chunk: wp.int32,
    # outputs
    partials: wp.array(dtype=wp.vec3d),
):
    """partials[c] = sum over chunk c of m_k ((v_k_new - v_k_old) / dt - a_k) along each member's
    constrained axes [N]: the force the boundary condition applies, chunk by chunk in member order."""
    c = wp.tid()
    start = c * chunk
    total = wp.vec3d(0.0)
    for k in range(start, wp.min(start + chunk, members.shape[0])):
        p = members[k]
        imposed = (new_velocities[p] - old_velocities[p]) / dt - acceleration[p]
        force = constrained_part(masses[p] * imposed, constraint[p])
        total += wp.vec3d(wp.float64(force[0]), wp.float64(force[1]), wp.float64(force[2]))
    partials[c] = total


@wp.kernel
def sum_reaction_force(
    partials: wp.array(dtype=wp.vec3d),
    slot: wp.int32,
    # outputs
    reaction: wp.array(dtype=wp.vec3d),
):
    """reaction[slot] = the sum of the chunks' forces, in chunk order [N]. One thread."""
    total = wp.vec3d(0.0)
    for c in range(partials.shape[0]):
        total += partials[c]
    reaction[slot] = total


@wp.kernel
def fp32_throughput(iterations: wp.int32, seed: wp.float32, out: wp.array(dtype=wp.float32)):
    """Eight independent multiply-add chains per thread, 16 flops an iteration: a measure of the
    device's sustained float32 rate for `warpsph bench` (no physics)."""
    i = wp.tid()
    base = seed + float(i) * 1.0e-9
    v = wp.vec4(base, base + 0.1, base + 0.2, base + 0.3)
    w = wp.vec4(base + 0.4, base + 0.5, base + 0.6, base + 0.7)
    for k in range(iterations):
        v = v * 0.999999 + wp.vec4(1.0e-7)
        w = w * 0.999999 + wp.vec4(1.0e-7)
    out[i] = wp.dot(v, w)
