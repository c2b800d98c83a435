"""Model (what does not change during a run) and State (what does), as device arrays.

The :class:`Model` holds reference positions, masses, the material table and each particle's
``material_id``, the boundary conditions in per-particle form and the constant structs the
kernels take. A :class:`State` holds the evolving particle data and is double-buffered by the
solver (``step(state_in, state_out)`` then swap). :class:`Fields` holds the derived quantities of
the most recently evaluated state (strain, stress, correction, ...), written once per step.
"""

from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np
import warp as wp

from warpsph.core.bodies import RigidBodies
from warpsph.core.boundary import ConstraintArrays, compile_conditions
from warpsph.kernels.damage import MaterialParams
from warpsph.kernels.momentum import MomentumParams
from warpsph.kernels.spline import KernelParams
from warpsph.io.params import Material, Numerics, ParameterError

_DAMAGE_CODES = {"none": 0, "1": 1, "2": 2}
_MOMENTUM_CODES = {"difference": 0, "symmetric": 1, "variational": 2}
_NONLOCAL_CODES = {"strain": 0, "energy": 1, "none": 2}


def cell_order(positions: np.ndarray, cell_width: float) -> np.ndarray:
    """Permutation that puts particles in hash-grid cell order [indices]: by the cell of width
    cell_width [m] they fall in, x fastest (Warp's cell numbering), the given order kept within
    a cell.

    Why: a neighbour pass runs one thread per particle, and threads of one GPU warp whose
    particles share a cell walk the same 27 cells in the same order, so their neighbour reads are
    one broadcast instead of 32 scattered loads. Particles of a solid barely change cells
    relative to each other, so ordering the reference configuration once is enough.
    """
    cells = np.floor(np.asarray(positions, np.float64) / cell_width).astype(np.int64)
    cells -= cells.min(axis=0)
    return np.lexsort((np.arange(cells.shape[0]), cells[:, 0], cells[:, 1], cells[:, 2]))


def bytes_per_particle(support_over_dx: float) -> float:
    """Device memory one particle needs [bytes]: its state twice (double-buffered), its derived
    fields, the model's arrays and its row of the neighbour table (the neighbours of a lattice
    within the support and the table's skin, 4 bytes each, with room to spare)."""
    state = 2 * (3 * 12 + 2 * 4 + 8)
    fields = 6 * 36 + 2 * 12 + 8 * 4  # the mat33, vec3 and scalar fields (volumes and shares included)
    model = 3 * 12 + 6 * 4 + 8
    neighbours = 4 * 1.6 * (4.0 / 3.0) * math.pi * (support_over_dx * 1.25) ** 3
    return state + fields + model + neighbours + 64  # + the hash grid's cells and the bodies' lists


def available_memory(device) -> float | None:
    """Free memory of a device [bytes]: the card's, or the host's for the CPU; None if unknown."""
    import os

    device = wp.get_device(device)
    if device.is_cuda:
        return float(device.free_memory)
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return None


def check_fits(particles: int, support_over_dx: float, device, name: str = "particles") -> None:
    """ParameterError (named ``name``) if ``particles`` would not fit the device's free memory, said
    before anything is allocated."""
    needed = particles * bytes_per_particle(support_over_dx)
    available = available_memory(device)
    if available is not None and needed > available:
        raise ParameterError(name, f"{particles} particles", f"a specimen that fits the device: about "
                             f"{needed / 2**30:.3g} GiB "
                             f"needed, {available / 2**30:.3g} GiB free on {wp.get_device(device).alias} (crop an "
                             f"image, --coarsen it, or use a larger device)")


def kernel_params(support_radius: float) -> KernelParams:
    """Kernel constants for a support radius [m] (eq. 4: 16 / (pi h^3))."""
    kernel = KernelParams()
    kernel.support_radius = support_radius
    kernel.normalisation = 16.0 / (math.pi * support_radius**3)
    kernel.inverse_support_radius = 1.0 / support_radius
    kernel.derivative_normalisation = 16.0 / (math.pi * support_radius**4)
    return kernel


