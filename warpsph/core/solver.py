"""The explicit SPH solver: one time step as a fixed sequence of kernel launches.

Two formulations share every kernel (``Numerics.formulation``): updated-Lagrangian, the paper's,
with neighbours and gradients in the current configuration (the table refilled as particles move), and
total-Lagrangian, the reference study's, with neighbours, volumes and gradients in the
reference configuration (the grid built once; F = I + du/dX; the variational momentum form
with the first Piola-Kirchhoff stress).

Order within ``step(state_in, state_out, dt)`` (the fields of ``state_in`` are already evaluated):

1. momentum: accelerations from the stress of state_in (kernels.momentum)
2. integration: the rigid bodies' force, torque and motion (kernels.bodies), then v, x, u of
   state_out, the prescribed axes of the boundary conditions at the new time and the rigid
   particles on their bodies (kernels.integration); a specimen's grip ghosts follow their mirror
   partners (kernels.mirror_grips), as their fields do after steps 4 and 5
3. neighbours: the neighbour table refilled, and the hash grid rebuilt on the new positions
   for it, if some particle has moved more than half its skin (kernels.neighbours)
4. one neighbour loop: Shepard sum, correction matrix (kernels.correction), deformation
   gradient, strain, density, XSPH velocity (kernels.kinematics); then the volumes m / rho of the
   new densities, which the damage pass and the next step's momentum and kinematics take
5. non-local damage and stress (kernels.damage); with ``Numerics.smooth_stress``, a second pass
   replaces the stress by its kernel average (eq. 8b)

so every state handed back carries fields consistent with its positions; then, if the model
tracks it, each particle's damage dissipation (kernels.damage).
"""

from __future__ import annotations

from contextlib import nullcontext

import numpy as np
import warp as wp

import warpsph.kernels.bodies as bodies
import warpsph.kernels.damage as damage
import warpsph.kernels.diagnostics as diagnostics
import warpsph.kernels.fpenv as fpenv
import warpsph.kernels.integration as integration
import warpsph.kernels.interfaces as interfaces
import warpsph.kernels.kinematics as kinematics
import warpsph.kernels.mirror_grips as mirror_grips
import warpsph.kernels.momentum as momentum
import warpsph.kernels.neighbours as neighbours_kernels
from warpsph.core.model import Fields, Model, State, nonlocal_code
from warpsph.core.neighbours import TABLE_SKIN, NeighbourSearch

KERNEL_MODULES = (neighbours_kernels, kinematics, damage, momentum, bodies, integration, mirror_grips, diagnostics,
                  fpenv)


class InstabilityError(RuntimeError):
    """The state went non-finite or particles flew apart; carries where and when."""

    def __init__(self, step: int, time: float, particle: int, quantity: str):
        self.step, self.time, self.particle, self.quantity = step, time, particle, quantity
        super().__init__(f"run went unstable at step {step} (t = {time:.6g} s): particle {particle} has {quantity}")


def neighbour_pass_kernels(numerics, max_registers: int | None = None, with_interfaces: bool = False) -> dict:
    """The kernels of the three neighbour passes for these numerics (``with_interfaces``: for a
    model with rigid bodies or materials that meet, whose kinematics pass forms the interface
    terms); with max_registers, copies
    compiled with that CUDA register cap (``warpsph bench --max-registers``: fewer registers per
    thread let more threads share an SM, at the price of spilling to local memory)."""
    # updated-Lagrangian with the mismatch from positions: the step hands the momentum pass one
    # position array as both configurations, so the hourglass bond is the pair's own
    bond_from_pair = numerics.formulation == "ulsph" and numerics.hourglass_separation == "positions"
    kernels = {
        "kinematics": (kinematics.compute_deformation_with_interfaces if with_interfaces
                       else kinematics.compute_deformation),
        "kinematics_grid": (kinematics.compute_deformation_with_interfaces_from_grid if with_interfaces
                            else kinematics.compute_deformation_from_grid),
        "damage": damage.update_damage_and_stress,
        "damage_grid": damage.update_damage_and_stress_from_grid,
    }
    # the variational form's second kernel serves the particles the table does not list
    for name, kernel in zip(("momentum", "momentum_grid"),
                            momentum.acceleration_kernels(numerics.momentum_form, bond_from_pair)):
        kernels[name] = kernel
    if max_registers is not None:
        kernels = {name: wp.kernel(k.func, module="unique", enable_backward=False, cuda_max_registers=max_registers)
                   for name, k in kernels.items()}
    return kernels


