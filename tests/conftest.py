"""Shared fixtures: every kernel test runs on the CPU, and on cuda:0 when one is present."""

import numpy as np
import pytest
import warp as wp

wp.config.log_level = wp.LOG_WARNING
wp.init()

DEVICES = ["cpu"] + (["cuda:0"] if wp.is_cuda_available() else [])


@pytest.fixture(params=DEVICES)
def device(request):
    return request.param


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)


def jittered_lattice(rng, shape=(6, 5, 4), spacing=1.0e-3, jitter=0.15):
    """A block of particles on a cubic lattice, each moved by up to jitter*spacing: edges, faces
    and corners included, and no symmetry that could hide an index error."""
    grid = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), axis=-1).reshape(-1, 3)
    positions = grid * spacing + rng.uniform(-jitter, jitter, grid.shape) * spacing
    return positions.astype(np.float64)


def free_body_model(positions, spacing, material, numerics, device, material_id=None, materials=None):
    """A Model of particles of volume spacing^3 with no boundary condition (every particle free):
    one material, or ``materials`` (name -> Material) indexed by ``material_id``."""
    from warpsph.core.model import Model
    from warpsph.core.problem import Problem

    n = len(positions)
    table = materials if materials is not None else {"body": material}
    ids = np.zeros(n, np.int32) if material_id is None else np.asarray(material_id, np.int32)
    problem = Problem(positions=np.asarray(positions, np.float64), volumes=np.full(n, spacing**3), material_id=ids,
                      materials=table, spacing=spacing, numerics=numerics, end_time=1e-6, frames=1)
    return Model.from_problem(problem, device)


def stretch_and_bend(x, half_length, length, material):
    """Initial velocities [m/s] that stress and damage a free bar along x: a stretch reaching
    6 eps_t0 c at the ends, a bending profile in y and a uniform drift (so no symmetry hides a
    momentum error)."""
    stretch = 6.0 * material.initial_failure_strain * material.wave_speed
    v0 = np.zeros((len(x), 3))
    v0[:, 0] = stretch * x[:, 0] / half_length
    v0[:, 1] = 0.2 * stretch * np.cos(np.pi * x[:, 0] / length)
    return v0 + np.array([1.0, -2.0, 0.5])
