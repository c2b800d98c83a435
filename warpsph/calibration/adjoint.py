"""Gradients through the solver: a differentiable run with checkpointed reverse mode.

The run advances a scenario's model with the differentiable passes of kernels.differentiable
(each pass a loop-free pair kernel and a finish kernel, the physics of the normal passes) for a
fixed number of steps at a fixed time step; the load, dt and the step count are those of the
problem as built, so a change of E0 or eps_t0 does not move them. Its misfit is a weighted least
squares between a group's mean strain, stress and damage (a GroupHistory file's columns, as the
bar's centre.csv) and a target's, over the target's rows.

Reverse mode, checkpointed (Griewank's "store every K"): the forward pass keeps the carried
arrays (CARRIED) every ``checkpoint_every`` steps and where the neighbour table is refilled, with
the table; the backward pass takes the segments last first, recomputes a segment's states from
its checkpoint, then tapes one step at a time from its stored state, last first, and hands each
step's input adjoints to the step before. Memory grows with the checkpoints and one segment, not
with the steps.

The table is held fixed within a segment (a refill starts a new segment), filled at a step's
starting positions. Pairs enter and leave the support where the cubic spline and its derivative
vanish, so the table's contents carry no gradient: what the gradient ignores is the instability
guard (a calibration stops as a run does, with a message) and the kinks of the damage law (the
irreversible max, eps_t0 and eps_tu), where it takes one side's derivative.

Served: updated-Lagrangian, variational momentum form, strain or no non-locality, no stress
smoothing, no rigid bodies and one deformable material (:func:`check_supported`).
"""

from __future__ import annotations

import dataclasses
import time as wallclock
from dataclasses import dataclass

import numpy as np
import warp as wp

import warpsph.kernels.differentiable as differentiable
import warpsph.kernels.integration as integration
import warpsph.kernels.kinematics as kinematics
from warpsph.kernels.damage import MaterialParams
from warpsph.core.model import Model, material_params, nonlocal_code
from warpsph.core.neighbours import TABLE_SKIN, NeighbourSearch
from warpsph.io.params import ParameterError
from warpsph.core.solver import InstabilityError, Solver

CARRIED = ("positions", "displacements", "velocities", "densities", "damage", "volumes", "neighbour_share",
           "deformation_gradient", "stress_correction", "remaining_stiffness", "xsph_velocity")
"""What one step reads of the step before: the state and the fields its momentum pass takes."""

FITTABLE = {"initial-failure-strain": "initial_failure_strain", "critical-failure-strain": "critical_failure_strain",
            "youngs-modulus": "youngs_modulus"}
"""Fittable parameters (sweep-file keys) and the Material fields they set."""

_DTYPES = {"positions": wp.vec3, "displacements": wp.vec3, "velocities": wp.vec3, "densities": wp.float32,
           "damage": wp.float32, "volumes": wp.float32, "neighbour_share": wp.float32,
           "deformation_gradient": wp.mat33, "stress_correction": wp.mat33, "remaining_stiffness": wp.float32,
           "xsph_velocity": wp.vec3, "strain": wp.mat33, "stress_pk1": wp.mat33}

# differentiable copies of the kernels whose normal builds carry no adjoint
_integrate = wp.kernel(integration.integrate_particles.func, enable_backward=True, module="unique")
_compute_volumes = wp.kernel(kinematics.compute_volumes.func, enable_backward=True, module="unique")


@dataclass(frozen=True)
class Parameter:
    """One fitted parameter: a FITTABLE key of one material."""

    key: str
    material: str


@dataclass
class Target:
    """A group's measured (strain_aa, P_aa [Pa], D) over time, against which the misfit is taken."""

    members: np.ndarray
    """The group's particles [indices]."""
    axis: int
    steps: np.ndarray
    """The run's step of each target row (the row's time over dt, rounded)."""
    values: np.ndarray
    """(rows, 3): the target's strain_aa, P_aa [Pa] and D (0 where a column is not fitted)."""
    weights: np.ndarray
    """(3,): each column's weight over its scale squared and the row count, so that the misfit is
    sum_c weight_c mean_rows ((mean_c - target_c) / scale_c)^2 with scale_c the column's largest
    magnitude (0 for a column not fitted)."""

    def misfit_and_seeds(self, step: int, means: np.ndarray) -> tuple[float, np.ndarray]:
        """This step's misfit term and its derivative by the group means (3,)."""
        rows = np.flatnonzero(self.steps == step)
        if rows.size == 0:
            return 0.0, np.zeros(3)
        difference = means[None, :] - self.values[rows]
        return (float(np.sum(self.weights * difference**2)),
                2.0 * np.sum(self.weights * difference, axis=0))


