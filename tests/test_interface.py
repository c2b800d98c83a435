"""The interfaces where the voxels put them (docs/theory_specimens.md, 'Where the interface
lies', 'Between two deformable materials'): patch tests across a flat face of a rigid body and
between two elastic materials.

A lattice of cubes, the lower layers one rigid body, the rest clay, deformed by a piecewise-affine
map that is continuous across the face z = 0 between them: the body turned by R, the clay by
R (I + g (x) e_z), the only affine field that meets the turned body all along the face. Every clay
particle's F must be R (I + g (x) e_z), the first layers beside the body included, and the body's
particles' F must be R. The plain corrected gradient, which sees each rigid neighbour at its own
centre, gets the first layers' F wrong by about |g| / 4 (the clay between a particle and its
rigid neighbours' centres counted as if it were all clay). Total-Lagrangian, the pair crosses
the face where its reference segment does, exactly; updated-Lagrangian, where the reference
segment did: the current one of a strained pair crosses it a strain's share away from there.

Between two elastic materials the field is affine on each side, I + G below and I + G + a (x) e_z
above, continuous across the face, and turned by R: each side's F must be its own map, where the
plain gradient mixes the two sides' over a support's depth.

The momentum pass must then hold such a field at rest where it is in equilibrium: a laminate
whose traction is continuous across the face (the tangential stresses jump) feels no force on
any particle of a full neighbourhood, with either a rigid or an elastic lower side. With the
correction matrix of the crossings in the pass instead of the plain one, the particles within a
support of the face feel about 5% of |sigma| / (rho dx).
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
QUARTZ_ELASTIC = Material(youngs_modulus=94.5e9, poisson_ratio=0.074, density=2650.0, damage_model="none")
# g [-]: its first layer's error in the plain gradient (about |g| / 4) lies far above round-off,
# and the updated-Lagrangian pass, which finds where a pair crosses the face from the reference
# distances to it, is exact to first order only: off by about |g|^2 / 4 in F
SHEAR = np.array([0.002, -0.0015, 0.003])
AXIS, ANGLE = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5]), 0.3  # [rad]


def rotation_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * k @ k


def layered_problem(formulation: str, lower: Material = QUARTZ, shape=SHAPE, lower_layers: int = BODY_LAYERS,
                    hourglass_separation: str = "positions") -> Problem:
    """The lattice of ``shape`` cubes of edge DX, the face between the lower material's
    ``lower_layers`` (a body where it is rigid) and clay at z = 0."""
    axes = [(np.arange(n) + 0.5) * DX for n in shape]
    x = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    x[:, 2] -= lower_layers * DX
    numerics = Numerics(smoothing_length=1.9 * DX, formulation=formulation, hourglass_separation=hourglass_separation)
    x = x[cell_order(x, numerics.support_radius)]
    n = len(x)
    lower_side = x[:, 2] < 0.0
    return Problem(positions=x, volumes=np.full(n, DX**3), material_id=lower_side.astype(np.int32),
                   materials={"clay": CLAY, "quartz": lower}, spacing=DX, numerics=numerics, end_time=1e-9,
                   frames=1, body_id=np.where(lower_side, 0, -1).astype(np.int32) if lower.rigid else None)


def evaluated(model: Model, reference: np.ndarray, below: np.ndarray, lower_map: np.ndarray, clay_map: np.ndarray,
              body_rotation: np.ndarray | None = None):
    """(the solver, the state) of the lattice placed piecewise-affinely, the solver's fields
    evaluated there: the particles ``below`` the face by ``lower_map``, the others by
    ``clay_map`` (reference @ map^T)."""
    current = np.where(below[:, None], reference @ lower_map.T, reference @ clay_map.T)
    state = model.state()
    state.positions.assign(current.astype(np.float32))
    state.displacements.assign((current - reference).astype(np.float32))
    if body_rotation is not None:
        state.body_rotation.assign(body_rotation)
    solver = Solver(model)
    solver.initialise(state)
    return solver, state


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("formulation", ["ulsph", "tlsph"])
def test_a_piecewise_affine_field_across_a_rigid_face_is_reproduced_exactly(device, formulation):
    problem = layered_problem(formulation)
    model = Model.from_problem(problem, device)
    reference = problem.positions.astype(np.float32).astype(np.float64)
    rigid = problem.body_id >= 0
    r = rotation_matrix(AXIS, ANGLE)
    clay_map = r @ (np.eye(3) + np.outer(SHEAR, [0.0, 0.0, 1.0]))
    half = 0.5 * ANGLE
    solver, _ = evaluated(model, reference, rigid, r, clay_map,
                          np.array([[*(np.sin(half) * AXIS), np.cos(half)]], np.float32))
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


# the lower side's gradient and the jump across the face [-]: a general G (stretch, shear and
# spin) and a jump a (x) e_z that keeps the field continuous, both far above round-off
LOWER_GRADIENT = np.array([[0.001, -0.0004, 0.0007], [0.0003, -0.0008, 0.0002], [-0.0005, 0.0006, 0.0012]])
JUMP = np.array([0.003, -0.002, 0.004])


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("formulation", ["ulsph", "tlsph"])
def test_a_piecewise_affine_field_across_two_elastic_materials_is_reproduced_exactly(device, formulation):
    problem = layered_problem(formulation, QUARTZ_ELASTIC)
    model = Model.from_problem(problem, device)
    reference = problem.positions.astype(np.float32).astype(np.float64)
    lower = reference[:, 2] < 0.0
    r = rotation_matrix(AXIS, ANGLE)
    lower_map = r @ (np.eye(3) + LOWER_GRADIENT)
    clay_map = r @ (np.eye(3) + LOWER_GRADIENT + np.outer(JUMP, [0.0, 0.0, 1.0]))
    solver, _ = evaluated(model, reference, lower, lower_map, clay_map)
    f = solver.fields.deformation_gradient.numpy().astype(np.float64)
    # float32 round-off as in the rigid face's test (total-Lagrangian); updated-Lagrangian the
    # crossing's first-order position (module docstring): about |a|^2 of F, |a| = 5.4e-3
    bound = 1e-5 if formulation == "tlsph" else 1e-5 + np.linalg.norm(JUMP) ** 2
    assert np.abs(f[~lower] - clay_map).max() < bound
    assert np.abs(f[lower] - lower_map).max() < bound


def test_interface_distances_agree_with_an_all_pairs_search():
    """Each particle's distance to the nearest cube of another phase (warpsph.core.bodies), three
    phases in a random voxel set, against every pair in float64: the binned search must miss
    no partner within the reach and take no partner of its own phase."""
    from warpsph.core.bodies import interface_distances

    rng = np.random.default_rng(7)
    voxels = np.argwhere(rng.random((9, 8, 7)) < 0.7)
    positions = (voxels + 0.5) * DX
    phase = rng.integers(-1, 2, len(voxels))
    reach = 2.5 * DX
    found = interface_distances(phase, positions, DX, reach).astype(np.float64)
    gap = np.maximum(np.abs(positions[:, None, :] - positions[None, :, :]) - 0.5 * DX, 0.0)
    distance = np.sqrt((gap**2).sum(axis=-1))
    distance[phase[:, None] == phase[None, :]] = np.inf
    expected = np.minimum(distance.min(axis=1), reach)
    assert np.abs(found - expected).max() < 1e-6 * DX  # float32 storage of lengths of a few DX


def laminate_accelerations(lower: Material, formulation: str, device: str):
    """The accelerations [m/s^2] of a laminate in equilibrium, its interior particles' reference
    heights [m] and the scale |sigma| / (rho dx): the lower side (at rest where rigid) stretched
    along the axes by LOWER_GRADIENT's diagonal (not at all where rigid), the clay by that plus
    the jump a (x) e_z whose traction sigma e_z matches the lower side's (a along e_z: the two
    sides do not turn against each other, whose tractions would then differ at first order)."""
    shape = (10, 10, 12)
    problem = layered_problem(formulation, lower, shape, shape[2] // 2, "displacements")
    below = problem.positions[:, 2] < 0.0
    model = Model.from_problem(problem, device)

    def stress(material, strain):
        return material.lame_lambda * np.trace(strain) * np.eye(3) + 2.0 * material.shear_modulus * strain

    # strains of 1e-4: the stretch strain and the corotational law are linear to 1e-4 there, and
    # the continuity of traction below is that of the linear law
    lower_strain = np.zeros((3, 3)) if lower.rigid else 0.1 * np.diag(np.diag(LOWER_GRADIENT))
    if lower.rigid:
        jump = 0.1 * JUMP
    else:  # sigma_clay(eps_lower + sym(a (x) e_z)) e_z = sigma_lower(eps_lower) e_z, linear in a
        columns = [stress(CLAY, 0.5 * (np.outer(e, [0.0, 0.0, 1.0]) + np.outer([0.0, 0.0, 1.0], e)))[:, 2]
                   for e in np.eye(3)]
        jump = np.linalg.solve(np.array(columns).T, (stress(lower, lower_strain) - stress(CLAY, lower_strain))[:, 2])
    reference = problem.positions.astype(np.float32).astype(np.float64)
    lower_map = np.eye(3) + lower_strain
    clay_map = lower_map + np.outer(jump, [0.0, 0.0, 1.0])
    solver, state = evaluated(model, reference, below, lower_map, clay_map)
    solver.step(state, model.state(), 1e-15)
    acceleration = solver.fields.acceleration.numpy().astype(np.float64)
    centre = 0.5 * shape[0] * DX
    # a support (1.9 DX) and more from every free face
    interior = (np.abs(reference[:, :2] - centre).max(axis=1) < 2.1 * DX) & (np.abs(reference[:, 2]) < 4.0 * DX)
    if lower.rigid:
        interior &= ~below  # a rigid particle's acceleration is the body's reaction, not a balance
    largest = max(np.abs(stress(CLAY, 0.5 * (clay_map + clay_map.T) - np.eye(3))).max(),
                  0.0 if lower.rigid else np.abs(stress(lower, lower_strain)).max())
    scale = largest / (CLAY.density * DX)
    return acceleration[interior], reference[interior, 2], scale


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("formulation", ["ulsph", "tlsph"])
@pytest.mark.parametrize("lower", [QUARTZ, QUARTZ_ELASTIC], ids=["rigid", "elastic"])
def test_a_laminate_in_equilibrium_feels_no_force(device, formulation, lower):
    acceleration, height, scale = laminate_accelerations(lower, formulation, device)
    assert (np.abs(height) < DX).sum() > 0  # the layers beside the face are in the test
    # the law's second order in the strain of 1e-4 and float32 round-off of the pair sums;
    # updated-Lagrangian, the current lattice's kink at an elastic face changes the plain
    # correction matrices at first order in the strain's jump across it (|a| = 1.6e-3), as
    # anywhere the strain varies. The crossings' correction matrix in the momentum pass gives 0.17
    bound = 1e-2 if formulation == "ulsph" and not lower.rigid else 1e-3
    assert np.abs(acceleration).max() < bound * scale
