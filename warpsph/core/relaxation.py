"""Dynamic relaxation: reaching the static state of a load with an explicit dynamic solver.

The load rises smoothly (the half-cosine ramp of kernels.integration) and mass-proportional
damping c (``Problem.damping``) takes the kinetic energy out: every mode of angular frequency w
decays as exp(-c t / 2) when c < 2 w, and the lowest mode w_1 is critically damped at
c = 2 w_1, so that value relaxes the whole body fastest without slowing its lowest mode.
:func:`critical_damping` estimates it for a box. The :class:`RelaxationMonitor` measures how far
from rest the body is (kinetic over elastic energy, and the free particles' net force against
the boundary's) and ends the run once, after the ramp, both fall below the rule's tolerances.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from warpsph.io.output import write_csv
from warpsph.core.recorders import EVERYTHING, Recorder, energies, record_check

RELAXATION_HEADER = ["t", "kinetic", "elastic", "kinetic_over_elastic", "force_residual"]


def critical_damping(edge: float, shear_wave_speed: float) -> float:
    """2 w_1 [1/s] with w_1 = pi c_s / L, the lowest (shear) mode of a box of edge L [m] held on
    its faces: the damping that relaxes it fastest."""
    return 2.0 * math.pi * shear_wave_speed / edge


@dataclass(frozen=True)
class RelaxationRule:
    """When a dynamically relaxed run counts as static."""

    tolerance: float = 1e-6
    """Kinetic over elastic energy below which the body is at rest [-]."""
    force_tolerance: float = 1e-3
    """Out-of-balance force over the boundary's reaction (the monitor's force residual) below which
    the body is in equilibrium [-]; both must hold for the run to count as static."""
    start_time: float = 0.0
    """No check before this time [s] (the end of the load ramp)."""
    check_every: int = 10
    """Steps between two checks (each copies the state to the host) [-]."""


class RelaxationMonitor(Recorder):
    """relaxation.csv (t, kinetic, elastic, their ratio, the force residual) every check, and
    run.json's "relaxation" (whether and when both fell below their tolerances) and its two
    "checks" (relaxation_kinetic_over_elastic, relaxation_force_residual). The force
    residual is |m a over the free particles| over |the same over the held ones|: the
    out-of-balance force against the load the boundary carries; a rigid body counts as one
    free particle with its net force (its particles' own m a are shares of it)."""

    name = "relaxation"

    def __init__(self, rule: RelaxationRule, model):
        self.rule, self.model = rule, model
        self.masses = model.masses.numpy().astype(np.float64)
        self.volumes = self.masses / model.reference_densities.numpy().astype(np.float64)
        self.held = model.constraints.constraint != 0
        self.free = ~self.held & (model.bodies.host_body_id < 0)
        self.rows: list[tuple] = []

    def measure(self, sim) -> tuple:
        kinetic, elastic = energies(self.masses, sim.state, sim.fields, self.volumes)
        force = self.masses[:, None] * sim.fields.acceleration.numpy().astype(np.float64)
        held = np.linalg.norm(force[self.held]) if self.held.any() else 0.0
        free = np.concatenate([force[self.free], self.model.bodies.force.numpy().reshape(-1, 3)])
        residual = float(np.linalg.norm(free) / held) if held > 0 else math.nan
        ratio = kinetic / elastic if elastic > 0 else math.inf
        return sim.time, kinetic, elastic, ratio, residual

    def reads(self, step: int, steps: int) -> list:
        return [EVERYTHING] if step % self.rule.check_every == 0 else []

    def after_step(self, sim) -> None:
        if sim.time < self.rule.start_time or sim.step % self.rule.check_every:
            return
        row = self.measure(sim)
        self.rows.append(row)
        if row[3] < self.rule.tolerance and row[4] < self.rule.force_tolerance:
            sim.converged_at = sim.step

    def snapshot(self) -> dict:
        return {"relaxation": np.array(self.rows, dtype=np.float64).reshape(-1, len(RELAXATION_HEADER))}

    def restore(self, arrays: dict) -> None:
        self.rows = [tuple(row) for row in np.asarray(arrays["relaxation"])]

    def finish(self, sim, outcome, record, out_dir) -> None:
        table = np.array(self.rows).reshape(-1, len(RELAXATION_HEADER))
        if out_dir is not None:
            write_csv(Path(out_dir) / "relaxation.csv", RELAXATION_HEADER, list(table.T))
        last = table[-1] if len(table) else [math.nan] * len(RELAXATION_HEADER)
        record["relaxation"] = {
            "converged": sim.converged_at is not None, "converged_at_step": sim.converged_at,
            "time": float(last[0]), "kinetic_over_elastic": float(last[3]), "force_residual": float(last[4]),
            "tolerance": self.rule.tolerance, "force_tolerance": self.rule.force_tolerance,
            "damping": self.model.damping,
        }
        remedy = "hold the load longer (--hold-transits) or loosen the tolerance"
        record_check(record, "relaxation_kinetic_over_elastic", float(last[3]), self.rule.tolerance,
                     "kinetic over elastic energy at the last check", "the relaxed run did not come to rest",
                     remedy)
        record_check(record, "relaxation_force_residual", float(last[4]), self.rule.force_tolerance,
                     "out-of-balance force over the boundary's reaction at the last check",
                     "the relaxed run did not reach equilibrium", remedy)