def material_params(material: Material) -> MaterialParams:
    """One row of the device material table. A rigid material's row has its density and zero
    moduli, wave speed (what marks it rigid to the pair rules) and damage law: its particles'
    stress is not a law's but their deformable neighbours' (kernels.bodies)."""
    params = MaterialParams()
    if material.rigid:
        params.youngs_modulus = params.lame_lambda = params.shear_modulus = params.wave_speed = 0.0
        params.reference_density = material.density
        params.damage_model = _DAMAGE_CODES["none"]
        params.initial_failure_strain, params.critical_failure_strain = 1.0, 2.0  # unused: no damage law
        return params
    params.youngs_modulus = material.youngs_modulus
    params.lame_lambda = material.lame_lambda
    params.shear_modulus = material.shear_modulus
    params.reference_density = material.density
    params.wave_speed = material.p_wave_speed
    params.damage_model = _DAMAGE_CODES[material.damage_model]
    params.initial_failure_strain = material.initial_failure_strain
    params.critical_failure_strain = material.critical_failure_strain
    return params


def momentum_params(numerics: Numerics, first_material: Material) -> MomentumParams:
    """The momentum pass's constants; a one-material table's c and E0 ride along as uniforms."""
    params = MomentumParams()
    params.form = _MOMENTUM_CODES[numerics.momentum_form]
    params.viscosity_alpha = numerics.viscosity_alpha
    params.hourglass_coefficient = numerics.hourglass
    params.wave_speed = first_material.p_wave_speed
    params.youngs_modulus = first_material.youngs_modulus
    params.hourglass_from_displacements = int(numerics.hourglass_separation == "displacements")
    return params


def nonlocal_code(numerics: Numerics) -> int:
    """The kernels' code of Numerics.nonlocal_average."""
    return _NONLOCAL_CODES[numerics.nonlocal_average]


@dataclass
class MirrorImages:
    """The MirrorImage ghosts on the device (warpsph.core.boundary.MirrorArrays; int32 arrays)."""

    ghost: wp.array
    foot: wp.array
    partner: wp.array
    axis: wp.array

    @classmethod
    def from_host(cls, arrays, device) -> "MirrorImages":
        return cls(*(wp.array(np.asarray(getattr(arrays, f), np.int32), dtype=wp.int32, device=device)
                     for f in ("ghost", "foot", "partner", "axis")))

    @property
    def count(self) -> int:
        return self.ghost.shape[0]


