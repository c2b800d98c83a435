"""Rigid bodies in a deformable matrix (kernels/bodies.py, warpsph/core/bodies.py), on a small voxel
specimen: a 16^3 clay box with one rigid quartz grain (radius 3.5 voxels) and one pore.

- kinematics: the whole specimen translated or rotated as one keeps the grain's particles exactly
  rigid and the matrix unstrained;
- the body's force and torque equal a float64 NumPy reduction of the pair forces between its
  particles and the matrix (the variational form's stress terms, the body's particles carrying
  their matrix neighbours' averaged stress), with the body's list cut into several chunks;
- a rigid particle's stress is the kernel average of its deformable neighbours' stresses;
- reruns are bit-identical; linear momentum of a free specimen with the body is conserved to
  round-off, and so is its angular momentum (the body's with its inertia tensor), with and
  without the body: the Cauchy stress is symmetric (docs/theory.md, 'The objective stress') and
  the stress terms of pairs inside the body are kept, so every particle's correction matrix is
  the inverse of the moment over the pairs its momentum sum runs over.
"""

import numpy as np
import pytest

import warpsph.core.bodies as bodies_module
from conftest import DEVICES
from warpsph.core.model import Model, cell_order
from warpsph.io.params import Material, Numerics
from warpsph.core.problem import Problem
from warpsph.core.solver import Solver

DX = 1.0e-6
EDGE = 16
CLAY = Material(youngs_modulus=5.0e9, poisson_ratio=0.3, density=2350.0, damage_model="none")
QUARTZ = Material(kind="rigid", density=2650.0)
GRAIN_CENTRE = np.array([1.0, -0.5, 0.5]) * DX
GRAIN_RADIUS = 3.5 * DX


def specimen_problem(numerics: Numerics | None = None) -> Problem:
    """The box (centred on the origin), the grain as body 0, a pore of radius 2 voxels."""
    centres = (np.arange(EDGE) + 0.5 - 0.5 * EDGE) * DX
    x = np.stack(np.meshgrid(centres, centres, centres, indexing="ij"), axis=-1).reshape(-1, 3)
    pore = np.linalg.norm(x - np.array([-3.5, 3.5, -3.5]) * DX, axis=1) < 2.0 * DX
    x = x[~pore]
    numerics = numerics or Numerics(smoothing_length=2.5 * DX, hourglass_separation="displacements")
    x = x[cell_order(x, numerics.support_radius)]
    grain = np.linalg.norm(x - GRAIN_CENTRE, axis=1) < GRAIN_RADIUS
    n = len(x)
    return Problem(positions=x, volumes=np.full(n, DX**3), material_id=grain.astype(np.int32),
                   materials={"clay": CLAY, "quartz": QUARTZ}, spacing=DX, numerics=numerics, end_time=1e-9,
                   frames=1, body_id=np.where(grain, 0, -1).astype(np.int32))


def advance(model: Model, velocities: np.ndarray, body_velocity, body_omega, steps: int, dt: float):
    """Run ``steps`` steps from the reference configuration with the given initial motion; the
    final state and the solver."""
    state, spare = model.state(), model.state()
    state.velocities.assign(velocities.astype(np.float32))
    if model.bodies.count:
        state.body_velocity.assign(np.asarray([body_velocity], np.float32))
        state.body_angular_velocity.assign(np.asarray([body_omega], np.float32))
    solver = Solver(model)
    solver.initialise(state)
    for _ in range(steps):
        solver.step(state, spare, dt)
        state, spare = spare, state
    return state, solver


def time_step(problem: Problem) -> float:
    return problem.time_step_cfl


def pair_distances(x: np.ndarray) -> np.ndarray:
    return np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1)


@pytest.mark.parametrize("device", DEVICES)
def test_a_uniform_translation_moves_everything_rigidly(device):
    problem = specimen_problem()
    model = Model.from_problem(problem, device)
    velocity = np.array([3.0, -2.0, 1.0])  # m/s: 0.3 dx over the run
    steps, dt = 40, time_step(problem)
    n = problem.particle_count
    state, solver = advance(model, np.tile(velocity, (n, 1)), velocity, np.zeros(3), steps, dt)
    u = state.displacements.numpy().astype(np.float64)
    expected = velocity * steps * np.float32(dt)
    # float32 displacements summed over 40 steps: a few ulps of |u| each step
    assert np.abs(u - expected).max() < 1e-5 * np.linalg.norm(expected)
    strain = np.abs(solver.fields.strain.numpy()).max()
    assert strain < 1e-6  # float32 differences of equal displacements: round-off, far below any load's strain
    d = state.body_translation.numpy()[0].astype(np.float64)
    assert np.abs(d - expected).max() < 1e-5 * np.linalg.norm(expected)


