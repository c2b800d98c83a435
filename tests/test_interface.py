"""The rigid-matrix interface where the voxels put it (docs/theory_specimens.md, 'Where the
interface lies'): a patch test across a flat face of a rigid body.

A lattice of cubes, the lower layers one rigid body, the rest clay, deformed by a piecewise-affine
map that is continuous across the face z = 0 between them: the body turned by R, the clay by
R (I + g (x) e_z), the only affine field that meets the turned body all along the face. Every clay
particle's F must be R (I + g (x) e_z), the first layers beside the body included, and the body's
particles' F must be R. The plain corrected gradient, which sees each rigid neighbour at its own
centre, gets the first layers' F wrong by about |g| / 4 (the clay between a particle and its
rigid neighbours' centres counted as if it were all clay). Total-Lagrangian, the pair crosses
the face where its reference segment does, exactly; updated-Lagrangian, where the reference
segment did: the current one of a strained pair crosses it a strain's share away from there.
"""

import numpy as np
import pytest
import warp as wp

from conftest import DEVICES
from warpsph.core.model import Model, cell_order
from warpsph.core.problem import Problem
from warpsph.core.solver import Solver
from warpsph.io.params import Material, Numerics

DX = 1.0e-6
SHAPE = (7, 7, 9)  # x, y, z cubes; the lowest 3 layers are the body
BODY_LAYERS = 3
CLAY = Material(youngs_modulus=5.0e9, poisson_ratio=0.3, density=2350.0, damage_model="none")
QUARTZ = Material(kind="rigid", density=2650.0)
# g [-]: its first layer's error in the plain gradient (about |g| / 4) lies far above round-off,
# and the updated-Lagrangian pass, which finds where a pair crosses the face from the reference
# distances to it, is exact to first order only: off by about |g|^2 / 4 in F
SHEAR = np.array([0.002, -0.0015, 0.003])
AXIS, ANGLE = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5]), 0.3  # [rad]


def rotation_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * k @ k


def layered_problem(formulation: str) -> Problem:
    """The lattice of cubes of edge DX, the face between body and clay at z = 0."""
    axes = [(np.arange(n) + 0.5) * DX for n in SHAPE]
    x = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    x[:, 2] -= BODY_LAYERS * DX
    numerics = Numerics(smoothing_length=1.9 * DX, formulation=formulation)
    x = x[cell_order(x, numerics.support_radius)]
    rigid = x[:, 2] < 0.0
    n = len(x)
    return Problem(positions=x, volumes=np.full(n, DX**3), material_id=rigid.astype(np.int32),
                   materials={"clay": CLAY, "quartz": QUARTZ}, spacing=DX, numerics=numerics, end_time=1e-9,
                   frames=1, body_id=np.where(rigid, 0, -1).astype(np.int32))


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("formulation", ["ulsph", "tlsph"])
def test_a_piecewise_affine_field_across_a_rigid_face_is_reproduced_exactly(device, formulation):
    problem = layered_problem(formulation)
    model = Model.from_problem(problem, device)
    reference = problem.positions.astype(np.float32).astype(np.float64)
    rigid = problem.body_id >= 0
    r = rotation_matrix(AXIS, ANGLE)
    clay_map = r @ (np.eye(3) + np.outer(SHEAR, [0.0, 0.0, 1.0]))
    current = np.where(rigid[:, None], reference @ r.T, reference @ clay_map.T)
    state = model.state()
    state.positions.assign(current.astype(np.float32))
    state.displacements.assign((current - reference).astype(np.float32))
    half = 0.5 * ANGLE
    state.body_rotation.assign(np.array([[*(np.sin(half) * AXIS), np.cos(half)]], np.float32))
    solver = Solver(model)
    solver.initialise(state)
    f = solver.fields.deformation_gradient.numpy().astype(np.float64)
    # float32 coordinates of about 10 dx carry ~1e-6 dx of rounding; the corrected gradient
    # divides differences over about a dx by the moment matrix: 1e-5 of F is round-off
    assert np.abs(f[~rigid] - clay_map).max() < 1e-5
    assert np.abs(f[rigid] - r).max() < 1e-6  # the body's rotation matrix in float32
    strain = solver.fields.strain.numpy().astype(np.float64)
    assert np.abs(strain[rigid]).max() == 0.0  # a rigid particle does not deform
    # the body's particles beside the face carry the clay's stress: its law at the clay's strain
    # where the two meet (kernels.bodies.extrapolate_rigid_stress), uniform here
    sigma = solver.fields.stress_cauchy.numpy().astype(np.float64)
    clay_stress = sigma[~rigid].mean(axis=0)
    beside = rigid & (reference[:, 2] > -DX)  # the first layer: the support reaches no clay from the next
    # float32 round-off (total-Lagrangian); updated-Lagrangian its first-order reading of where a
    # strained pair crosses the face (module docstring): an error of about g^2 in the strain the
    # body's one-sided stencil reads, g of the stress
    bound = 1e-4 if formulation == "tlsph" else np.abs(SHEAR).max()
    assert np.abs(sigma[beside] - clay_stress).max() < bound * np.abs(clay_stress).max()