@dataclass
class Model:
    """Static description of a particle body on one device."""

    device: wp.context.Device
    spacing: float
    """Initial particle spacing dx [m]."""
    reference_positions: wp.array
    """X [m], vec3 per particle."""
    masses: wp.array
    """m = rho0 V0 [kg] per particle."""
    reference_densities: wp.array
    """rho0 of each particle's material [kg/m^3]."""
    material_id: wp.array
    """Row of ``materials`` of each particle (int32)."""
    materials: wp.array
    """The material table on the device (kernels.damage.MaterialParams per row)."""
    material_table: dict
    """The same table on the host: name -> warpsph.io.params.Material."""
    constraint: wp.array
    """Prescribed axes of each particle (bits of kernels.integration; 0: free)."""
    prescribed: wp.array
    """Velocity [m/s] or displacement [m] amplitude of each prescribed axis, vec3."""
    ramp_time: wp.array
    """Ramp time of each prescribed axis [s], vec3."""
    damage_allowed: wp.array
    """1 where damage may grow, 0 in a no-damage zone."""
    constraints: ConstraintArrays
    """The host copy of the four arrays above."""
    numerics: Numerics
    kernel: KernelParams
    momentum_constants: MomentumParams
    rest_volumes: np.ndarray
    """V0 [m^3] per particle, host float64."""
    groups: dict
    """Named particle groups, host index arrays."""
    p_wave_speed: float
    """The fastest P-wave speed of the materials present [m/s], which sets the time step."""
    bodies: RigidBodies = None
    """The rigid bodies (warpsph.core.bodies; none: count 0)."""
    rest_volume_array: wp.array = None
    """V0 [m^3] per particle on the device (float64), for the damage dissipation."""
    track_dissipation: bool = False
    """Accumulate each particle's damage dissipation every step (State.dissipation)."""
    damping: float = 0.0
    """Mass-proportional damping of dynamic relaxation [1/s] (kernels.integration); 0: none."""
    mirror: "MirrorImages" = None
    """The grips' mirror ghosts (kernels.mirror_grips; none: count 0)."""

    @property
    def particle_count(self) -> int:
        return self.reference_positions.shape[0]

    @property
    def mirrored(self) -> bool:
        """Whether the model has grip ghosts to mirror (kernels.mirror_grips)."""
        return self.mirror is not None and self.mirror.count > 0

    @property
    def material_interfaces(self) -> bool:
        """Whether the table holds more than one deformable material, whose particles the
        kinematics pass sees across their interfaces (kernels.interfaces)."""
        return sum(not m.rigid for m in self.material_table.values()) > 1

    @property
    def host_materials(self) -> list[Material]:
        return list(self.material_table.values())

    @classmethod
    def from_problem(cls, problem, device, block: "RankBlock | None" = None) -> "Model":
        """Put a :class:`warpsph.core.problem.Problem` on a device; ``block`` where the problem is one
        rank's block of a decomposed body (warpsph.parallel.distributed), whose whole was validated."""
        if block is None:
            problem.validate()
        device = wp.get_device(device)
        check_fits(problem.particle_count, problem.numerics.support_radius / problem.spacing, device)
        table = list(problem.materials.values())
        ids = np.asarray(problem.material_id, np.int32)
        rho0 = np.array([m.density for m in table], dtype=np.float64)[ids]
        masses = particle_masses(problem)
        bodies = RigidBodies(problem.resolved_body_id, masses, problem.positions, problem.spacing, device,
                             problem.resolved_interface_distance,
                             constants=None if block is None else block.body_constants,
                             contributing=None if block is None else block.own)
        constraints = compile_conditions(problem.conditions, problem.groups, np.asarray(problem.positions, np.float64),
                                         None if block is None else block.own)
        held_rigid = np.flatnonzero((constraints.constraint != 0) & (problem.resolved_body_id >= 0))
        if held_rigid.size:
            raise ParameterError("conditions", f"{held_rigid.size} particles of rigid bodies held",
                                 "kinematic conditions on deformable particles only (a body moves as its "
                                 "matrix pushes it)")

        def array(values, dtype, host=np.float32):
            return wp.array(np.asarray(values, host), dtype=dtype, device=device)

        return cls(
            device=device,
            spacing=problem.spacing,
            reference_positions=array(problem.positions, wp.vec3),
            masses=array(masses, wp.float32),
            reference_densities=array(rho0, wp.float32),
            material_id=array(ids, wp.int32, np.int32),
            materials=wp.array([material_params(m) for m in table], dtype=MaterialParams, device=device),
            material_table=dict(problem.materials),
            constraint=array(constraints.constraint, wp.int32, np.int32),
            prescribed=array(constraints.prescribed, wp.vec3),
            ramp_time=array(constraints.ramp_time, wp.vec3),
            damage_allowed=array(constraints.damage_allowed, wp.int32, np.int32),
            constraints=constraints,
            numerics=problem.numerics,
            kernel=kernel_params(problem.numerics.support_radius),
            momentum_constants=momentum_params(problem.numerics, table[0]),
            rest_volumes=np.asarray(problem.volumes, dtype=np.float64),
            groups={name: np.asarray(members, np.int64) for name, members in problem.groups.items()},
            p_wave_speed=problem.p_wave_speed if block is None else block.p_wave_speed,
            bodies=bodies,
            rest_volume_array=wp.array(np.asarray(problem.volumes, np.float64), dtype=wp.float64, device=device),
            track_dissipation=problem.track_dissipation,
            damping=problem.damping,
            mirror=MirrorImages.from_host(constraints.mirror, device),
        )

    def state(self) -> "State":
        """A state at rest in the reference configuration."""
        n, device = self.particle_count, self.device
        state = State(
            positions=wp.clone(self.reference_positions),
            displacements=wp.zeros(n, dtype=wp.vec3, device=device),
            velocities=wp.zeros(n, dtype=wp.vec3, device=device),
            densities=wp.clone(self.reference_densities),
            damage=wp.zeros(n, dtype=wp.float32, device=device),
            dissipation=wp.zeros(n, dtype=wp.float64, device=device),
            **self.bodies.motion_arrays(),
        )
        return state


def particle_masses(problem) -> np.ndarray:
    """m = rho0 V0 of each particle [kg], float64."""
    densities = np.array([m.density for m in problem.materials.values()], dtype=np.float64)
    return densities[np.asarray(problem.material_id)] * np.asarray(problem.volumes, dtype=np.float64)


