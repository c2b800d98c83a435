"""Rigid motions: the displacement of a rigid body between two of its points, without the
cancellation of two lengths (docs/theory_specimens.md, 'Where the interface lies')."""

import warp as wp

# explicit dynamics never differentiates a step: no adjoint kernels (compiles ~2x faster)
wp.set_module_options({"enable_backward": False})


@wp.func
def rotated_offset(rotation: wp.quat, offset: wp.vec3):
    """R r0 - r0 [m] without the cancellation of two lengths of about r0: for q = (s, w),
    ``R r0 - r0 = 2 w (s x r0) + 2 s x (s x r0)``, s the vector part, w the scalar part."""
    s = wp.vec3(rotation[0], rotation[1], rotation[2])
    t = wp.cross(s, offset)
    return 2.0 * rotation[3] * t + 2.0 * wp.cross(s, t)


@wp.func
def interface_offset(rotation: wp.quat, arm: wp.vec3, total_lagrangian: wp.int32):
    """u(y) - u(x_p) [m] of a rigid body between its particle at x_p and the point y = x_p + arm
    [m] of the configuration the gradients live in: (I - R^T) arm updated-Lagrangian (arm
    current), (R - I) arm total-Lagrangian (arm reference), without the cancellation of two
    lengths of about |arm|."""
    offset = wp.vec3(0.0)
    if total_lagrangian != 0:
        offset = rotated_offset(rotation, arm)
    else:
        offset = -rotated_offset(wp.quat_inverse(rotation), arm)
    return offset
