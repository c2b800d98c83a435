"""Model (what does not change during a run) and State (what does), as device arrays.

The :class:`Model` holds reference positions, masses, boundary flags and the constant structs the
kernels take. A :class:`State` holds the evolving particle data and is double-buffered by the
solver (``step(state_in, state_out)`` then swap). :class:`Fields` holds the derived quantities of
the most recently evaluated state (strain, stress, correction, ...), written once per step.
"""

from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np
import warp as wp

from warpsph.kernels.damage import DamageParams, MaterialParams
from warpsph.kernels.momentum import MomentumParams
from warpsph.kernels.spline import KernelParams
from warpsph.params import Material, Numerics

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


def kernel_params(support_radius: float) -> KernelParams:
    """Kernel constants for a support radius [m] (eq. 4: 16 / (pi h^3))."""
    kernel = KernelParams()
    kernel.support_radius = support_radius
    kernel.normalisation = 16.0 / (math.pi * support_radius**3)
    return kernel


def material_params(material: Material) -> MaterialParams:
    params = MaterialParams()
    params.youngs_modulus = material.youngs_modulus
    params.lame_lambda = material.lame_lambda
    params.shear_modulus = material.shear_modulus
    params.reference_density = material.density
    params.wave_speed = material.p_wave_speed
    return params


def damage_params(material: Material, damage_model: str, nonlocal_average: str = "strain") -> DamageParams:
    params = DamageParams()
    params.model = _DAMAGE_CODES[damage_model]
    params.nonlocal_average = _NONLOCAL_CODES[nonlocal_average]
    params.initial_failure_strain = material.initial_failure_strain
    params.critical_failure_strain = material.critical_failure_strain
    return params


def momentum_params(material: Material, numerics: Numerics) -> MomentumParams:
    params = MomentumParams()
    params.form = _MOMENTUM_CODES[numerics.momentum_form]
    params.viscosity_alpha = numerics.viscosity_alpha
    params.wave_speed = material.p_wave_speed
    params.hourglass_coefficient = numerics.hourglass
    params.youngs_modulus = material.youngs_modulus
    return params


@dataclass
class Model:
    """Static description of a particle body on one device."""

    device: wp.context.Device
    spacing: float
    """Initial particle spacing dx [m]."""
    reference_positions: wp.array
    """X [m], vec3 per particle."""
    masses: wp.array
    """m [kg] per particle."""
    is_driven: wp.array
    """1 where the particle's velocity is prescribed, else 0."""
    driven_velocity: wp.array
    """Prescribed velocity of driven particles [m/s], vec3."""
    damage_allowed: wp.array
    """1 where damage may grow, 0 in the grip zone near driven layers."""
    material: Material
    numerics: Numerics
    kernel: KernelParams
    material_constants: MaterialParams
    damage_constants: DamageParams
    momentum_constants: MomentumParams

    @property
    def particle_count(self) -> int:
        return self.reference_positions.shape[0]

    @classmethod
    def from_particles(cls, positions: np.ndarray, volumes: np.ndarray, is_driven: np.ndarray,
                       driven_velocity: np.ndarray, damage_allowed: np.ndarray, spacing: float,
                       material: Material, numerics: Numerics, device) -> "Model":
        """Build a model from host arrays: positions [m] (n, 3), rest volumes [m^3] (n,)."""
        device = wp.get_device(device)
        masses = material.density * np.asarray(volumes, dtype=np.float64)
        return cls(
            device=device,
            spacing=spacing,
            reference_positions=wp.array(np.asarray(positions, np.float32), dtype=wp.vec3, device=device),
            masses=wp.array(masses.astype(np.float32), dtype=wp.float32, device=device),
            is_driven=wp.array(np.asarray(is_driven, np.int32), dtype=wp.int32, device=device),
            driven_velocity=wp.array(np.asarray(driven_velocity, np.float32), dtype=wp.vec3, device=device),
            damage_allowed=wp.array(np.asarray(damage_allowed, np.int32), dtype=wp.int32, device=device),
            material=material,
            numerics=numerics,
            kernel=kernel_params(numerics.support_radius),
            material_constants=material_params(material),
            damage_constants=damage_params(material, numerics.damage_model, numerics.nonlocal_average),
            momentum_constants=momentum_params(material, numerics),
        )

    def state(self) -> "State":
        """A state at rest in the reference configuration."""
        n, device = self.particle_count, self.device
        state = State(
            positions=wp.clone(self.reference_positions),
            displacements=wp.zeros(n, dtype=wp.vec3, device=device),
            velocities=wp.zeros(n, dtype=wp.vec3, device=device),
            densities=wp.full(n, self.material.density, dtype=wp.float32, device=device),
            damage=wp.zeros(n, dtype=wp.float32, device=device),
        )
        return state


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
    time: float = 0.0
    """t [s]."""


class Fields:
    """Derived per-particle quantities of the last evaluated state (one set, not double-buffered)."""

    def __init__(self, n: int, device):
        def zeros(dtype):
            return wp.zeros(n, dtype=dtype, device=device)

        self.shepard_sum = zeros(wp.float32)
        """S_i = sum_j V_j W_ij [-]."""
        self.correction = zeros(wp.mat33)
        """L_i, the gradient correction matrix [-]."""
        self.neighbour_count = zeros(wp.int32)
        """Neighbours inside the support, self excluded."""
        self.deformation_gradient = zeros(wp.mat33)
        """F [-]."""
        self.strain = zeros(wp.mat33)
        """sym(F) - I [-]."""
        self.equivalent_strain = zeros(wp.float32)
        """Tensile equivalent strain [-]."""
        self.nonlocal_strain = zeros(wp.float32)
        """Shepard-averaged equivalent strain that drives damage [-]."""
        self.stress_pk1 = zeros(wp.mat33)
        """First Piola-Kirchhoff stress P [Pa] (the paper's plotted stress)."""
        self.stress_cauchy = zeros(wp.mat33)
        """Cauchy stress sigma [Pa], used in the momentum balance."""
        self.stress_correction = zeros(wp.mat33)
        """sigma L [Pa], the per-particle factor of the variational momentum form."""
        self.local_stress_pk1 = None
        """P before the kernel average of eq. (8b) [Pa]; allocated by a solver that smooths the stress."""
        self.local_stress_cauchy = None
        """sigma before the kernel average of eq. (8b) [Pa]; likewise."""
        self.xsph_velocity = zeros(wp.vec3)
        """XSPH velocity correction [m/s]."""
        self.acceleration = zeros(wp.vec3)
        """dv/dt [m/s^2]."""
