"""Explicit time integration and the driven end layers (BAR.md 3.8-3.10).

Symplectic Euler: ``v^{n+1} = v^n + a^n dt``, ``x^{n+1} = x^n + (v^{n+1} + xsph^n) dt``. Particles
of the driven end layers move rigidly at their prescribed velocity (no XSPH), which is the
velocity boundary condition of the pulled bar.
"""

import warp as wp


# explicit dynamics never differentiates a step: no adjoint kernels (compiles ~2x faster)
wp.set_module_options({"enable_backward": False})


@wp.kernel
def integrate_particles(
    positions: wp.array(dtype=wp.vec3),
    displacements: wp.array(dtype=wp.vec3),
    velocities: wp.array(dtype=wp.vec3),
    acceleration: wp.array(dtype=wp.vec3),
    xsph_velocity: wp.array(dtype=wp.vec3),
    is_driven: wp.array(dtype=wp.int32),
    driven_velocity: wp.array(dtype=wp.vec3),
    dt: wp.float32,
    # outputs
    new_positions: wp.array(dtype=wp.vec3),
    new_displacements: wp.array(dtype=wp.vec3),
    new_velocities: wp.array(dtype=wp.vec3),
):
    """Advance one particle by dt [s]."""
    i = wp.tid()
    v = wp.vec3(0.0)
    motion = wp.vec3(0.0)
    if is_driven[i] != 0:
        v = driven_velocity[i]
        motion = v
    else:
        v = velocities[i] + acceleration[i] * dt
        motion = v + xsph_velocity[i]
    new_velocities[i] = v
    new_positions[i] = positions[i] + motion * dt
    new_displacements[i] = displacements[i] + motion * dt
