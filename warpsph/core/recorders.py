"""Recorders: what a run writes besides its state, each seeing the run through one protocol.

A recorder's methods are called by :func:`warpsph.core.runner.run` and the driver:

- ``start(sim)`` once at t = 0 of a fresh run, ``after_step(sim)`` after every step,
  ``frame(sim)`` at every output frame (after the instability guard has passed the state);
- ``snapshot()`` the arrays it adds to a checkpoint, ``restore(arrays)`` takes them back;
- ``finish(sim, outcome, record, out_dir)`` writes its files into out_dir (None: none) and its
  entries into the run record.

Here: the VTU series, the energy balance, a group's history and a profile at a chosen moment.
Reductions run in one device thread in a fixed order (kernels.diagnostics), so reruns agree.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import warp as wp

import warpsph.kernels.diagnostics as diagnostics
from warpsph.io.output import PvdSeries, write_csv

ENERGY_HEADER = ["t", "external_work", "kinetic", "elastic", "dissipated"]
ENERGY_SAMPLES = 200
"""Energy balance samples per run (each copies v, P and eps to the host)."""


REDUCTION_CHUNK = 1024
"""Members one device thread sums in a boundary reduction; the chunks' sums then add in order."""


class GroupReduction:
    """Deterministic device sums over a group of particles: chunks of REDUCTION_CHUNK members, one
    thread each in member order, then one thread over the chunks in order (kernels.diagnostics)."""

    def __init__(self, members: np.ndarray, device):
        self.device = device
        self.members = wp.array(np.asarray(members, np.int32), dtype=wp.int32, device=device)
        self.chunks = max(1, -(-len(members) // REDUCTION_CHUNK))
        self.power = wp.zeros(self.chunks, dtype=wp.float64, device=device)
        self.force = wp.zeros(self.chunks, dtype=wp.vec3d, device=device)

    def add_work(self, model, sim, work: wp.array) -> None:
        """work[0] += dt x the power of the forces holding the group's prescribed axes [J]."""
        wp.launch(diagnostics.boundary_power_partials, dim=self.chunks, device=self.device,
                  inputs=[self.members, model.masses, sim.fields.acceleration, sim.state.velocities, model.constraint,
                          REDUCTION_CHUNK], outputs=[self.power])
        wp.launch(diagnostics.accumulate_boundary_work, dim=1, device=self.device, inputs=[self.power, sim.dt],
                  outputs=[work])

    def reaction(self, model, sim, out: wp.array, slot: int) -> None:
        """out[slot] = the force the boundary conditions apply to the group over the last step [N]."""
        wp.launch(diagnostics.reaction_partials, dim=self.chunks, device=self.device,
                  inputs=[self.members, model.masses, sim.fields.acceleration, sim.spare.velocities,
                          sim.state.velocities, model.constraint, sim.dt, REDUCTION_CHUNK], outputs=[self.force])
        wp.launch(diagnostics.sum_reaction_force, dim=1, device=self.device, inputs=[self.force, slot], outputs=[out])


@dataclass(frozen=True)
class Reads:
    """What a recorder reads of the body after a step: the rows ``members`` (global indices;
    None: every particle) of the arrays ``arrays`` ("state.NAME" or "fields.NAME"; None: all
    of them). ``key`` names a members set, the same from step to step. A decomposed run gathers
    to rank 0 only what its recorders read (warpsph.parallel.decomposed_simulation)."""

    arrays: tuple | None = None
    members: np.ndarray | None = None
    key: str = ""


EVERYTHING = Reads()


def record_check(record: dict, name: str, value: float, limit: float, what: str, failure: str,
                 remedy: str) -> None:
    """One entry of run.json's "checks", where every test a run applies to its own result is
    written alike: the measured value, the limit it must stay under, whether it did, what it
    measures, what it means when it did not and what to change then (the CLI warns with those)."""
    record.setdefault("checks", {})[name] = {"value": value, "limit": limit, "held": bool(value < limit),
                                             "what": what, "failure": failure, "remedy": remedy}


class Recorder:
    """The protocol, every method a no-op."""

    name = ""

    def start(self, sim) -> None:
        pass

    def after_step(self, sim) -> None:
        pass

    def reads(self, step: int, steps: int) -> list[Reads]:
        """What after_step reads of the body after ``step`` of ``steps``: nothing for a recorder
        without one, else (unless it says less) everything."""
        return [] if type(self).after_step is Recorder.after_step else [EVERYTHING]

    def frame(self, sim) -> None:
        pass

    def snapshot(self) -> dict:
        return {}

    def restore(self, arrays: dict) -> None:
        pass

    def finish(self, sim, outcome, record: dict, out_dir: Path | None) -> None:
        pass


def frame_data(model, state, fields) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Points [m] and point data of one VTU frame (SI units, float32 as computed; tensors row-major)."""
    strain = fields.strain.numpy().reshape(-1, 9)
    stress = fields.stress_pk1.numpy().reshape(-1, 9)
    data = {
        "displacement": state.displacements.numpy(),
        "velocity": state.velocities.numpy(),
        "damage": state.damage.numpy(),
        "strain_xx": strain[:, 0].copy(),
        "stress_xx": stress[:, 0].copy(),
        "density": state.densities.numpy(),
        "shepard_sum": fields.shepard_sum.numpy(),
        "neighbour_count": fields.neighbour_count.numpy(),
        "nonlocal_strain": fields.nonlocal_strain.numpy(),
        "strain": strain,
        "stress": stress,
        "cauchy_stress": fields.stress_cauchy.numpy().reshape(-1, 9),
        "driven": (model.constraints.constraint != 0).astype(np.int32),
        "material_id": model.material_id.numpy(),
        "reference_position": model.reference_positions.numpy(),
    }
    if model.bodies.count:
        data["body_id"] = model.bodies.host_body_id
    if model.track_dissipation:
        data["damage_dissipation"] = state.dissipation.numpy()
    return state.positions.numpy(), data


class FrameSeries(Recorder):
    """The VTU frames and their .pvd collection (``series``), or a callback per frame."""

    name = "frames"

    def __init__(self, model, series: PvdSeries | None, on_frame=None):
        self.model, self.series, self.on_frame = model, series, on_frame

    def frame(self, sim) -> None:
        if self.series is not None:
            self.series.add(sim.time, *frame_data(self.model, sim.state, sim.fields))
        if self.on_frame is not None:
            self.on_frame(sim.state, sim.fields)

    def snapshot(self) -> dict:
        return {"frames": json.dumps(self.series.frames if self.series is not None else [])}

    def restore(self, arrays: dict) -> None:
        if self.series is not None:
            self.series.frames = [(float(t), str(f)) for t, f in json.loads(str(arrays["frames"]))]

    def finish(self, sim, outcome, record, out_dir) -> None:
        record["frames"] = [{"time": t, "file": f} for t, f in (self.series.frames if self.series else [])]


def energies(masses: np.ndarray, state, fields, rest_volumes: np.ndarray) -> tuple[float, float]:
    """Kinetic sum m v^2 / 2 and stored elastic energy sum V0 P:eps / 2 [J], in float64 on the host
    (P is the damaged secant stress, so this is the energy a secant unloading would return). With
    eq. (8b) the stress the momentum balance uses is an average; the stored energy is still each
    particle's own, the local P against its own strain."""
    v = state.velocities.numpy().astype(np.float64)
    local = fields.local_stress_pk1 if fields.local_stress_pk1 is not None else fields.stress_pk1
    p = local.numpy().astype(np.float64)
    e = fields.strain.numpy().astype(np.float64)
    kinetic = 0.5 * float(np.sum(masses * np.einsum("ia,ia->i", v, v)))
    elastic = 0.5 * float(np.sum(rest_volumes * np.einsum("iab,iab->i", p, e)))
    return kinetic, elastic


class EnergyBalance(Recorder):
    """energy.csv: the work the boundary conditions do, kinetic, elastic and dissipated energy [J],
    about ENERGY_SAMPLES times a run. The work is the power of the forces that hold the prescribed
    axes, summed on the device every step, plus the kinetic energy of those axes (what a ramp or an
    impulsive start gives them)."""

    name = "energy"

    def __init__(self, model, steps: int, file: str = "energy.csv"):
        self.model, self.file = model, file
        self.held_members = np.asarray(model.constraints.constrained_members, np.int64)
        self.held = GroupReduction(self.held_members, model.device)
        self.axis_mask = model.constraints.axis_mask
        self.work = wp.zeros(1, dtype=wp.float64, device=model.device)
        self.masses = model.masses.numpy().astype(np.float64)
        # V0 = m / rho0 as the device holds them
        self.rest_volumes = self.masses / model.reference_densities.numpy().astype(np.float64)
        self.every = max(1, steps // ENERGY_SAMPLES)
        self.rows: list[tuple] = []

    def sample(self, sim) -> None:
        kinetic, elastic = energies(self.masses, sim.state, sim.fields, self.rest_volumes)
        v = sim.state.velocities.numpy().astype(np.float64)
        held = 0.5 * float(np.sum(self.masses * np.einsum("ia,ia->i", v * self.axis_mask, v)))
        w = float(self.work.numpy()[0]) + held
        self.rows.append((sim.time, w, kinetic, elastic, w - kinetic - elastic))

    def start(self, sim) -> None:
        self.sample(sim)

    def after_step(self, sim) -> None:
        self.held.add_work(self.model, sim, self.work)
        if sim.step % self.every == 0 or sim.step == sim.steps:
            self.sample(sim)

    def reads(self, step: int, steps: int) -> list[Reads]:
        if step % self.every == 0 or step == steps:
            return [EVERYTHING]
        return [Reads(("state.velocities", "fields.acceleration"), self.held_members, "energy: held")]

    def snapshot(self) -> dict:
        return {"energy": np.array(self.rows, dtype=np.float64).reshape(-1, 5), "work": self.work.numpy()[0]}

    def restore(self, arrays: dict) -> None:
        self.work.assign(np.asarray([float(arrays["work"])], dtype=np.float64))
        self.rows = [tuple(row) for row in np.asarray(arrays["energy"])]

    @property
    def table(self) -> np.ndarray:
        """(samples, 5) in ENERGY_HEADER order."""
        return np.array(self.rows)

    def finish(self, sim, outcome, record, out_dir) -> None:
        if sim.converged_at is not None and self.rows[-1][0] != sim.time:
            self.sample(sim)  # a relaxed run ends between samples: its final state is one
        if out_dir is not None:
            write_csv(Path(out_dir) / self.file, ENERGY_HEADER, list(self.table.T))


class GroupHistory(Recorder):
    """Every step's mean strain_aa, P_aa [Pa] and D over a group (a the axis), kept on the device;
    written to ``file`` at each frame and at the end."""

    def __init__(self, model, members: np.ndarray, steps: int, dt: float, name: str, file: str, axis: int = 0,
                 header: tuple = ("t", "strain_xx", "stress_xx", "damage")):
        self.model, self.name, self.file, self.axis, self.header, self.dt = model, name, file, axis, list(header), dt
        self.host_members = np.asarray(members, np.int64)
        self.members = wp.array(np.asarray(members, np.int32), dtype=wp.int32, device=model.device)
        self.history = wp.zeros(steps + 1, dtype=wp.vec3, device=model.device)
        self.out_dir = None
        """Directory the frames rewrite the file in (set by the driver); None: no file."""

    def record(self, sim) -> None:
        wp.launch(diagnostics.record_group_history, dim=1, device=self.model.device,
                  inputs=[self.members, sim.fields.strain, sim.fields.stress_pk1, sim.state.damage, self.axis,
                          sim.step], outputs=[self.history])

    def start(self, sim) -> None:
        self.record(sim)

    def after_step(self, sim) -> None:
        self.record(sim)

    def reads(self, step: int, steps: int) -> list[Reads]:
        return [Reads(("fields.strain", "fields.stress_pk1", "state.damage"), self.host_members,
                      f"history: {self.name}")]

    def rows(self, step: int) -> np.ndarray:
        """(step + 1, 3) host rows up to and including step."""
        return self.history.numpy()[: step + 1]

    def times(self, step: int) -> np.ndarray:
        return np.arange(step + 1) * self.dt

    def write(self, step: int) -> None:
        if self.out_dir is not None:
            rows = self.rows(step)
            write_csv(Path(self.out_dir) / self.file, self.header, [self.times(step), rows[:, 0], rows[:, 1], rows[:, 2]])

    def frame(self, sim) -> None:
        self.write(sim.step)

    def snapshot(self) -> dict:
        return {f"{self.name}_history": self.history.numpy()}

    def restore(self, arrays: dict) -> None:
        self.history.assign(np.asarray(arrays[f"{self.name}_history"], dtype=np.float32).reshape(-1, 3))

    def finish(self, sim, outcome, record, out_dir) -> None:
        self.write(sim.step)


class ProfileAtMoment(Recorder):
    """A profile (``profile(state, fields)``: columns of ``header``) at one moment of the run: the
    first time a group history's damage reaches ``level``, or the time ``at`` [s]. The moment falls
    between two steps; the recorder keeps the profile of each step once it is near (the group
    damaged, or within a step of ``at``) and interpolates the two that bracket the moment linearly
    in time, so the recorded group damage is the level itself. If the damage jumps from none past
    the level in one step, the step past it is taken as it is (``interpolated`` False).
    ``summary(time, interpolated, columns)`` gives its run-record entry; it writes
    ``profile_<name>.csv``.

    Following a level reads the group's damage: one device-to-host copy of one row per step."""

    def __init__(self, name: str, profile, header: list[str], summary, dt: float, history: GroupHistory | None = None,
                 level: float | None = None, at: float | None = None):
        self.name, self.profile, self.header, self.summary_of = name, profile, header, summary
        self.dt, self.history, self.level, self.at = dt, history, level, at
        self.previous = None
        """(time [s], group D, columns) of the last step kept."""
        self.captured = None
        """(time [s], interpolated, columns) once the moment has passed."""

    def after_step(self, sim) -> None:
        if self.captured is not None:
            return
        t, step = sim.time, sim.step
        if self.level is not None:
            value = float(self.history.history[step: step + 1].numpy()[0][2])
            near, passed = value > 0.0, value >= self.level
            where = lambda prev: (self.level - prev[1]) / (value - prev[1])  # noqa: E731
        else:
            value = 0.0
            # the step's time carries the round-off of its sum of time steps
            near, passed = t >= self.at - 1.5 * self.dt, t >= self.at - 1e-6 * self.dt
            where = lambda prev: (self.at - prev[0]) / (t - prev[0])  # noqa: E731
        if not near:
            self.previous = None
            return
        columns = np.asarray(self.profile(sim.state, sim.fields), dtype=np.float64)
        if not passed:
            self.previous = (t, value, columns)
        elif self.previous is None:
            self.captured = (t, False, columns)
        else:
            f = where(self.previous)
            self.captured = (self.previous[0] + f * (t - self.previous[0]), True,
                             self.previous[2] + f * (columns - self.previous[2]))

    def snapshot(self) -> dict:
        empty = np.zeros((0, 0))
        return {f"{self.name}_previous": np.array([]) if self.previous is None else np.array(self.previous[:2]),
                f"{self.name}_previous_columns": empty if self.previous is None else self.previous[2],
                f"{self.name}_captured": np.array([]) if self.captured is None else np.array(self.captured[:2], float),
                f"{self.name}_captured_columns": empty if self.captured is None else self.captured[2]}

    def restore(self, arrays: dict) -> None:
        previous, captured = arrays.get(f"{self.name}_previous"), arrays.get(f"{self.name}_captured")
        if previous is not None and previous.size:
            self.previous = (float(previous[0]), float(previous[1]), arrays[f"{self.name}_previous_columns"])
        if captured is not None and captured.size:
            self.captured = (float(captured[0]), bool(captured[1]), arrays[f"{self.name}_captured_columns"])

    def summary(self) -> dict | None:
        """The moment's run-record entry; None if it never came."""
        return None if self.captured is None else self.summary_of(*self.captured)

    def finish(self, sim, outcome, record, out_dir) -> None:
        if outcome.status != "completed":
            return
        record[self.name] = self.summary()
        if out_dir is not None and self.captured is not None:
            write_csv(Path(out_dir) / f"profile_{self.name}.csv", self.header, list(self.captured[2]))