@dataclass(frozen=True)
class RankBlock:
    """What one rank's block of a decomposed body takes from the whole (warpsph.parallel.distributed):
    a block may hold pieces of bodies, or rigid particles only, so the rules a whole body obeys
    are checked on the whole, and its bodies' constants are the whole's."""

    p_wave_speed: float
    """The whole body's fastest P-wave speed [m/s]."""
    body_constants: dict
    """warpsph.core.bodies.body_constants of the whole body."""
    own: np.ndarray
    """Per particle of the block: true for the rank's own, false for a ghost (bool)."""


@dataclass
class State:
    """Evolving particle data."""

    positions: wp.array
    """x [m], vec3."""
    displacements: wp.array
    """u = x - X [m], vec3, integrated on its own for float32 accuracy."""
    velocities: wp.array
    """v [m/s], vec3."""
    densities: wp.array
    """rho = rho0 / det F [kg/m^3]."""
    damage: wp.array
    """D [-], in [0, 1], never decreasing."""
    dissipation: wp.array
    """Damage dissipation of each particle so far, the integral of V0 Y dD [J] (float64; zero
    unless the model tracks it)."""
    body_translation: wp.array
    """d_b = x_b - X_b of each rigid body [m], vec3 (kernels.bodies)."""
    body_velocity: wp.array
    """V_b [m/s], vec3."""
    body_rotation: wp.array
    """R_b as a unit quaternion, quat."""
    body_angular_velocity: wp.array
    """w_b [rad/s], vec3."""
    time: float = 0.0
    """t [s]."""


class Fields:
    """Derived per-particle quantities of the last evaluated state (one set, not double-buffered)."""

    def __init__(self, n: int, device):
        def zeros(dtype):
            return wp.zeros(n, dtype=dtype, device=device)

        self.shepard_sum = zeros(wp.float32)
        """S_i = sum_j V_j W_ij [-]."""
        self.volumes = zeros(wp.float32)
        """V_i = m_i / rho_i of the densities the neighbour passes take [m^3] (kinematics.compute_volumes)."""
        self.neighbour_share = zeros(wp.float32)
        """N_i = S_i - V_i W(0), the neighbours' share of the Shepard sum [-], for the hourglass weight."""
        self.correction = zeros(wp.mat33)
        """L_i, the gradient correction matrix [-]."""
        self.neighbour_count = zeros(wp.int32)
        """Neighbours inside the support, self excluded."""
        self.deformation_gradient = zeros(wp.mat33)
        """F [-]."""
        self.strain = zeros(wp.mat33)
        """The stretch strain V - I of F = V R [-] (docs/theory.md, 'The objective strain')."""
        self.equivalent_strain = zeros(wp.float32)
        """Tensile equivalent strain [-]."""
        self.nonlocal_strain = zeros(wp.float32)
        """Shepard-averaged equivalent strain that drives damage [-]."""
        self.stress_pk1 = zeros(wp.mat33)
        """First Piola-Kirchhoff stress P [Pa] (the paper's plotted stress)."""
        self.stress_cauchy = zeros(wp.mat33)
        """Cauchy stress sigma [Pa], used in the momentum balance."""
        self.remaining_stiffness = zeros(wp.float32)
        """E(D)/E0 of eq. (9) [-], which scales the momentum pass's viscous and hourglass pair terms."""
        self.stress_correction = zeros(wp.mat33)
        """sigma L [Pa], the per-particle factor of the variational momentum form."""
        self.local_stress_pk1 = None
        """P before the kernel average of eq. (8b) [Pa]; allocated by a solver that smooths the stress."""
        self.local_stress_cauchy = None
        """sigma before the kernel average of eq. (8b) [Pa]; likewise."""
        self.interface_correction = None
        """L~_i, the correction matrix of the moment with the pairs seen at interface crossings [-],
        which the displacement gradient takes (kernels.kinematics.finish_deformation; ``correction``
        is then the plain L_i); allocated by the solver of a model with bodies or materials that meet."""
        self.one_sided_gradient = None
        """Each particle's displacement gradient from its own material's side of an interface [-]
        (kernels.interfaces); allocated by the solver of a model whose materials meet."""
        self.xsph_velocity = zeros(wp.vec3)
        """XSPH velocity correction [m/s]."""
        self.acceleration = zeros(wp.vec3)
        """dv/dt [m/s^2]."""
