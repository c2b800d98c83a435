"""Explicit time integration and the kinematic boundary conditions (docs/theory.md, 'Time integration, time step and
boundary conditions').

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

from warpsph.kernels.rigid_motion import rotated_offset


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


@wp.func
def axis_motion(code: wp.int32, a: wp.int32, v_a: wp.float32, motion_a: wp.float32, target: wp.float32,
                u_a: wp.float32, dt: wp.float32):
    """(velocity [m/s], motion [m/s]) of axis a under constraint ``code``: the free ones, the
    prescribed velocity ``target``, or the rate that reaches the prescribed displacement
    ``target`` [m] from u_a [m] in dt [s]. A new value per axis, not an assignment into the
    vector, whose adjoint Warp would let through the overwritten component (warpsph.calibration.adjoint)."""
    result = wp.vec2(v_a, motion_a)
    if (code & (VELOCITY_X << a)) != 0:
        result = wp.vec2(target, target)
    elif (code & (DISPLACEMENT_X << a)) != 0:
        rate = (target - u_a) / dt
        result = wp.vec2(rate, rate)
    return result


@wp.func
def placed_axis(code: wp.int32, a: wp.int32, u_a: wp.float32, x_a: wp.float32, target: wp.float32,
                reference_a: wp.float32):
    """(u [m], x [m]) of axis a: a prescribed displacement ``target`` placed exactly, else as integrated."""
    result = wp.vec2(u_a, x_a)
    if (code & (DISPLACEMENT_X << a)) != 0:
        result = wp.vec2(target, reference_a + target)
    return result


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
        m0 = axis_motion(code, 0, v[0], motion[0], ramp(time, ramps[0]) * amplitude[0], u[0], dt)
        m1 = axis_motion(code, 1, v[1], motion[1], ramp(time, ramps[1]) * amplitude[1], u[1], dt)
        m2 = axis_motion(code, 2, v[2], motion[2], ramp(time, ramps[2]) * amplitude[2], u[2], dt)
        v = wp.vec3(m0[0], m1[0], m2[0])
        motion = wp.vec3(m0[1], m1[1], m2[1])
    x_new = positions[i] + motion * dt
    u_new = displacements[i] + motion * dt
    if code != 0:
        # a prescribed displacement exactly where the condition puts it, not where the rate's
        # round-off would
        amplitude = prescribed[i]
        ramps = ramp_time[i]
        reference = reference_positions[i]
        p0 = placed_axis(code, 0, u_new[0], x_new[0], ramp(time, ramps[0]) * amplitude[0], reference[0])
        p1 = placed_axis(code, 1, u_new[1], x_new[1], ramp(time, ramps[1]) * amplitude[1], reference[1])
        p2 = placed_axis(code, 2, u_new[2], x_new[2], ramp(time, ramps[2]) * amplitude[2], reference[2])
        u_new = wp.vec3(p0[0], p1[0], p2[0])
        x_new = wp.vec3(p0[1], p1[1], p2[1])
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
