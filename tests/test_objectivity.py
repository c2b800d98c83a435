"""Objectivity and angular momentum (docs/theory.md, 'The objective stress').

A free elastic box given a rigid spin must turn as one body: the corotational law leaves a rigid
rotation stress-free, its Cauchy stress is symmetric, and the variational form then conserves
angular momentum to round-off. Under the paper's small-strain law (P = C : (sym F - I),
sigma = P F^T / J) the same run loses 31% of its angular momentum, moves pairs by 0.56 dx and
turns 11.6% short, so those three bounds fail there; its stress stays under the bound (7.5e-5
E theta at the sampled steps), since the box deforms until the spurious strain is small.

- kernels: the stretch strain V - I and the stresses (P, sigma) of the corotational law against
  a float64 NumPy polar decomposition, for deformation gradients with rotations of up to 90
  degrees and stretches from 0.5 to 2.
- the spin: a 10^3 box of clay with the specimen's numerics (support 1.9 dx, viscosity, hourglass
  control from displacements, XSPH), no boundary condition, turned by 0.3 rad about the skew axis
  (1, 2, 3)/sqrt(14) in 3916 steps of the specimen's time step, so slowly that the centripetal
  stress it must carry, rho omega^2 R^2, is 4e-5 E theta.
"""

import numpy as np
import pytest
import warp as wp

from conftest import DEVICES, free_body_model
from reference import stretch_strain as stretch_strain_reference
from warpsph.kernels.damage import MaterialParams, corotational_stresses
from warpsph.kernels.kinematics import stretch_strain
from warpsph.core.model import material_params
from warpsph.io.params import Material, Numerics
from warpsph.core.solver import Solver

DX = 1.0e-6
EDGE = 10
STEPS = 3916
THETA = 0.3
AXIS = np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)
CLAY = Material(youngs_modulus=5.0e9, poisson_ratio=0.3, density=2350.0, damage_model="none")


def rotation_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * k @ k