FAST_MATH_MODULES = {"kinematics": kinematics, "damage": damage, "momentum": momentum}
"""The neighbour passes' modules whose CUDA build may take fast math (``warpsph bench --fast-math``)."""


def set_fast_math(names) -> None:
    """CUDA fast math (approximate division and square root, flushed subnormals) for the named
    modules of FAST_MATH_MODULES and IEEE maths for the others, for this process: what
    ``warpsph bench --fast-math`` compares against the kernels' own settings. The CPU build
    ignores it."""
    unknown = set(names) - set(FAST_MATH_MODULES)
    if unknown:
        raise ValueError(f"fast math for unknown modules {sorted(unknown)}: allowed {sorted(FAST_MATH_MODULES)}")
    for name, module in FAST_MATH_MODULES.items():
        wp.set_module_options({"fast_math": name in names}, module=module)


def fast_math_modules() -> list[str]:
    """The modules of FAST_MATH_MODULES now built with CUDA fast math."""
    return [name for name, module in FAST_MATH_MODULES.items() if wp.get_module_options(module).get("fast_math")]


def load_kernels(device) -> None:
    """Compile (or load from Warp's cache) every kernel module used by a step."""
    for module in KERNEL_MODULES:
        wp.load_module(module, device=device)


class Solver:
    """Runs the pipeline of docs/theory.md, 'One time step' on a :class:`Model`."""

    def __init__(self, model: Model, max_registers: int | None = None, flush_subnormals: bool = True,
                 block_dim: int | None = None, neighbour_table: bool = True, table_skin: float = TABLE_SKIN):
        """max_registers: CUDA register cap of the neighbour passes (None: the compiler's choice).
        flush_subnormals: on a CPU, flush subnormal floats to zero in this thread (kernels/fpenv.py).
        block_dim: CUDA threads per block of the neighbour passes (None: Warp's 256); a small bar
        fills more SMs with smaller blocks (24k particles are 95 blocks of 256 on a 132-SM card).
        neighbour_table: list each particle's neighbours (kernels/neighbours.py) instead of
        walking the hash grid in each of the three passes. table_skin: the table's skin as a
        fraction of the support radius (updated-Lagrangian; 0: refilled whenever a particle moved).
        The defaults are what the solver runs with; the others exist for ``warpsph bench``."""
        self.model = model
        self.block_dim = block_dim
        self.kernels = neighbour_pass_kernels(model.numerics, max_registers,
                                              model.bodies.count > 0 or model.material_interfaces)
        if model.device.is_cpu and flush_subnormals:
            # subnormal floats ahead of the wave fronts made the CPU step 1.4-1.7x slower (kernels/fpenv.py)
            wp.launch(fpenv.flush_subnormals_to_zero, dim=1, device=model.device)
        self.device = model.device
        self.smooth_stress = model.numerics.smooth_stress
        self.fields = self._with_options(Fields(model.particle_count, model.device))
        self.total_lagrangian = model.numerics.formulation == "tlsph"
        self._reference_normalised = False
        # total-Lagrangian: neighbours, volumes and gradients of the reference configuration, found once
        support = model.numerics.support_radius
        self.search = NeighbourSearch(model.reference_positions, support, neighbour_table,
                                      skin=0.0 if self.total_lagrangian else table_skin * support)
        self.reference_densities = model.reference_densities
        self.nonlocal_average = nonlocal_code(model.numerics)
        self.hourglass_from_displacements = model.numerics.hourglass_separation == "displacements"
        self.phase = lambda name: nullcontext()
        """Context manager factory wrapped around each phase's launches (see warpsph.studies.bench)."""
        self.halo = None
        """A decomposed run's ghost exchange (warpsph.parallel.halo.HaloExchange): ``exchange(round, state,
        fields)`` after the integration, the kinematics and the damage passes; None: one domain."""
        self._guard_status = wp.zeros(1, dtype=wp.int32, device=model.device)
        self._guard_offender = wp.zeros(1, dtype=wp.int32, device=model.device)
        self._every_particle = wp.zeros(0, dtype=wp.int32, device=model.device)  # an empty list: all of them

    def rebind(self, model: Model, fields: Fields, search: NeighbourSearch) -> None:
        """Run on another model of the same numerics from now on (a decomposed run's new cut,
        warpsph.parallel.distributed): its fields and neighbour search replace this solver's."""
        self.model = model
        self.fields, self.search = self._with_options(fields), search
        self.reference_densities = model.reference_densities

    def _with_options(self, fields: Fields) -> Fields:
        """fields with the arrays only some numerics and models use (eq. 8b: each particle's own
        stresses; materials that meet: the one-sided gradients; bodies or materials that meet: the
        kinematics' own correction matrices; one row where a model needs none)."""
        n, device = fields.volumes.shape[0], fields.volumes.device
        if self.smooth_stress and fields.local_stress_pk1 is None:
            fields.local_stress_pk1 = wp.zeros(n, dtype=wp.mat33, device=device)
            fields.local_stress_cauchy = wp.zeros(n, dtype=wp.mat33, device=device)
        model = self.model
        for name, needed in (("one_sided_gradient", model.material_interfaces),
                             ("interface_correction", model.material_interfaces or model.bodies.count > 0)):
            rows = n if needed else 1
            if getattr(fields, name) is None or getattr(fields, name).shape[0] != rows:
                setattr(fields, name, wp.zeros(rows, dtype=wp.mat33, device=device))
        return fields

    # ---- the passes ---------------------------------------------------------------------
    def _serves(self, name: str) -> bool:
        """Whether a pass's kernel has particles to serve: a grid kernel (name ``*_grid``) only
        where some row may overflow the table (NeighbourSearch.overflowing)."""
        return not name.endswith("_grid") or self.search.overflowing

    def _compute_volumes(self, densities: wp.array) -> None:
        """fields.volumes = m / densities and fields.neighbour_share from the last Shepard sums."""
        model = self.model
        wp.launch(kinematics.compute_volumes, dim=model.particle_count, device=self.device,
                  inputs=[model.masses, densities, self.fields.shepard_sum, model.kernel],
                  outputs=[self.fields.volumes, self.fields.neighbour_share])

    def evaluate(self, state: State, previous_densities: wp.array, previous_damage: wp.array,
                 volumes_current: bool = False) -> None:
        """Neighbours and every derived field of ``state``; writes state.densities and state.damage.

        Volumes V_j = m_j / rho_j come from the previous densities (one step behind, as the
        new ones are what this pass computes); with ``volumes_current`` fields.volumes already
        holds them (the last evaluation computed them from its new densities, which are this
        one's previous); then fields.volumes takes the new densities' volumes, for the damage
        pass and the next step. Damage grows from ``previous_damage``.
        """
        model, fields, n, dev = self.model, self.fields, self.model.particle_count, self.device
        tl = self.total_lagrangian
        where = model.reference_positions if tl else state.positions
        volumes_from = self.reference_densities if tl else previous_densities
        if not tl:
            with self.phase("neighbours"):
                self.search.build(state.positions)
        with self.phase("kinematics"):
            if not volumes_current:
                self._compute_volumes(volumes_from)
            if model.material_interfaces:
                wp.launch(interfaces.compute_one_sided_gradients, dim=n, device=dev, block_dim=self.block_dim,
                          inputs=[self.search.neighbours, where, state.displacements, state.velocities, model.masses,
                                  volumes_from, fields.volumes, model.bodies.body_id, model.material_id,
                                  model.bodies.interface_distance, state.body_rotation, model.kernel, int(tl)],
                          outputs=[fields.one_sided_gradient])
                if self.halo is not None:  # what the kinematics pass reads of the ghosts across an interface
                    self.halo.exchange("interfaces", state, fields)
            for name in filter(self._serves, ("kinematics", "kinematics_grid")):  # the table's, then the rest
                wp.launch(self.kernels[name], dim=n, device=dev, block_dim=self.block_dim,
                          inputs=[self.search.neighbours, where, state.displacements, state.velocities, model.masses,
                                  volumes_from, fields.volumes, model.reference_densities, model.bodies.body_id,
                                  model.material_id, model.bodies.interface_distance, state.body_rotation,
                                  fields.one_sided_gradient, model.kernel,
                                  model.numerics.xsph, int(tl), int(tl and self._reference_normalised)],
                          outputs=[fields.shepard_sum, fields.correction, fields.interface_correction,
                                   fields.neighbour_count, fields.deformation_gradient, fields.strain, fields.equivalent_strain,
                                   state.densities, fields.xsph_velocity])
            if model.mirrored:  # the grips' ghosts: their partners' reflected
                self._mirror(mirror_grips.mirror_kinematics, state.densities, fields.shepard_sum,
                             fields.equivalent_strain, fields.correction, fields.deformation_gradient, fields.strain)
            if self.halo is not None:  # the ghosts' densities and Shepard sums, for their volumes
                self.halo.exchange("kinematics", state, fields)
            # the volumes of the new densities: the damage pass's, and the next step's momentum and
            # kinematics passes' (whose starting densities these are)
            self._compute_volumes(self.reference_densities if tl else state.densities)
        # total-Lagrangian: the Shepard sums, corrections and neighbour counts just computed are
        # those of the reference configuration for the whole run; later evaluations reuse them
        self._reference_normalised = tl
        densities = self.reference_densities if tl else state.densities
        smooth = self.smooth_stress
        with self.phase("damage"):
            for name in filter(self._serves, ("damage", "damage_grid")):  # the table's, then the rest
                wp.launch(self.kernels[name], dim=n, device=dev, block_dim=self.block_dim,
                          inputs=[self.search.neighbours, where, fields.volumes,
                                  fields.shepard_sum, fields.equivalent_strain, fields.strain,
                                  fields.deformation_gradient, previous_damage, model.damage_allowed,
                                  model.material_id, fields.correction, model.kernel, model.materials,
                                  self.nonlocal_average, int(tl)],
                          outputs=[fields.nonlocal_strain, state.damage, fields.remaining_stiffness,
                                   fields.local_stress_pk1 if smooth else fields.stress_pk1,
                                   fields.local_stress_cauchy if smooth else fields.stress_cauchy,
                                   fields.stress_correction])
            if model.mirrored:  # before the rigid particles' and the smoothing's averages read them
                self._mirror(mirror_grips.mirror_stresses, fields.remaining_stiffness,
                             fields.local_stress_pk1 if smooth else fields.stress_pk1,
                             fields.local_stress_cauchy if smooth else fields.stress_cauchy, fields.stress_correction)
            if model.bodies.count:
                if self.halo is not None:  # the deformable ghosts' stresses, which the extrapolation averages
                    self.halo.exchange("stresses", state, fields)
                wp.launch(bodies.extrapolate_rigid_stress, dim=model.bodies.members.shape[0], device=dev,
                          inputs=[self.search.neighbours, where, state.displacements, model.masses, densities,
                                  state.damage, model.bodies.body_id, model.bodies.interface_distance,
                                  state.body_rotation, model.material_id, model.materials, model.bodies.members,
                                  fields.correction, model.kernel, int(tl)],
                          outputs=[fields.stress_pk1, fields.stress_cauchy, fields.stress_correction])
            if smooth:
                if self.halo is not None:  # the ghosts' own stresses, which eq. (8b) averages
                    self.halo.exchange("local_stresses", state, fields)
                wp.launch(damage.smooth_stress, dim=n, device=dev, block_dim=self.block_dim,
                          inputs=[self.search.neighbours, where, model.masses, densities, fields.shepard_sum,
                                  fields.local_stress_pk1, fields.local_stress_cauchy, fields.correction,
                                  model.kernel, int(tl)],
                          outputs=[fields.stress_pk1, fields.stress_cauchy, fields.stress_correction])
            if model.mirrored and (smooth or model.bodies.count):  # a rigid partner's stress, the smoothed ones
                self._mirror(mirror_grips.mirror_stresses, fields.remaining_stiffness, fields.stress_pk1,
                             fields.stress_cauchy, fields.stress_correction)
            if self.halo is not None:  # what the next momentum and damage passes read of the ghosts
                self.halo.exchange("damage", state, fields)

    def _mirror(self, kernel, *arrays) -> None:
        """One kernels.mirror_grips field kernel over the grips' ghosts."""
        mirror = self.model.mirror
        wp.launch(kernel, dim=mirror.count, device=self.device, inputs=[mirror.ghost, mirror.partner, mirror.axis],
                  outputs=list(arrays))

    def initialise(self, state: State) -> None:
        """Evaluate the fields of the initial state (densities and damage are their own previous)."""
        self.evaluate(state, wp.clone(state.densities), wp.clone(state.damage))

    def _launch_momentum(self, kernel, state_in: State, densities: wp.array) -> None:
        """One momentum kernel on state_in: fields.acceleration for the particles it serves."""
        model, fields, n, dev = self.model, self.fields, self.model.particle_count, self.device
        wp.launch(kernel, dim=n, device=dev, block_dim=self.block_dim,
                  inputs=[self.search.neighbours, model.reference_positions if self.total_lagrangian else state_in.positions,
                          state_in.displacements if self.hourglass_from_displacements else state_in.positions,
                          model.reference_positions, state_in.velocities, model.masses, densities,
                          fields.volumes, fields.neighbour_share, fields.correction,
                          fields.deformation_gradient,
                          fields.stress_cauchy, fields.stress_correction, fields.remaining_stiffness,
                          model.material_id, model.bodies.body_id,
                          model.kernel, model.materials, model.momentum_constants],
                  outputs=[fields.acceleration])

    def step(self, state_in: State, state_out: State, dt: float) -> None:
        """Advance state_in by dt [s] into state_out, and evaluate state_out's fields."""
        model, fields, n, dev = self.model, self.fields, self.model.particle_count, self.device
        densities = self.reference_densities if self.total_lagrangian else state_in.densities
        with self.phase("momentum"):
            for name in ("momentum", "momentum_grid"):
                if name in self.kernels and self._serves(name):
                    self._launch_momentum(self.kernels[name], state_in, densities)
        with self.phase("integration"):
            model.bodies.advance(model, state_in, state_out, fields.acceleration, dt)
            wp.launch(integration.integrate_particles, dim=n, device=dev,
                      inputs=[state_in.positions, state_in.displacements, state_in.velocities, fields.acceleration,
                              fields.xsph_velocity, model.reference_positions, model.constraint, model.prescribed,
                              model.ramp_time, state_in.time + dt, dt, model.damping,
                              *model.bodies.integration_inputs(state_out)],
                      outputs=[state_out.positions, state_out.displacements, state_out.velocities])
            if model.mirrored:  # the grips' ghosts follow their partners
                mirror = model.mirror
                wp.launch(mirror_grips.mirror_motion, dim=mirror.count, device=dev,
                          inputs=[mirror.ghost, mirror.foot, mirror.partner, mirror.axis, model.reference_positions],
                          outputs=[state_out.positions, state_out.displacements, state_out.velocities])
            if self.halo is not None:  # the ghosts where their owners moved them (or a new cut)
                self.halo.exchange("integration", state_out, fields, previous=state_in)
                model, fields, n = self.model, self.fields, self.model.particle_count  # a new cut: new arrays
        state_out.time = state_in.time + dt
        self.evaluate(state_out, state_in.densities, state_in.damage, volumes_current=True)
        if model.track_dissipation:
            with self.phase("damage"):
                wp.launch(damage.accumulate_dissipation, dim=n, device=dev,
                          inputs=[fields.nonlocal_strain, state_in.damage, state_out.damage, model.material_id,
                                  model.materials, model.rest_volume_array, state_in.dissipation],
                          outputs=[state_out.dissipation])

    # ---- guard --------------------------------------------------------------------------
    def check(self, state: State, step: int, limit: float) -> None:
        """Raise :class:`InstabilityError` if any particle is non-finite or faster than limit
        [m/s] (one device-to-host copy of an int)."""
        status, particle = self.guard(state, limit)
        if status:
            raise self.instability(state, step, limit, status, particle)

    def guard(self, state: State, limit: float, particles: wp.array | None = None) -> tuple[int, int]:
        """(the worst guard code of kernels.diagnostics, 0 for none; the largest index of a
        particle with one) over every particle, or over those listed in ``particles``."""
        self._guard_status.zero_()
        self._guard_offender.zero_()
        listed, dim = (self._every_particle, self.model.particle_count) if particles is None else \
            (particles, particles.shape[0])
        wp.launch(diagnostics.check_particles, dim=dim, device=self.device,
                  inputs=[listed, state.positions, state.velocities, self.fields.shepard_sum, self.fields.correction,
                          limit], outputs=[self._guard_status, self._guard_offender])
        status = int(self._guard_status.numpy()[0])
        return status, int(self._guard_offender.numpy()[0]) if status else 0

    def instability(self, state: State, step: int, limit: float, status: int, particle: int,
                    reported_as: int | None = None) -> InstabilityError:
        """The error of guard code ``status`` at ``particle`` (reported as ``reported_as``: its
        global index in a decomposed run)."""
        if status == 1:
            quantity = "a non-finite position or velocity"
        elif status == 3:
            s_i = float(self.fields.shepard_sum.numpy()[particle])
            quantity = f"a collapsed kernel normalisation (Shepard sum {s_i:.4g}, or a non-finite correction matrix)"
        else:
            speed = float(np.linalg.norm(state.velocities.numpy()[particle]))
            quantity = f"speed {speed:.4g} m/s > the limit {limit:.4g} m/s: particles are flying apart"
        return InstabilityError(step, state.time, particle if reported_as is None else reported_as, quantity)
