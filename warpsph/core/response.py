"""Recorders of a loaded specimen: its uniaxial response from the reaction force, and the moment
and place damage first appears."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import warp as wp

from warpsph.io.output import write_csv
from warpsph.core.recorders import EVERYTHING, GroupReduction, Reads, Recorder, energies, record_check

RESPONSE_HEADER = ["t", "applied_strain", "axial_stress", "damaged_volume_fraction", "mean_damage", "kinetic",
                   "elastic", "damage_dissipation", "max_body_translation", "max_body_rotation"]
RESPONSE_SAMPLES = 200
"""Rows of response.csv per run (each copies the state to the host)."""


QUASI_STATIC_LIMIT = 0.01
"""Kinetic over elastic energy under which a loading counts as quasi-static [-]: inertia then
carries under a per cent of the work (docs/guide.md, "Quasi-static loading and 3D verification")."""


def quasi_static_ratio(table: np.ndarray, peak: int) -> float | None:
    """The largest kinetic over elastic energy [-] from half the strain at the peak stress to the
    peak: the loading that decides the peak (the ramp's first rows carry its start-up waves and
    next to no elastic energy). Under QUASI_STATIC_LIMIT, the loading counts as quasi-static."""
    rows = table[: peak + 1]
    loaded = (rows[:, 1] >= 0.5 * rows[-1, 1]) & (rows[:, 6] > 0)
    if not loaded.any():
        return None
    return float(np.max(rows[loaded, 5] / rows[loaded, 6]))


class UniaxialResponse(Recorder):
    """response.csv: applied nominal strain (the two held groups' mean axial displacements over the
    gauge length), mean axial stress (their reaction force along the axis over the cross-section
    ``area``), damaged volume fraction (D > 0) and volume-mean damage, kinetic and elastic energy
    [J], the damage dissipation so far (the integral of Y dD, when the model tracks it) [J] and the
    rigid bodies' largest translation [m] and rotation [rad], about RESPONSE_SAMPLES times a run;
    run.json's "response" (peak, end, damage onset)."""

    def __init__(self, model, sim, low: np.ndarray, high: np.ndarray, axis: int, gauge: float, area: float,
                 compression: bool = False, planes: tuple | None = None):
        """``planes``: the (low, high) particles whose displacements give the strain, where not all
        of each group's (mirrored grips: the planes they are held at; their ghosts' reflect the
        specimen's)."""
        self.model, self.axis, self.gauge, self.area, self.sign = model, axis, gauge, area, -1.0 if compression else 1.0
        self.members = [low, high] if planes is None else list(planes)
        self.grips = np.concatenate([np.asarray(low, np.int64), np.asarray(high, np.int64)])
        self.groups = [GroupReduction(m, model.device) for m in (low, high)]
        self.reaction = wp.zeros(2, dtype=wp.vec3d, device=model.device)
        self.masses = model.masses.numpy().astype(np.float64)
        self.volumes = self.masses / model.reference_densities.numpy().astype(np.float64)
        self.every = max(1, sim.steps // RESPONSE_SAMPLES)
        self.rows: list[tuple] = []

    def sample(self, sim, moving: bool) -> None:
        force = np.zeros(2)
        if moving:
            for slot, group in enumerate(self.groups):
                group.reaction(self.model, sim, self.reaction, slot)
            force = self.reaction.numpy()[:, self.axis]
        u = sim.state.displacements.numpy()[:, self.axis].astype(np.float64)
        low, high = (float(u[m].mean()) for m in self.members)
        damage = sim.state.damage.numpy().astype(np.float64)
        kinetic, elastic = energies(self.masses, sim.state, sim.fields, self.volumes)
        bodies = self.model.bodies.summary(sim.state)
        self.rows.append((sim.time, (high - low) / self.gauge, 0.5 * (force[1] - force[0]) / self.area,
                          float(self.volumes[damage > 0].sum() / self.volumes.sum()),
                          float((self.volumes * damage).sum() / self.volumes.sum()), kinetic, elastic,
                          float(np.sum(sim.state.dissipation.numpy())), bodies["max_translation"],
                          bodies["max_rotation"]))

    def start(self, sim) -> None:
        self.sample(sim, moving=False)

    def after_step(self, sim) -> None:
        if sim.step % self.every == 0 or sim.step == sim.steps:
            self.sample(sim, moving=True)

    def reads(self, step: int, steps: int) -> list[Reads]:
        if step % self.every == 0 or step == steps:
            return [EVERYTHING]
        # a sample's reactions take the grips' velocities of the step before it
        return [Reads(("state.velocities",), self.grips, "response: grips")]

    def snapshot(self) -> dict:
        return {"response": np.array(self.rows, dtype=np.float64).reshape(-1, len(RESPONSE_HEADER))}

    def restore(self, arrays: dict) -> None:
        self.rows = [tuple(row) for row in np.asarray(arrays["response"])]

    def finish(self, sim, outcome, record, out_dir) -> None:
        if sim.converged_at is not None and self.rows and self.rows[-1][0] != sim.time:
            self.sample(sim, moving=True)  # a relaxed run ends between samples: its final state is one
        table = np.array(self.rows).reshape(-1, len(RESPONSE_HEADER))
        if out_dir is not None:
            write_csv(Path(out_dir) / "response.csv", RESPONSE_HEADER, list(table.T))
        if outcome.status != "completed" or not len(table):
            return
        stress = table[:, 2] * self.sign
        peak = int(np.argmax(stress))
        ratio = quasi_static_ratio(table, peak)
        if ratio is not None and self.model.damping == 0.0:  # a relaxed run has the relaxation's checks
            record_check(record, "quasi_static_loading", ratio, QUASI_STATIC_LIMIT,
                         "kinetic over elastic energy up to the peak stress", "the loading was not quasi-static",
                         "load more slowly (a lower --strain-rate, or more --ramp-transits)")
        damaged = np.flatnonzero(table[:, 3] > 0)
        record["response"] = {
            "peak_stress": float(stress[peak]), "strain_at_peak": float(table[peak, 1]),
            "final_strain": float(table[-1, 1]), "final_stress": float(table[-1, 2]),
            "final_damaged_volume_fraction": float(table[-1, 3]),
            "final_damage_dissipation": float(table[-1, 7]),
            "kinetic_over_elastic_to_peak": ratio,
            "damage_onset": None if not damaged.size else {"time": float(table[damaged[0], 0]),
                                                           "applied_strain": float(table[damaged[0], 1]),
                                                           "axial_stress": float(table[damaged[0], 2])},
        }


class DamageOnset(Recorder):
    """run.json's "first_damage": the step at which some particle's D first exceeds zero, which
    particles, where they sit (distance from the centre over the sphere's radius, distance from
    the plane normal to the axis over the support), the remote stress then (``load_scale(t)``, if
    the load is known in closed form) and the non-local strain that set them off; and at the end
    how the damage spreads (its extent along the axis against across it). Checked every
    ``every`` steps (each check copies one flag to the host), so the step is found to within that."""

    name = "first_damage"

    def __init__(self, model, reference: np.ndarray, radius: float, support: float, axis: int, load_scale=None,
                 every: int = 5):
        self.model, self.reference, self.radius, self.support, self.axis = model, reference, radius, support, axis
        self.load_scale, self.every = load_scale, every
        self.found = None
        self.flag = wp.zeros(1, dtype=wp.int32, device=model.device)

    def after_step(self, sim) -> None:
        from warpsph.kernels.diagnostics import flag_damage

        if self.found is not None or sim.step % self.every:
            return
        wp.launch(flag_damage, dim=self.model.particle_count, device=self.model.device, inputs=[sim.state.damage],
                  outputs=[self.flag])
        if int(self.flag.numpy()[0]) == 0:  # one int to the host until damage starts
            return
        hit = np.flatnonzero(sim.state.damage.numpy() > 0)
        if hit.size:
            x = self.reference[hit]
            self.found = {"step": sim.step, "time": sim.time, "particles": hit.tolist(),
                          "remote_stress": None if self.load_scale is None else self.load_scale(sim.time),
                          "distance_over_radius": (np.linalg.norm(x, axis=1) / self.radius).tolist()
                          if self.radius > 0 else None,
                          "off_plane_over_support": (np.abs(x[:, self.axis]) / self.support).tolist(),
                          "off_axis_over_support": (np.linalg.norm(np.delete(x, self.axis, axis=1), axis=1)
                                                    / self.support).tolist(),
                          "nonlocal_strain": sim.fields.nonlocal_strain.numpy()[hit].astype(float).tolist()}

    def snapshot(self) -> dict:
        import json

        return {"first_damage": json.dumps(self.found)}

    def restore(self, arrays: dict) -> None:
        import json

        self.found = json.loads(str(arrays["first_damage"]))

    def reads(self, step: int, steps: int) -> list[Reads]:
        if self.found is not None or step % self.every:
            return []
        return [Reads(("state.damage", "fields.nonlocal_strain"))]

    def finish(self, sim, outcome, record, out_dir) -> None:
        if outcome.status != "completed":
            return
        damage = sim.state.damage.numpy()
        spread = None
        hit = damage > 0
        if hit.any():
            x = self.reference[hit]
            across = np.delete(x, self.axis, axis=1)
            spread = {"particles": int(hit.sum()),
                      "rms_along_axis": float(np.sqrt(np.mean(x[:, self.axis] ** 2))),
                      "rms_across_axis": float(np.sqrt(np.mean(np.sum(across**2, axis=1))))}
        record["first_damage"] = None if self.found is None else {**self.found, "final_spread": spread}