def polar_left(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(V, R) of F = V R in float64."""
    v = stretch_strain_reference(f) + np.eye(3)
    return v, np.linalg.solve(v, f)


@wp.kernel
def evaluate_law(gradients: wp.array(dtype=wp.mat33), damage: wp.array(dtype=wp.float32),
                 material: MaterialParams, strain: wp.array(dtype=wp.mat33), pk1: wp.array(dtype=wp.mat33),
                 cauchy: wp.array(dtype=wp.mat33)):
    i = wp.tid()
    f = gradients[i]
    e = stretch_strain(f - wp.identity(n=3, dtype=wp.float32))
    p, sigma = corotational_stresses(e, f, damage[i], material)
    strain[i] = e
    pk1[i] = p
    cauchy[i] = sigma


@pytest.mark.parametrize("device", DEVICES)
def test_stretch_strain_and_stresses_against_a_float64_polar_decomposition(device, rng):
    n = 400
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    rotations = np.stack([rotation_matrix(a, t) for a, t in zip(axes, rng.uniform(0, np.pi / 2, n))])
    q, _ = np.linalg.qr(rng.normal(size=(n, 3, 3)))
    stretches = np.einsum("iak,ik,ibk->iab", q, rng.uniform(0.5, 2.0, (n, 3)), q)
    f = stretches @ rotations
    damage = rng.uniform(0.0, 0.9, n)
    material = Material(youngs_modulus=5.0e9, poisson_ratio=0.3, damage_model="2", initial_failure_strain=1e-3,
                        critical_failure_strain=1e-2)
    out = [wp.zeros(n, dtype=wp.mat33, device=device) for _ in range(3)]
    wp.launch(evaluate_law, dim=n, device=device,
              inputs=[wp.array(f.astype(np.float32), dtype=wp.mat33, device=device),
                      wp.array(damage.astype(np.float32), dtype=wp.float32, device=device),
                      material_params(material)], outputs=out)
    strain, pk1, cauchy = (o.numpy().astype(np.float64) for o in out)

    v, r = polar_left(f)
    b = v - np.eye(3)
    np.testing.assert_allclose(strain, b, rtol=0, atol=2e-6)  # float32 Newton on stretches 0.5-2: ~10 ulp
    beta = material.critical_failure_strain / material.initial_failure_strain - 1.0
    ratio = ((1.0 - damage) / (1.0 + beta * damage))[:, None, None]
    lam, mu = material.lame_lambda, material.shear_modulus
    tau = ratio * (lam * np.trace(b, axis1=1, axis2=2)[:, None, None] * np.eye(3) + 2.0 * mu * b)
    scale = np.abs(tau).max()
    np.testing.assert_allclose(pk1, tau @ r, rtol=0, atol=1e-5 * scale)  # float32 products of O(1) matrices
    expected = tau @ v / np.linalg.det(f)[:, None, None]
    np.testing.assert_allclose(cauchy, expected, rtol=0, atol=1e-5 * scale)  # the same round-off
    assert np.array_equal(cauchy, np.swapaxes(cauchy, 1, 2))  # symmetrised, not merely close
    # a rotation alone is stress-free: F = R gives V - I = 0 to round-off
    rotated = np.zeros(n)
    for k in range(n):
        rotated[k] = np.abs(polar_left(rotations[k])[0] - np.eye(3)).max()
    assert rotated.max() < 1e-12


def spin_run(device):
    """The spun box after STEPS steps: (positions at the start and end, velocities at the start
    and end, masses, the largest |sigma| seen over the run [Pa])."""
    centres = (np.arange(EDGE) + 0.5 - 0.5 * EDGE) * DX
    x0 = np.stack(np.meshgrid(centres, centres, centres, indexing="ij"), axis=-1).reshape(-1, 3)
    numerics = Numerics(smoothing_length=1.9 * DX, hourglass_separation="displacements")
    model = free_body_model(x0, DX, CLAY, numerics, device)
    dt = numerics.courant * DX / CLAY.p_wave_speed
    omega = (THETA / (STEPS * dt)) * AXIS
    v0 = np.cross(omega, x0)
    state, spare = model.state(), model.state()
    state.velocities.assign(v0.astype(np.float32))
    solver = Solver(model)
    solver.initialise(state)
    largest = 0.0
    for step in range(STEPS):
        solver.step(state, spare, dt)
        state, spare = spare, state
        if step % 100 == 99:
            largest = max(largest, float(np.abs(solver.fields.stress_cauchy.numpy()).max()))
    masses = model.masses.numpy().astype(np.float64)
    return (x0, state.positions.numpy().astype(np.float64), v0, state.velocities.numpy().astype(np.float64), masses,
            largest)


@pytest.fixture(scope="module", params=DEVICES)
def spun(request):
    return spin_run(request.param)


def test_a_spun_box_carries_no_stress_beyond_its_centripetal_load(spun):
    *_, largest = spun
    # rho omega^2 R^2 is 4e-5 E theta; the small-strain law's -theta^2/2 strain gives ~0.1 E theta
    assert largest < 1e-4 * CLAY.youngs_modulus * THETA


def test_a_spun_box_keeps_its_angular_momentum(spun):
    x0, x, v0, v, m, _ = spun
    start = (m[:, None] * np.cross(x0, v0)).sum(axis=0)
    end = (m[:, None] * np.cross(x, v)).sum(axis=0)
    # symmetric sigma with the full-neighbourhood correction: exact but for XSPH and float32 rounding
    assert np.linalg.norm(end - start) < 1e-5 * np.linalg.norm(start)


def test_a_spun_box_keeps_its_shape_and_turns_by_its_spin(spun):
    x0, x, *_ = spun
    before = np.linalg.norm(x0[:, None] - x0[None], axis=-1)
    after = np.linalg.norm(x[:, None] - x[None], axis=-1)
    # an objective law strains nothing; the small-strain law's residual strain moves pairs by ~0.5 dx
    assert np.abs(after - before).max() < 0.01 * DX
    # the rotation that best maps the start onto the end (Kabsch), and its angle
    a, b = x0 - x0.mean(axis=0), x - x.mean(axis=0)
    u, _, wt = np.linalg.svd(b.T @ a)
    fitted = u @ np.diag([1.0, 1.0, np.linalg.det(u @ wt)]) @ wt
    angle = np.arccos(np.clip(0.5 * (np.trace(fitted) - 1.0), -1.0, 1.0))
    # the spin's own angle; XSPH smooths the velocity at the free faces (a fraction of a per cent)
    assert angle == pytest.approx(THETA, rel=1e-2)
    axis = np.array([fitted[2, 1] - fitted[1, 2], fitted[0, 2] - fitted[2, 0], fitted[1, 0] - fitted[0, 1]])
    assert np.dot(axis / np.linalg.norm(axis), AXIS) > 0.9999  # about the axis it was spun about
