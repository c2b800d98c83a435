"""The guard and the diagnostics kernels against hand-made states."""

import numpy as np
import pytest
import warp as wp

from warpsph.kernels.diagnostics import (accumulate_boundary_work, boundary_power_partials, check_particles,
                                        reaction_partials, record_group_history, sum_reaction_force)


def guard(device, positions, velocities, shepard, correction, limit=100.0, listed=()):
    status = wp.zeros(1, dtype=wp.int32, device=device)
    offender = wp.zeros(1, dtype=wp.int32, device=device)
    wp.launch(check_particles, dim=len(listed) or len(positions), device=device,
              inputs=[wp.array(np.asarray(listed, np.int32), dtype=wp.int32, device=device),
                      wp.array(np.asarray(positions, np.float32), dtype=wp.vec3, device=device),
                      wp.array(np.asarray(velocities, np.float32), dtype=wp.vec3, device=device),
                      wp.array(np.asarray(shepard, np.float32), dtype=wp.float32, device=device),
                      wp.array(np.asarray(correction, np.float32), dtype=wp.mat33, device=device), limit],
              outputs=[status, offender])
    return int(status.numpy()[0]), int(offender.numpy()[0])


@pytest.mark.parametrize("case,expected", [("sane", 0), ("nan position", 1), ("inf velocity", 1),
                                           ("zero shepard", 3), ("nan shepard", 3), ("inf correction", 3),
                                           ("too fast", 2)])
def test_guard_names_what_went_wrong_and_where(device, case, expected):
    n = 20
    x, v = np.zeros((n, 3)), np.zeros((n, 3))
    s, corr = np.ones(n), np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    k = 13
    if case == "nan position":
        x[k, 1] = np.nan
    elif case == "inf velocity":
        v[k, 2] = np.inf
    elif case == "zero shepard":
        s[k] = 0.0
    elif case == "nan shepard":
        s[k] = np.nan
    elif case == "inf correction":
        corr[k, 0, 2] = np.inf
    elif case == "too fast":
        v[k, 0] = 101.0  # limit 100 m/s
    status, offender = guard(device, x, v, s, corr)
    assert status == expected
    if expected:
        assert offender == k


def test_guard_over_listed_particles_sees_only_them(device):
    """A decomposed rank checks its own particles: a broken particle left off the list is not
    seen, one on it is, under its own index."""
    n = 20
    x, v = np.zeros((n, 3)), np.zeros((n, 3))
    s, corr = np.ones(n), np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    corr[13, 1, 1] = np.nan  # a ghost's correction from its truncated neighbourhood, say
    v[4, 0] = 101.0
    assert guard(device, x, v, s, corr, listed=[0, 2, 4, 19]) == (2, 4)
    assert guard(device, x, v, s, corr, listed=[0, 2, 19]) == (0, 0)
    assert guard(device, x, v, s, corr) == (3, 13)  # the worst code, at the largest index flagged


def test_group_history_boundary_work_and_reaction(device, rng):
    """Float64 references: a group's mean strain_aa, P_aa and D along a chosen axis; the power of
    the forces holding each particle's prescribed axes only; the reaction force on a group."""
    n = 30
    strain = rng.normal(size=(n, 3, 3))
    stress = rng.normal(size=(n, 3, 3)) * 1e6
    damage = rng.uniform(size=n)
    members = np.array([3, 7, 11, 29], dtype=np.int32)
    history = wp.zeros(4, dtype=wp.vec3, device=device)
    wp.launch(record_group_history, dim=1, device=device,
              inputs=[wp.array(members, dtype=wp.int32, device=device),
                      wp.array(strain.astype(np.float32), dtype=wp.mat33, device=device),
                      wp.array(stress.astype(np.float32), dtype=wp.mat33, device=device),
                      wp.array(damage.astype(np.float32), dtype=wp.float32, device=device), 1, 2],
              outputs=[history])
    expected = [strain[members, 1, 1].mean(), stress[members, 1, 1].mean(), damage[members].mean()]
    np.testing.assert_allclose(history.numpy()[2], expected, rtol=1e-5)  # float32 mean of 4 values
    assert np.all(history.numpy()[[0, 1, 3]] == 0.0)  # only the requested slot is written

    masses = rng.uniform(1, 2, n)
    acceleration = rng.normal(size=(n, 3)) * 1e6
    old_v, new_v = rng.normal(size=(n, 3)) * 10, rng.normal(size=(n, 3)) * 10
    # velocity bits 1, 2, 4 and displacement bits 8, 16, 32 (kernels.integration): x only; y and z; all
    constraint = np.zeros(n, np.int32)
    constraint[members] = [1, 2 | 32, 1 | 2 | 4, 8 | 16 | 32]
    mask = np.array([[1, 0, 0], [0, 1, 1], [1, 1, 1], [1, 1, 1]], dtype=np.float64)

    def arr(a, dtype):
        return wp.array(np.asarray(a, np.float32 if dtype != wp.int32 else np.int32), dtype=dtype, device=device)

    # chunks of 3 members: two threads' partial sums, then their ordered total
    chunk, chunks = 3, 2
    power = wp.zeros(chunks, dtype=wp.float64, device=device)
    wp.launch(boundary_power_partials, dim=chunks, device=device,
              inputs=[arr(members, wp.int32), arr(masses, wp.float32), arr(acceleration, wp.vec3), arr(new_v, wp.vec3),
                      arr(constraint, wp.int32), chunk], outputs=[power])
    work = wp.array([5.0], dtype=wp.float64, device=device)
    wp.launch(accumulate_boundary_work, dim=1, device=device, inputs=[power, 1e-6], outputs=[work])
    held = acceleration[members] * mask
    each = -masses[members] * np.einsum("ia,ia->i", held, new_v[members])
    # float32 products, float64 sums
    np.testing.assert_allclose(power.numpy(), [each[:3].sum(), each[3:].sum()], rtol=1e-5)
    assert work.numpy()[0] == pytest.approx(5.0 + each.sum() * 1e-6, rel=1e-5)

    dt = 1e-3
    forces = wp.zeros(chunks, dtype=wp.vec3d, device=device)
    wp.launch(reaction_partials, dim=chunks, device=device,
              inputs=[arr(members, wp.int32), arr(masses, wp.float32), arr(acceleration, wp.vec3), arr(old_v, wp.vec3),
                      arr(new_v, wp.vec3), arr(constraint, wp.int32), dt, chunk], outputs=[forces])
    reaction = wp.zeros(2, dtype=wp.vec3d, device=device)
    wp.launch(sum_reaction_force, dim=1, device=device, inputs=[forces, 1], outputs=[reaction])
    imposed = (new_v[members] - old_v[members]) / dt - acceleration[members]
    expected = np.sum(masses[members, None] * imposed * mask, axis=0)
    # float32 differences of ~10 m/s velocities over dt, against accelerations of 1e6
    np.testing.assert_allclose(reaction.numpy()[1], expected, rtol=1e-5, atol=1e-5 * np.abs(expected).max())
    assert np.all(reaction.numpy()[0] == 0.0)