@pytest.mark.parametrize("device", DEVICES)
def test_a_uniform_rotation_keeps_the_grain_rigid_and_the_matrix_unstrained(device):
    problem = specimen_problem()
    model = Model.from_problem(problem, device)
    omega = np.array([0.0, 0.0, 2.0e5])  # rad/s: 0.9 mrad over the run
    steps, dt = 40, time_step(problem)
    centre = model.bodies.centre[0]
    x0 = problem.positions
    v0 = np.cross(omega, x0 - centre)
    state, solver = advance(model, v0, np.zeros(3), omega, steps, dt)
    x = state.positions.numpy().astype(np.float64)
    grain = problem.body_id == 0
    before, after = pair_distances(x0[grain]), pair_distances(x[grain])
    # rigid: the body's particles are placed from its rotation, distances kept to float32 round-off
    assert np.abs(after - before).max() < 1e-6 * before.max()
    q = state.body_rotation.numpy()[0].astype(np.float64)
    angle = 2.0 * np.arctan2(np.linalg.norm(q[:3]), q[3])
    # the spin it was given: the matrix turns with it (its straight-line drift strains it by theta^2/2)
    assert angle == pytest.approx(np.linalg.norm(omega) * steps * dt, rel=1e-2)
    # unstrained to second order in theta: free particles drift on straight lines, O(theta^2); a
    # grain that did not turn with the matrix would strain it by ~theta
    theta = np.linalg.norm(omega) * steps * dt
    strain = np.abs(solver.fields.strain.numpy()[~grain]).max()
    assert strain < 0.02 * theta


def reaction_numpy(model: Model, solver: Solver, state) -> tuple[np.ndarray, np.ndarray]:
    """Force [N] and torque about the body's centre [N m] on body 0 in float64: the variational
    form's stress terms V_p V_j (sigma_p L_p + sigma_j L_j) grad W_pj of every neighbour j of every
    particle p of the body, sigma_p the body's extrapolated stress (the pairs inside the body add
    no force, but a torque; viscosity and hourglass off), each acting at x_p."""
    x = state.positions.numpy().astype(np.float64)
    masses = model.masses.numpy().astype(np.float64)
    volumes = masses / state.densities.numpy().astype(np.float64)
    factor = solver.fields.stress_correction.numpy().astype(np.float64)
    h = model.numerics.support_radius
    body = model.bodies.host_body_id
    centre = model.bodies.centre[0] + state.body_translation.numpy()[0]
    force, torque = np.zeros(3), np.zeros(3)
    for p in np.flatnonzero(body == 0):
        r_vec = x[p] - x
        r = np.linalg.norm(r_vec, axis=1)
        near = (r < h) & (r > 0)
        q = r[near] / h
        dw = np.where(q < 0.5, -6.0 * q + 9.0 * q**2, -3.0 * (1.0 - q) ** 2) * 16.0 / (np.pi * h**4)
        grad = (dw / r[near])[:, None] * r_vec[near]
        volume = (volumes[p] * volumes[near])[:, None]
        own = np.einsum("ab,jb->ja", factor[p], grad) * volume
        theirs = np.einsum("jab,jb->ja", factor[near], grad) * volume
        force += (own + theirs).sum(axis=0)
        torque += np.cross(x[p] - centre, own + theirs).sum(axis=0)
    return force, torque


