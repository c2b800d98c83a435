"""The guard and the diagnostics kernels against hand-made states."""

import numpy as np
import pytest
import warp as wp

from warpsph.kernels.diagnostics import accumulate_boundary_work, check_particles, record_station_history


def guard(device, positions, velocities, shepard, correction, limit=100.0):
    status = wp.zeros(1, dtype=wp.int32, device=device)
    offender = wp.zeros(1, dtype=wp.int32, device=device)
    wp.launch(check_particles, dim=len(positions), device=device,
              inputs=[wp.array(np.asarray(positions, np.float32), dtype=wp.vec3, device=device),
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


def test_station_history_and_boundary_work(device, rng):
    n = 30
    strain = rng.normal(size=(n, 3, 3))
    stress = rng.normal(size=(n, 3, 3)) * 1e6
    damage = rng.uniform(size=n)
    members = np.array([3, 7, 11, 29], dtype=np.int32)
    history = wp.zeros(4, dtype=wp.vec3, device=device)
    wp.launch(record_station_history, dim=1, device=device,
              inputs=[wp.array(members, dtype=wp.int32, device=device),
                      wp.array(strain.astype(np.float32), dtype=wp.mat33, device=device),
                      wp.array(stress.astype(np.float32), dtype=wp.mat33, device=device),
                      wp.array(damage.astype(np.float32), dtype=wp.float32, device=device), 2],
              outputs=[history])
    expected = [strain[members, 0, 0].mean(), stress[members, 0, 0].mean(), damage[members].mean()]
    np.testing.assert_allclose(history.numpy()[2], expected, rtol=1e-5)  # float32 mean of 4 values
    assert np.all(history.numpy()[[0, 1, 3]] == 0.0)  # only the requested slot is written

    masses = rng.uniform(1, 2, n)
    acceleration = rng.normal(size=(n, 3)) * 1e6
    drive = rng.normal(size=(n, 3)) * 10
    work = wp.array([5.0], dtype=wp.float64, device=device)
    wp.launch(accumulate_boundary_work, dim=1, device=device,
              inputs=[wp.array(members, dtype=wp.int32, device=device),
                      wp.array(masses.astype(np.float32), dtype=wp.float32, device=device),
                      wp.array(acceleration.astype(np.float32), dtype=wp.vec3, device=device),
                      wp.array(drive.astype(np.float32), dtype=wp.vec3, device=device), 1e-6],
              outputs=[work])
    power = -np.sum(masses[members] * np.einsum("ia,ia->i", acceleration[members], drive[members]))
    assert work.numpy()[0] == pytest.approx(5.0 + power * 1e-6, rel=1e-5)  # float32 products, float64 sum
