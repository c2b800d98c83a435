"""A problem: what a scenario builds and the generic run driver runs.

Host arrays only (no device): particles with their rest volumes and material ids, the material
table, named groups, boundary conditions on those groups, the numerics and the run's length.
:meth:`warpsph.core.model.Model.from_problem` puts it on a device.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from warpsph.core.bodies import interface_distances, interface_phases
from warpsph.io.params import Material, Numerics, ParameterError, plan_steps


@dataclass
class Problem:
    """A body of particles, its materials, groups, boundary conditions and run length."""

    positions: np.ndarray
    """Reference positions X [m], (n, 3), in the order the particles are numbered on the device."""
    volumes: np.ndarray
    """Rest volume of each particle [m^3], (n,)."""
    material_id: np.ndarray
    """Index of each particle's row of ``materials``, (n,)."""
    materials: dict[str, Material]
    """The material table, by name, in material_id order."""
    spacing: float
    """Particle spacing dx [m]: the time step's length scale."""
    numerics: Numerics
    end_time: float
    """Simulated time [s]."""
    frames: int
    """Output frames after t = 0 [-]."""
    groups: dict[str, np.ndarray] = field(default_factory=dict)
    """Named particle groups (index arrays), the targets of conditions and recorders."""
    conditions: list = field(default_factory=list)
    """Boundary conditions on groups (warpsph.core.boundary); a particle in none is free."""
    speed_limit: float | None = None
    """Particle speed [m/s] above which the run counts as flying apart; None: half the slowest
    material's bar wave speed."""
    damping: float = 0.0
    """Mass-proportional damping of dynamic relaxation [1/s]; 0: none (the dynamics as they are)."""
    relaxation: object = None
    """A warpsph.core.relaxation.RelaxationRule: stop once the body is at rest under its load; None: run
    to end_time."""
    context: object = None
    """What the scenario keeps for its own recorders (the bar's lattice stations, say)."""
    body_id: np.ndarray | None = None
    """Rigid body of each particle (n,): 0, 1, ... for a particle of a rigid material, -1 for a
    deformable one; None: no rigid material (warpsph.core.bodies)."""
    interface_distance: np.ndarray | None = None
    """Each particle's distance to the nearest interface between phases [m] (n,), the whole body's
    where this problem is a rank's block of it; None: found from body_id and material_id
    (warpsph.core.bodies.interface_distances)."""
    track_dissipation: bool = False
    """Accumulate the damage dissipation (the integral of Y dD) of each particle every step."""

    MAX_STEPS = 1_000_000

    @property
    def particle_count(self) -> int:
        return int(self.positions.shape[0])

    @property
    def p_wave_speed(self) -> float:
        """The fastest P-wave speed of the deformable materials present [m/s]: it sets the time
        step (a rigid body carries no wave)."""
        return max(m.p_wave_speed for m in self.present_materials if not m.rigid)

    @property
    def present_materials(self) -> list[Material]:
        """The materials some particle is made of, in table order."""
        table = list(self.materials.values())
        return [table[k] for k in np.unique(self.material_id)]

    @property
    def time_step_cfl(self) -> float:
        """Largest time step allowed, courant * dx / c_p [s]."""
        return self.numerics.courant * self.spacing / self.p_wave_speed

    @property
    def steps(self) -> int:
        return plan_steps(self.end_time, self.time_step_cfl)[0]

    @property
    def resolved_speed_limit(self) -> float:
        if self.speed_limit is not None:
            return self.speed_limit
        return 0.5 * min(m.wave_speed for m in self.present_materials if not m.rigid)

    @property
    def resolved_body_id(self) -> np.ndarray:
        """body_id, or -1 everywhere when there is none."""
        if self.body_id is None:
            return np.full(self.particle_count, -1, np.int32)
        return np.asarray(self.body_id, np.int32)

    @property
    def resolved_interface_distance(self) -> np.ndarray:
        """interface_distance, or the distances of warpsph.core.bodies.interface_distances."""
        if self.interface_distance is not None:
            return np.asarray(self.interface_distance, np.float32)
        phases = interface_phases(self.resolved_body_id, self.material_id)
        return interface_distances(phases, self.positions, self.spacing, self.numerics.support_radius)

    def _validate_bodies(self) -> None:
        table = list(self.materials.values())
        rigid = np.array([m.rigid for m in table])[np.asarray(self.material_id)]
        body = self.resolved_body_id
        if body.shape != rigid.shape or (body[~rigid] != -1).any() or (body[rigid] < 0).any():
            raise ParameterError("body_id", body.shape, "a body (>= 0) for every particle of a rigid material and -1 "
                                 "for every other")
        if rigid.any():
            ids = np.unique(body[rigid])
            if ids[0] != 0 or ids[-1] != ids.size - 1:
                raise ParameterError("body_id", (int(ids[0]), int(ids[-1])), "bodies numbered 0, 1, ... without gaps")
            kinds = np.unique(np.stack([body[rigid], np.asarray(self.material_id)[rigid]]), axis=1)
            if kinds.shape[1] != ids.size:
                raise ParameterError("body_id", int(kinds.shape[1]), f"one material per body ({ids.size} bodies)")
            if self.numerics.smooth_stress:
                raise ParameterError("smooth_stress", True, "off with rigid bodies (the average would give their "
                                     "particles a stress)")

    def validate(self) -> None:
        """Consistency of the arrays (a scenario's own parameters are validated before it builds)."""
        n = self.particle_count
        if n < 1 or self.positions.shape != (n, 3) or not np.isfinite(self.positions).all():
            raise ParameterError("positions", self.positions.shape, "a finite (n, 3) array with n >= 1")
        if self.volumes.shape != (n,) or not (np.asarray(self.volumes) > 0).all():
            raise ParameterError("volumes", self.volumes.shape, f"({n},) positive rest volumes")
        ids = np.asarray(self.material_id)
        if ids.shape != (n,) or ids.min() < 0 or ids.max() >= len(self.materials):
            raise ParameterError("material_id", (int(ids.min()), int(ids.max())),
                                 f"({n},) indices into the {len(self.materials)} materials")
        for material in self.materials.values():
            material.validate()
        if all(m.rigid for m in self.present_materials):
            raise ParameterError("materials", [m.kind for m in self.present_materials],
                                 "at least one deformable material among those present (a body of rigid "
                                 "particles only has no strain to compute)")
        self.numerics.validate()
        self._validate_bodies()
        for name, members in self.groups.items():
            members = np.asarray(members)
            if members.size and (members.min() < 0 or members.max() >= n):
                raise ParameterError(f"group {name}", (int(members.min()), int(members.max())),
                                     f"indices in [0, {n})")
        if not (math.isfinite(self.damping) and self.damping >= 0.0):
            raise ParameterError("damping", self.damping, "a finite number >= 0")
        if not (math.isfinite(self.end_time) and self.end_time > 0):
            raise ParameterError("end_time", self.end_time, "a finite number > 0")
        if self.end_time > self.MAX_STEPS * self.time_step_cfl:
            raise ParameterError("end_time", self.end_time,
                                 f"in (0, {self.MAX_STEPS * self.time_step_cfl:.4g}] s (at most {self.MAX_STEPS} "
                                 f"time steps of {self.time_step_cfl:.4g} s)")
        if not isinstance(self.frames, int) or not 1 <= self.frames <= self.steps:
            raise ParameterError("frames", self.frames, f"an integer in [1, {self.steps}] (the run has "
                                 f"{self.steps} steps)")