@pytest.mark.parametrize("device", DEVICES)
def test_body_force_and_torque_equal_a_numpy_reduction_of_the_pair_forces(device, monkeypatch):
    monkeypatch.setattr(bodies_module, "BODY_CHUNK", 16)  # the grain's 182 particles in 12 chunks
    problem = specimen_problem(Numerics(smoothing_length=2.5 * DX, viscosity_alpha=0.0, hourglass=0.0, xsph=0.0))
    model = Model.from_problem(problem, device)
    assert model.bodies.chunks > 5
    x0 = problem.positions
    # a shear and a stretch of the matrix about a point off the grain's centre: a force and a torque
    v0 = np.stack([2.0e5 * x0[:, 1], 1.0e5 * (x0[:, 0] - 2 * DX), 0.5e5 * x0[:, 2]], axis=1)
    state, solver = advance(model, v0, np.zeros(3), np.zeros(3), 6, time_step(problem))
    force_np, torque_np = reaction_numpy(model, solver, state)
    # the step after: the device's force and torque of the same state
    spare = model.state()
    solver.step(state, spare, time_step(problem))
    force = model.bodies.force.numpy()[0]
    torque = model.bodies.torque.numpy()[0]
    assert np.linalg.norm(force_np) > 0 and np.linalg.norm(torque_np) > 0
    # float32 pair sums on the device against float64: round-off of the sums of ~50 terms per particle
    assert np.linalg.norm(force - force_np) < 1e-4 * np.linalg.norm(force_np)
    assert np.linalg.norm(torque - torque_np) < 1e-4 * np.linalg.norm(torque_np)


def loaded_run(device, steps: int = 30, rigid: bool = True):
    problem = specimen_problem()
    if not rigid:  # the grain made of clay: the same specimen without a body
        problem.material_id[:], problem.body_id = 0, None
    model = Model.from_problem(problem, device)
    x0 = problem.positions
    v0 = np.stack([3.0e5 * x0[:, 0], -1.0e5 * x0[:, 2], 2.0e5 * x0[:, 1]], axis=1) + np.array([0.5, 0.0, -0.2])
    v0[problem.resolved_body_id == 0] = 0.0  # the body starts at rest
    state, _ = advance(model, v0, np.zeros(3), np.zeros(3), steps, time_step(problem))
    return model, state, v0


@pytest.mark.parametrize("device", DEVICES)
def test_reruns_with_a_body_are_bit_identical(device):
    _, first, _ = loaded_run(device)
    _, second, _ = loaded_run(device)
    for name in ("positions", "velocities", "body_velocity", "body_angular_velocity", "body_rotation"):
        assert np.array_equal(getattr(first, name).numpy(), getattr(second, name).numpy()), name


@pytest.mark.parametrize("device", DEVICES)
def test_linear_momentum_of_a_free_specimen_with_a_body_is_conserved(device):
    model, state, v0 = loaded_run(device, steps=60)
    masses = model.masses.numpy().astype(np.float64)[:, None]
    start = v0
    v = state.velocities.numpy().astype(np.float64)
    drift = np.linalg.norm((masses * v).sum(axis=0) - (masses * start).sum(axis=0))
    exchanged = float((masses * np.abs(v - start)).sum())
    assert exchanged > 0
    # pairwise antisymmetric forces, the body's share reduced in float64: round-off of float32 velocities
    assert drift < 1e-5 * exchanged