def check_supported(model: Model) -> None:
    """ParameterError for what the differentiable run does not serve (module docstring)."""
    n = model.numerics
    for name, value, allowed in (("formulation", n.formulation, ("ulsph",)),
                                 ("momentum-form", n.momentum_form, ("variational",)),
                                 ("nonlocal-average", n.nonlocal_average, ("strain", "none"))):
        if value not in allowed:
            raise ParameterError(name, value, f"{' or '.join(allowed)} in a calibration (warpsph.calibration.adjoint)")
    if n.smooth_stress:
        raise ParameterError("smooth-stress", "on", "off in a calibration (warpsph.calibration.adjoint)")
    if model.bodies.count:
        raise ParameterError("phases", f"{model.bodies.count} rigid bodies",
                             "a specimen without rigid phases in a calibration (warpsph.calibration.adjoint)")
    if model.material_interfaces:
        deformable = [name for name, m in model.material_table.items() if not m.rigid]
        raise ParameterError("phases", f"{len(deformable)} deformable materials ({', '.join(deformable)})",
                             "one deformable material in a calibration (warpsph.calibration.adjoint)")


class AdjointRun:
    """The differentiable run of one model: misfits and their gradients by the parameters."""

    def __init__(self, model: Model, steps: int, dt: float, target: Target, parameters: list[Parameter],
                 checkpoint_every: int = 50, table_skin: float = TABLE_SKIN):
        check_supported(model)
        self.model, self.steps, self.dt, self.target = model, int(steps), float(dt), target
        self.parameters = list(parameters)
        self.checkpoint_every = max(1, int(checkpoint_every))
        support = model.numerics.support_radius
        self.search = NeighbourSearch(model.reference_positions, support, True, skin=table_skin * support)
        self._members = wp.array(np.asarray(target.members, np.int32), dtype=wp.int32, device=model.device)
        self._rows = list(model.material_table)
        self._momentum = (differentiable.accumulate_acceleration_separated
                          if model.numerics.hourglass_separation == "displacements"
                          else differentiable.accumulate_acceleration)
        self._bodies = model.bodies.integration_inputs(model.state())
        self._no_rotations = wp.zeros(0, dtype=wp.quat, device=model.device)  # no bodies (check_supported)
        self._no_gradients = wp.zeros(0, dtype=wp.mat33, device=model.device)  # one deformable material
        self._initial = self._initial_snapshot()
        self.means = np.zeros((self.steps + 1, 3))
        """The group's (strain_aa, P_aa, D) at every step of the last forward pass."""
        self.stats: dict = {}
        """Of the last gradient: bytes per checkpoint, checkpoints, peak bytes held, wall times."""

    # ---- parameters ------------------------------------------------------------------------
    def materials(self, values, requires_grad: bool = False) -> wp.array:
        """The device material table with the parameters set to values (in self.parameters' order)."""
        table = dict(self.model.material_table)
        for parameter, value in zip(self.parameters, values):
            table[parameter.material] = dataclasses.replace(table[parameter.material],
                                                            **{FITTABLE[parameter.key]: float(value)})
        return wp.array([material_params(table[name]) for name in self._rows], dtype=MaterialParams,
                        device=self.model.device, requires_grad=requires_grad)

    def _chain(self, grad_rows: np.ndarray, values) -> np.ndarray:
        """dJ/dparameter from dJ/d(each field of the device rows): E0 also sets lambda, mu (both
        proportional to it at fixed nu) and the wave speed (proportional to its square root)."""
        table = dict(self.model.material_table)
        gradient = np.zeros(len(self.parameters))
        for k, (parameter, value) in enumerate(zip(self.parameters, values)):
            g = grad_rows[self._rows.index(parameter.material)]
            if parameter.key == "youngs-modulus":
                m = dataclasses.replace(table[parameter.material], youngs_modulus=float(value))
                e = m.youngs_modulus
                gradient[k] = (float(g["youngs_modulus"]) + float(g["lame_lambda"]) * m.lame_lambda / e
                               + float(g["shear_modulus"]) * m.shear_modulus / e
                               + float(g["wave_speed"]) * m.p_wave_speed / (2.0 * e))
            else:
                gradient[k] = float(g[FITTABLE[parameter.key]])
        return gradient

    # ---- one step --------------------------------------------------------------------------
    def _zeros(self, dtype, grad: bool) -> wp.array:
        return wp.zeros(self.model.particle_count, dtype=dtype, device=self.model.device,
                        requires_grad=grad and dtype != wp.int32)

    def _initial_snapshot(self) -> dict:
        """The carried arrays of the model's state at rest, evaluated by the normal solver (at
        rest nothing depends on a fitted parameter)."""
        solver = Solver(self.model)
        state = self.model.state()
        solver.initialise(state)
        arrays = {name: getattr(state, name, None) for name in CARRIED}
        for name in CARRIED:
            if arrays[name] is None:
                arrays[name] = getattr(solver.fields, name)
        return {name: wp.clone(array) for name, array in arrays.items()}

    def step(self, s: dict, step: int, materials: wp.array, grad: bool = False) -> dict:
        """The arrays after step ``step`` (time step * dt to (step + 1) * dt) from the carried
        arrays s before it, on the table as it stands, in the order of Solver.step; with grad,
        every float array requires a gradient (to be taped)."""
        out = {name: self._zeros(_DTYPES[name], grad) for name in CARRIED + ("strain", "stress_pk1")}
        acceleration = self.momentum_pass(s, materials, grad)
        self.integration_pass(s, acceleration, step, out)
        kinematic = self.kinematics_pass(s, out, grad)
        self.damage_pass(s, out, kinematic, materials, grad)
        return out

    def momentum_pass(self, s: dict, materials: wp.array, grad: bool) -> wp.array:
        """dv/dt [m/s^2] of the carried arrays s."""
        model, nb = self.model, self.search.neighbours
        acceleration = self._zeros(wp.vec3, grad)
        current = s["displacements"] if model.numerics.hourglass_separation == "displacements" else s["positions"]
        wp.launch(self._momentum, dim=model.particle_count, device=model.device,
                  inputs=[nb, s["positions"], current, model.reference_positions, s["velocities"], model.masses,
                          s["densities"], s["volumes"], s["neighbour_share"], s["deformation_gradient"],
                          s["stress_correction"], s["remaining_stiffness"], model.material_id, model.bodies.body_id,
                          model.kernel, materials, model.momentum_constants],
                  outputs=[acceleration])
        return acceleration

    def integration_pass(self, s: dict, acceleration: wp.array, step: int, out: dict) -> None:
        """out's positions, displacements and velocities at the end of step ``step``."""
        model = self.model
        wp.launch(_integrate, dim=model.particle_count, device=model.device,
                  inputs=[s["positions"], s["displacements"], s["velocities"], acceleration, s["xsph_velocity"],
                          model.reference_positions, model.constraint, model.prescribed, model.ramp_time,
                          (step + 1) * self.dt, self.dt, model.damping, *self._bodies],
                  outputs=[out["positions"], out["displacements"], out["velocities"]])

    def kinematics_pass(self, s: dict, out: dict, grad: bool) -> dict:
        """out's F, strain, densities, XSPH velocity, volumes and shares from its positions,
        displacements and velocities (s: the densities and volumes before); the Shepard sums,
        corrections and equivalent strains that the damage pass takes."""
        model, n, dev = self.model, self.model.particle_count, self.model.device
        z = lambda dtype: self._zeros(dtype, grad)  # noqa: E731
        sums = [z(wp.float32), z(wp.mat33), z(wp.mat33), z(wp.vec3), z(wp.int32)]
        wp.launch(differentiable.deformation_pairs, dim=n, device=dev,
                  inputs=[self.search.neighbours, out["positions"], out["displacements"], out["velocities"],
                          model.masses, s["densities"], s["volumes"], model.bodies.body_id, model.material_id,
                          model.bodies.interface_distance, self._no_rotations, self._no_gradients, model.kernel],
                  outputs=sums)
        kinematic = {"shepard_sum": z(wp.float32), "correction": z(wp.mat33), "equivalent_strain": z(wp.float32)}
        wp.launch(differentiable.deformation_finish, dim=n, device=dev,
                  inputs=[*sums, model.numerics.xsph, model.reference_densities, model.bodies.body_id,
                          self._no_rotations],
                  outputs=[kinematic["shepard_sum"], kinematic["correction"], z(wp.int32), out["deformation_gradient"],
                           out["strain"], kinematic["equivalent_strain"], out["densities"], out["xsph_velocity"]])
        wp.launch(_compute_volumes, dim=n, device=dev,
                  inputs=[model.masses, out["densities"], kinematic["shepard_sum"], model.kernel],
                  outputs=[out["volumes"], out["neighbour_share"]])
        return kinematic

    def damage_pass(self, s: dict, out: dict, kinematic: dict, materials: wp.array, grad: bool) -> None:
        """out's damage, remaining stiffness, stress and variational factor (s: the damage before)."""
        model, n, dev = self.model, self.model.particle_count, self.model.device
        z = lambda dtype: self._zeros(dtype, grad)  # noqa: E731
        mode = nonlocal_code(model.numerics)
        sums = [z(wp.float32), z(wp.float32), z(wp.int32)]
        wp.launch(differentiable.nonlocal_pairs, dim=n, device=dev,
                  inputs=[self.search.neighbours, out["positions"], out["volumes"], kinematic["equivalent_strain"],
                          s["damage"], model.material_id, model.kernel, materials, mode], outputs=sums)
        wp.launch(differentiable.damage_finish, dim=n, device=dev,
                  inputs=[*sums, kinematic["shepard_sum"], kinematic["equivalent_strain"], out["strain"],
                          out["deformation_gradient"], s["damage"], model.damage_allowed, model.material_id,
                          kinematic["correction"], materials, mode],
                  outputs=[z(wp.float32), out["damage"], out["remaining_stiffness"], out["stress_pk1"], z(wp.mat33),
                           out["stress_correction"]])

    def _means(self, s: dict) -> np.ndarray:
        means = wp.zeros(1, dtype=wp.vec3, device=self.model.device)
        wp.launch(differentiable.group_means, dim=len(self.target.members), device=self.model.device,
                  inputs=[self._members, s["strain"], s["stress_pk1"], s["damage"], self.target.axis], outputs=[means])
        return means.numpy()[0].astype(np.float64)

    def _check(self, s: dict, step: int) -> None:
        """InstabilityError where the state went non-finite (the guard of a normal run)."""
        for name in ("positions", "velocities"):
            values = s[name].numpy()
            if not np.isfinite(values).all():
                particle = int(np.argwhere(~np.isfinite(values))[0][0])
                raise InstabilityError(step, step * self.dt, particle, f"a non-finite {name[:-1]}")

    def _fill(self, positions: wp.array, step: int) -> bool:
        """Bring the table up to positions; whether it was refilled."""
        fills = self.search.fills
        self.search.build(positions)
        if self.search.overflowing:
            raise ParameterError("steps", f"step {step}", "a run whose neighbours fit the table (a row overflowed it)")
        return self.search.fills != fills

    # ---- the passes ------------------------------------------------------------------------
    def misfit(self, values) -> float:
        """The misfit of the parameters, forward only (fills self.means)."""
        return self._forward(self.materials(values), keep=False)[0]

    def _forward(self, materials: wp.array, keep: bool) -> tuple[float, list]:
        s = self._initial
        total = 0.0
        checkpoints = []
        self.search = NeighbourSearch(self.model.reference_positions, self.search.support_radius, True,
                                      skin=self.search.skin)
        self.means[0] = 0.0  # at rest: no strain, no stress, no damage
        total += self.target.misfit_and_seeds(0, self.means[0])[0]
        for step in range(self.steps):
            refilled = self._fill(s["positions"], step)
            if keep and (refilled or step % self.checkpoint_every == 0):
                checkpoints.append((step, {name: wp.clone(s[name]) for name in CARRIED}, self.search.snapshot()))
            out = self.step(s, step, materials)
            if step % 50 == 49 or step == self.steps - 1:
                self._check(out, step + 1)
            self.means[step + 1] = self._means(out)
            total += self.target.misfit_and_seeds(step + 1, self.means[step + 1])[0]
            s = {name: out[name] for name in CARRIED}
        return total, checkpoints

    def gradient(self, values) -> tuple[float, np.ndarray]:
        """The misfit and its gradient by the parameters (self.stats says what it cost)."""
        started = wallclock.perf_counter()
        materials = self.materials(values, requires_grad=True)
        total, checkpoints = self._forward(materials, keep=True)
        forward_s = wallclock.perf_counter() - started
        per_checkpoint = sum(a.capacity for a in checkpoints[0][1].values()) + sum(
            a.nbytes for a in checkpoints[0][2].values())
        peak = 0
        ends = [c[0] for c in checkpoints[1:]] + [self.steps]
        adjoint: dict = {}
        for (start, saved, table), end in zip(reversed(checkpoints), reversed(ends)):
            self.search.restore(table)
            states = [saved]
            for step in range(start, end - 1):
                out = self.step(states[-1], step, materials)
                states.append({name: out[name] for name in CARRIED})
            peak = max(peak, len(checkpoints) * per_checkpoint + len(states) * per_checkpoint)
            for step in reversed(range(start, end)):
                adjoint = self._step_adjoint(states[step - start], step, materials, adjoint)
            del states
        gradient = self._chain(materials.grad.numpy(), values)
        self.stats = {"checkpoints": len(checkpoints), "bytes_per_checkpoint": int(per_checkpoint),
                      "peak_bytes_held": int(peak), "forward_s": forward_s,
                      "gradient_s": wallclock.perf_counter() - started}
        return total, gradient

    def _step_adjoint(self, saved: dict, step: int, materials: wp.array, adjoint: dict) -> dict:
        """The adjoints of step ``step``'s inputs from those of its outputs (and the misfit's)."""
        s = {name: wp.clone(saved[name], requires_grad=True) for name in CARRIED}
        tape = wp.Tape()
        with tape:
            out = self.step(s, step, materials, grad=True)
        seeds = {out[name]: adjoint[name] for name in CARRIED if name in adjoint}
        _, by_means = self.target.misfit_and_seeds(step + 1, self.means[step + 1])
        if np.any(by_means):
            for name, seed in self._observation_seeds(by_means).items():
                if out[name] in seeds:
                    seed = wp.array(seeds[out[name]].numpy() + seed.numpy(), dtype=_DTYPES[name],
                                    device=self.model.device)
                seeds[out[name]] = seed
        if seeds:
            tape.backward(grads=seeds)
        # not tape.reset(), which would zero the material table's gradient summed over the steps
        return {name: wp.clone(s[name].grad) for name in CARRIED}

    def _observation_seeds(self, by_means: np.ndarray) -> dict:
        """d misfit / d(strain, P, D) of each particle from d misfit / d(the group's means)."""
        n, members, a = self.model.particle_count, self.target.members, self.target.axis
        share = by_means / len(members)
        strain = np.zeros((n, 3, 3), np.float32)
        stress = np.zeros((n, 3, 3), np.float32)
        damage = np.zeros(n, np.float32)
        strain[members, a, a] = share[0]
        stress[members, a, a] = share[1]
        damage[members] = share[2]
        dev = self.model.device
        return {"strain": wp.array(strain, dtype=wp.mat33, device=dev),
                "stress_pk1": wp.array(stress, dtype=wp.mat33, device=dev),
                "damage": wp.array(damage, dtype=wp.float32, device=dev)}


def column_weights(values: np.ndarray, weights: np.ndarray, rows: int) -> np.ndarray:
    """Target.weights from the columns' own weights: each over its scale squared and the rows."""
    scale = np.abs(values).max(axis=0)
    fitted = (weights > 0) & (scale > 0)
    return np.divide(weights, scale**2 * max(rows, 1), out=np.zeros(3), where=fitted)

