"""Time integration and the kinematic boundary conditions (kernels/integration.py) against a
float64 reference: the damped update of dynamic relaxation, prescribed velocity and displacement
axes under the smooth ramp, free axes beside them."""

import numpy as np
import pytest
import warp as wp

from warpsph.kernels.integration import integrate_particles

VX, DX = 1, 8  # velocity and displacement bits along x; y, z are the next bits


def integrate(device, x, u, v, a, xsph, reference, constraint, prescribed, ramp_time, time, dt, damping):
    n = len(x)

    def vec(values):
        return wp.array(np.asarray(values, np.float32), dtype=wp.vec3, device=device)

    outs = [wp.zeros(n, dtype=wp.vec3, device=device) for _ in range(3)]
    wp.launch(integrate_particles, dim=n, device=device,
              inputs=[vec(x), vec(u), vec(v), vec(a), vec(xsph), vec(reference),
                      wp.array(np.asarray(constraint, np.int32), dtype=wp.int32, device=device), vec(prescribed),
                      vec(ramp_time), time, dt, damping, wp.full(n, -1, dtype=wp.int32, device=device),
                      *no_bodies(device)], outputs=outs)
    return [o.numpy().astype(np.float64) for o in outs]


def no_bodies(device):
    """The body arrays of a particle set with no rigid body."""
    empty = [wp.zeros(0, dtype=wp.vec3, device=device) for _ in range(3)]
    return [empty[0], empty[1], empty[2], wp.zeros(0, dtype=wp.quat, device=device),
            wp.zeros(0, dtype=wp.vec3, device=device)]


def smooth(t, ramp):
    return np.where((ramp > 0) & (t < ramp), 0.5 * (1.0 - np.cos(np.pi * t / np.where(ramp > 0, ramp, 1.0))), 1.0)


@pytest.mark.parametrize("damping", [0.0, 3.0e6])
def test_free_and_prescribed_axes_against_a_float64_reference(device, rng, damping):
    n, dt, time = 64, 1e-7, 2.5e-7
    f32 = lambda a: np.asarray(a, np.float32).astype(np.float64)  # noqa: E731 (what the device holds)
    reference = f32(rng.uniform(-1e-3, 1e-3, (n, 3)))
    u = f32(rng.normal(size=(n, 3)) * 1e-6)
    x = f32(reference + u)
    v, a, xsph = f32(rng.normal(size=(n, 3))), f32(rng.normal(size=(n, 3)) * 1e6), f32(rng.normal(size=(n, 3)) * 0.1)
    constraint = np.zeros(n, np.int32)
    constraint[:16] = VX  # x velocity, y and z free
    constraint[16:32] = DX | (DX << 1) | (DX << 2)  # all displacement
    constraint[32:40] = (VX << 1) | (DX << 2)  # y velocity, z displacement, x free
    prescribed = f32(rng.normal(size=(n, 3)))
    ramp = f32(np.where(rng.uniform(size=(n, 3)) < 0.5, 4e-7, 0.0))  # half ramping (s < 1), half not
    new_x, new_u, new_v = integrate(device, x, u, v, a, xsph, reference, constraint, prescribed, ramp, time, dt,
                                    damping)

    c = damping
    free_v = ((1 - 0.5 * c * dt) * v + a * dt) / (1 + 0.5 * c * dt)
    target = smooth(time, ramp) * prescribed
    velocity_axis = (constraint[:, None] & (VX << np.arange(3))) != 0
    displacement_axis = (constraint[:, None] & (DX << np.arange(3))) != 0
    exp_v = np.where(velocity_axis, target, np.where(displacement_axis, (target - u) / dt, free_v))
    motion = np.where(velocity_axis | displacement_axis, exp_v, free_v + xsph)
    exp_u = np.where(displacement_axis, target, u + motion * dt)
    exp_x = np.where(displacement_axis, reference + target, x + motion * dt)
    # float32 arithmetic: a few ulps of each quantity's own scale
    np.testing.assert_allclose(new_v, exp_v, rtol=1e-5, atol=1e-5 * np.abs(exp_v).max())
    np.testing.assert_allclose(new_u, exp_u, rtol=1e-5, atol=1e-12)
    np.testing.assert_allclose(new_x, exp_x, rtol=1e-6, atol=1e-11)
    # a displacement axis past its ramp sits exactly on its target (the kernel writes it, not the rate's sum)
    settled = displacement_axis & (ramp == 0)
    assert settled.sum() > 10 and np.array_equal(new_u[settled], prescribed[settled])
    if damping:
        undamped = v + a * dt
        assert np.abs(new_v[~(velocity_axis | displacement_axis)] - undamped[~(velocity_axis | displacement_axis)]).max() \
            > 1e-2 * np.abs(undamped).max()  # the damping does act


def test_the_ramp_is_smooth_and_reaches_one(device):
    """s(t) = (1 - cos(pi t / T)) / 2: 0 at the start, 1/2 halfway, 1 from T on, rate 0 at both ends."""
    times = np.array([0.0, 0.25, 0.5, 0.75, 1.0, 2.0]) * 1e-6
    got = []
    for t in times:
        _, u, _ = integrate(device, [[0, 0, 0]], [[0, 0, 0]], [[0, 0, 0]], [[0, 0, 0]], [[0, 0, 0]], [[0, 0, 0]],
                            [DX], [[1.0, 0, 0]], [[1e-6, 0, 0]], t, 1e-8, 0.0)
        got.append(u[0, 0])
    expected = 0.5 * (1 - np.cos(np.pi * np.minimum(times / 1e-6, 1.0)))
    np.testing.assert_allclose(got, expected, atol=1e-6)  # float32 cos