def quaternion_matrix(q: np.ndarray) -> np.ndarray:
    """R of a unit quaternion (x, y, z, w), Warp's order."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def angular_momentum(model: Model, state) -> tuple[np.ndarray, float]:
    """Total angular momentum about the origin [kg m^2/s]: the deformable particles' sum m x x v and
    each body's M x_b x V_b + R I0 R^T w_b (the inertia it is integrated with); and the scale
    sum m |x x v| over all particles."""
    x = state.positions.numpy().astype(np.float64)
    v = state.velocities.numpy().astype(np.float64)
    m = model.masses.numpy().astype(np.float64)[:, None]
    free = model.bodies.host_body_id < 0
    total = (m[free] * np.cross(x[free], v[free])).sum(axis=0)
    b = model.bodies
    for k in range(b.count):
        centre = b.centre[k] + state.body_translation.numpy()[k]
        r = quaternion_matrix(state.body_rotation.numpy()[k].astype(np.float64))
        w = state.body_angular_velocity.numpy()[k].astype(np.float64)
        total += b.mass[k] * np.cross(centre, state.body_velocity.numpy()[k]) + r @ b.inertia[k] @ r.T @ w
    return total, float((m * np.linalg.norm(np.cross(x, v), axis=1)[:, None]).sum())


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("rigid", [True, False], ids=["with-grain", "without"])
def test_angular_momentum_of_a_free_specimen_is_conserved(device, rigid):
    problem_model, state, v0 = loaded_run(device, steps=60, rigid=rigid)
    m = problem_model.masses.numpy().astype(np.float64)[:, None]
    x0 = problem_model.reference_positions.numpy().astype(np.float64)
    start = (m * np.cross(x0, v0)).sum(axis=0)  # bodies start at rest
    end, scale = angular_momentum(problem_model, state)
    # exact but for float32 rounding and XSPH, which moves positions by a smoothed velocity (and
    # not the body's): the stress terms inside the body skipped give 1.3e-4, a law whose Cauchy
    # stress is not symmetric 8.8e-5, the body's pushes taken at the interface crossings instead
    # of at x_p 1.2e-4
    assert np.linalg.norm(end - start) < 1e-6 * scale


@pytest.mark.parametrize("device", DEVICES)
def test_a_rigid_particle_carries_its_matrix_law_at_the_matrix_strain_where_they_meet(device):
    problem = specimen_problem(Numerics(smoothing_length=2.5 * DX, viscosity_alpha=0.0, hourglass=0.0, xsph=0.0))
    model = Model.from_problem(problem, device)
    x0 = problem.positions
    v0 = np.stack([2.0e5 * x0[:, 1], 1.0e5 * (x0[:, 0] - 2 * DX), 0.5e5 * x0[:, 2]], axis=1)
    state, solver = advance(model, v0, np.zeros(3), np.zeros(3), 6, time_step(problem))
    x = state.positions.numpy().astype(np.float64)
    u = state.displacements.numpy().astype(np.float64)
    volumes = model.masses.numpy().astype(np.float64) / state.densities.numpy().astype(np.float64)
    sigma = solver.fields.stress_cauchy.numpy().astype(np.float64)
    distance = model.bodies.interface_distance.numpy().astype(np.float64)
    rotation = quaternion_matrix(state.body_rotation.numpy()[0].astype(np.float64))
    body = model.bodies.host_body_id
    h = model.numerics.support_radius
    lame, shear = CLAY.lame_lambda, CLAY.shear_modulus
    from_strain = averaged = 0
    for p in np.flatnonzero(body == 0):
        r = np.linalg.norm(x - x[p], axis=1)
        near = (r < h) & (body < 0)
        if not near.any():
            assert np.abs(sigma[p]).max() == 0.0  # deep inside: no matrix neighbour, no stress
            continue
        offset = x[near] - x[p]
        t = (distance[p] / (distance[p] + distance[near]))[:, None]
        u_seen = u[p] + (t * offset) @ (np.eye(3) - rotation)  # (I - R^T) (y - x_p), row vectors
        g = ((1.0 - r[near] / h) / h)[:, None] * offset
        a = np.einsum("ja,jb->ab", (u[near] - u_seen) / h, g)
        b = np.einsum("ja,jb->ab", (1.0 - t) * offset / h, g)
        if abs(np.linalg.det(b)) > 1e-2 * (np.trace(b) / 3.0) ** 3:
            f = np.linalg.inv(np.eye(3) - a @ np.linalg.inv(b))  # updated-Lagrangian: H = du/dx
            values, vectors = np.linalg.eigh(f @ f.T)
            stretch = vectors @ np.diag(np.sqrt(values)) @ vectors.T
            e = stretch - np.eye(3)
            tau = lame * np.trace(e) * np.eye(3) + 2.0 * shear * e
            cauchy = tau @ stretch / np.linalg.det(f)
            expected = 0.5 * (cauchy + cauchy.T)
            from_strain += 1
        else:
            q = r[near] / h
            w = volumes[near] * np.where(q < 0.5, 0.5 - 3 * q**2 + 3 * q**3, (1 - q) ** 3)
            expected = np.einsum("j,jab->ab", w, sigma[near]) / w.sum()
            averaged += 1
        # float32 sums of a few dozen terms, through B^-1 (conditioned to MIN_SPREAD) and F
        assert np.abs(sigma[p] - expected).max() < 1e-4 * np.abs(expected).max()
    assert from_strain > 20 and averaged > 0
