"""Explicit time integration and the kinematic boundary conditions (BAR.md 3.8-3.10).

Symplectic Euler: ``v^{n+1} = v^n + a^n dt``, ``x^{n+1} = x^n + (v^{n+1} + xsph^n) dt``. A particle
may have any of its three axes prescribed (``constraint``, bits below): a velocity axis moves at
``s(t) v_a`` and a displacement axis sits at ``u_a = s(t) U_a`` (its velocity the rate that gets it
there in one step), both without XSPH, where s(t) = (1 - cos(pi t / T)) / 2 up to the ramp time T
and 1 after it: a smooth ramp, whose rate starts and ends at zero, so that it launches no wave
front (s = 1 from the first step when T is 0). The pulled bar's grips are velocity axes with no
ramp; a fixed particle is a zero displacement.

Dynamic relaxation (``damping`` c > 0 [1/s]): mass-proportional damping, the free particles'
``dv/dt = a - c v`` integrated with the central (trapezoidal) rule
``v^{n+1} = ((1 - c dt / 2) v^n + a^n dt) / (1 + c dt / 2)``, stable for any c. With c = 0 the
update is the undamped one, operation for operation.

A particle of a rigid body (``body_id`` >= 0) takes the body's motion of the new time
(kernels.bodies), whatever its own acceleration: that acceleration is its share of the body's
force, already reduced.
"""

import warp as wp

from warpsph.kernels.bodies import rotated_offset


# explicit dynamics never differentiates a step: no adjoint kernels (compiles ~2x faster)
wp.set_module_options({"enable_backward": False})

VELOCITY_X = wp.constant(1)
"""constraint bit of a prescribed velocity along x; y and z are the next two bits."""
DISPLACEMENT_X = wp.constant(8)
"""constraint bit of a prescribed displacement along x; y and z are the next two bits."""


@wp.func
def ramp(time: wp.float32, ramp_time: wp.float32):
    """s(t) = (1 - cos(pi t / T)) / 2 for t < T, else 1; 1 when T is 0 [-]."""
    scale = wp.float32(1.0)
    if ramp_time > 0.0 and time < ramp_time:
        scale = 0.5 * (1.0 - wp.cos(wp.pi * time / ramp_time))
    return scale


@wp.kernel
def integrate_particles(
    positions: wp.array(dtype=wp.vec3),
    displacements: wp.array(dtype=wp.vec3),
    velocities: wp.array(dtype=wp.vec3),
    acceleration: wp.array(dtype=wp.vec3),
    xsph_velocity: wp.array(dtype=wp.vec3),
    reference_positions: wp.array(dtype=wp.vec3),
    constraint: wp.array(dtype=wp.int32),
    prescribed: wp.array(dtype=wp.vec3),
    ramp_time: wp.array(dtype=wp.vec3),
    time: wp.float32,
    dt: wp.float32,
    damping: wp.float32,
    body_id: wp.array(dtype=wp.int32),
    body_reference_centre: wp.array(dtype=wp.vec3),
    body_translation: wp.array(dtype=wp.vec3),
    body_velocity: wp.array(dtype=wp.vec3),
    body_rotation: wp.array(dtype=wp.quat),
    body_angular_velocity: wp.array(dtype=wp.vec3),
    # outputs
    new_positions: wp.array(dtype=wp.vec3),
    new_displacements: wp.array(dtype=wp.vec3),
    new_velocities: wp.array(dtype=wp.vec3),
):
    """Advance one particle by dt [s] to ``time`` [s], the end of the step; ``prescribed`` holds
    each constrained axis's velocity [m/s] or displacement [m] amplitude; ``damping`` [1/s] is the
    dynamic-relaxation coefficient (0: none); ``body_*`` are the rigid bodies' reference centres
    and their motion at the new time (empty arrays when there are none)."""
    i = wp.tid()
    v = velocities[i] + acceleration[i] * dt
    if damping > 0.0:
        v = ((1.0 - 0.5 * damping * dt) * velocities[i] + acceleration[i] * dt) / (1.0 + 0.5 * damping * dt)
    motion = v + xsph_velocity[i]
    code = constraint[i]
    if code != 0:
        amplitude = prescribed[i]
        ramps = ramp_time[i]
        u = displacements[i]
        for a in range(3):
            target = ramp(time, ramps[a]) * amplitude[a]
            if (code & (VELOCITY_X << a)) != 0:
                v[a] = target
                motion[a] = target
            elif (code & (DISPLACEMENT_X << a)) != 0:
                v[a] = (target - u[a]) / dt
                motion[a] = v[a]
    x_new = positions[i] + motion * dt
    u_new = displacements[i] + motion * dt
    if code != 0:
        amplitude = prescribed[i]
        ramps = ramp_time[i]
        reference = reference_positions[i]
        for a in range(3):
            if (code & (DISPLACEMENT_X << a)) != 0:
                # exactly where the condition puts it, not where the rate's round-off would
                u_new[a] = ramp(time, ramps[a]) * amplitude[a]
                x_new[a] = reference[a] + u_new[a]
    b = body_id[i]
    if b >= 0:
        offset = reference_positions[i] - body_reference_centre[b]
        turn = rotated_offset(body_rotation[b], offset)
        u_new = body_translation[b] + turn
        x_new = reference_positions[i] + u_new
        v = body_velocity[b] + wp.cross(body_angular_velocity[b], offset + turn)
    new_velocities[i] = v
    new_positions[i] = x_new
    new_displacements[i] = u_new
